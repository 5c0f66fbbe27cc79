"""The industrial torsional-vibration controllers on the rotary table.

* :class:`SoftTorque` -- the tuned PI speed controller of Kyllingstad & Nessjoen
  (2009, SPE/IADC 119660, "SoftSpeed"/"SoftTorque"): the top drive made to look, at
  the stick-slip frequency, like a damper matched to the drill pipe's torsional
  impedance, so torsional waves arriving at the surface are absorbed instead of
  reflected; implemented as a torque-driven compliance on the command of a stiff
  speed loop.
* :class:`ZTorque` -- the Z-Torque / torque-feedback impedance matching of Dwars
  (2015, SPE/IADC 173042): the speed command is lowered by the measured pipe
  torque at the surface divided by the impedance (its slow mean removed), realised
  by a stiff speed loop.

Both read only surface signals (``w_rt``, ``surface_torque``, ``motor_torque``,
``I_m``), hold the drawworks at its nominal voltage and the absorber at the
episode-start setting, and realise motor torque on the rotary-table voltage with
:class:`agents.controllers.pid.TorqueDrive` (the DC-motor model); the integral stops while the
voltage is beyond 0 .. 1.5 ``V_CD,nom`` in the error's direction (anti-windup).
"""

from __future__ import annotations

import math

from drill_env.analysis.linear import linearize

from .base import Controller, episode_scenario
from .pid import TorqueDrive, pi_for_margin, saturates, table_admittance


def pipe_impedance(params) -> float:
    """Characteristic torsional impedance of the drill pipe ``Z = I_p sqrt(G_p rho_b)``
    [N m s/rad] (302.3 for the default rig; the lumped model's analogue
    ``sqrt(K J)`` is 355.7)."""
    s = params.string
    return s.I_p * math.sqrt(s.G_p * s.rho_b)


def torsional_frequency(scenario) -> float:
    """The stick-slip (first torsional) frequency [Hz]: the imaginary part of the
    torsional root of the linearised delay model (``-0.008 + 2.593i`` 1/s at the
    default scenario: 0.413 Hz), found as the root nearest ``sqrt(K/J)`` (0.419 Hz)
    among the Pade model's eigenvalues; ``sqrt(K/J)/(2 pi)`` if that fails.  Rounded by
    :func:`drill_env._support.fixedla.round_design` (LAPACK's eigenvalues differ in the last
    bits between BLAS kernels)."""
    import numpy as np

    from drill_env._support.fixedla import round_design

    p = scenario.params
    w0 = math.sqrt(p.K / p.J)
    try:
        sys = linearize(scenario).pade(order=6, reduced=True)
        ev = np.linalg.eigvals(sys.A)
        ev = ev[ev.imag > 0]
        k = int(np.argmin(np.abs(ev.imag - w0)))
        if abs(ev[k].imag - w0) < 0.2 * w0:
            return round_design(float(ev[k].imag / (2 * math.pi)))
    except (ValueError, np.linalg.LinAlgError):
        pass
    return w0 / (2 * math.pi)


def _init_env(env, kwargs):
    if env.unwrapped.scenario is None:
        env.reset(seed=0)
    kwargs.setdefault("obs_mode", getattr(env.unwrapped, "obs_set", "full"))
    return kwargs


def _drive_rows(drive: TorqueDrive):
    """The drive's law (:meth:`TorqueDrive.voltage`) as ``V = g T* + row . y`` with
    ``y = (w_rt, surface_torque, motor_torque, I_m)``, read off the drive object."""
    import numpy as np

    kn, R, L, J, dt, t_c = drive.kn, drive.R, drive.L, drive.J, drive.dt, drive.t_c
    g = (R + L / t_c) / kn
    return g, np.array([kn, -kn * 0.5 * dt / J, kn * 0.5 * dt / J, -L / t_c])


def sampled_loop_roots(ctrl, scenario=None, substeps: int = 4, k: int = 12):
    """Rightmost closed-loop roots [1/s] of :class:`SoftTorque` as it runs: the
    controller's own discrete-time equations (its :meth:`SoftTorque.discrete_matrices`,
    sampled at the control period, the integrators included) closed around the
    sampled-data linear model (:meth:`drill_env.analysis.linear.LinearModel.lifted`, exact ZOH,
    reduced), ``s = log(lambda) / dt``.  Unlike :func:`agents.controllers.pid.table_loop_roots`
    (a continuous design check with the drive's lag as a first-order current loop)
    it contains the sampling and the hold: the lag that decides the verdict here."""
    import numpy as np

    sc = ctrl.sc if scenario is None else scenario
    dt = ctrl.control_dt
    sys = linearize(sc).lifted(Ts=dt, substeps=substeps, reduced=True)
    A, B, C, D = (np.asarray(M) for M in (sys.A, sys.B, sys.C, sys.D))
    on = list(sys.output_labels)
    rows = [on.index(n) for n in ("w_rt", "surface_torque", "motor_torque", "I_m")]
    Cy = C[rows]
    if not np.allclose(D[rows, 0], 0.0):
        raise ValueError("the measured outputs must not feed through V_CD")
    Ac, Bc, Cc, Dc = ctrl.discrete_matrices()
    n, m = A.shape[0], Ac.shape[0]
    b = B[:, 0]
    M = np.zeros((n + m, n + m))
    M[:n, :n] = A + np.outer(b, Dc @ Cy)
    M[:n, n:] = np.outer(b, Cc)
    M[n:, :n] = Bc @ Cy
    M[n:, n:] = Ac
    lam = np.linalg.eigvals(M)
    lam = lam[np.abs(lam) > 1e-12].astype(complex)
    s = np.log(lam) / dt
    return s[np.argsort(-s.real)][:k]


class SoftTorque(Controller):
    """Kyllingstad & Nessjoen's SoftSpeed/SoftTorque: the top drive made to look, at
    the stick-slip frequency, like a damper matched to the drill pipe.

    **The K&N rule.**  A PI speed controller ``C(s) = Kp + Ki/s`` on a drive of
    inertia ``J_d`` terminates the pipe with the mechanical impedance ``Z_d(jw) = Kp +
    j (w J_d - Ki/w)``; with ``Kp = Z`` (the pipe's characteristic impedance) and ``Ki
    = w_s^2 J_d`` (``w_s`` the stick-slip frequency) it is the pure, matched damping
    ``Z`` at ``w_s``: the reflection coefficient ``(Z_d - Z)/(Z_d + Z) = j Q (w/w_s -
    w_s/w) / (2 + j Q (...))`` vanishes there, over a band of relative width ``~ 1/Q``,
    ``Q = w_s J_d / Z``.

    * ``Kp = Z = I_p sqrt(G_p rho_b)`` = 1.219e-5 m^4 x sqrt(76.9 GPa x 8000 kg/m^3)
      = **302.3 N m s/rad** (the lumped model's ``sqrt(K J)`` = 355.7:
      ``impedance="lumped"``);
    * ``w_s`` = 2.593 rad/s (0.413 Hz): the linear model's torsional root
      (:func:`torsional_frequency`).

    **Why not the textbook PI on the table (``structure="torque"``, the previous
    implementation).**  With ``J_d`` = the table's ``J_rt,eff`` = 2122 kg m^2 (16 times
    the BHA: ``Q`` = 18, a band of ~0.14 rad/s) and the PI commanding motor torque
    through :class:`~agents.controllers.pid.TorqueDrive`, the tuned table resonance and the string
    mode split into two pairs that the one-period lag of the 20 Hz drive tips over:
    sampled-data roots (:func:`sampled_loop_roots`) +0.108 +- 2.950i and +0.078 +-
    2.292i 1/s (+0.047/+0.038 on the continuous check :func:`agents.controllers.pid.table_loop_roots`;
    -0.028/-0.005 with an ideal drive) against -0.008 +- 2.593i open loop; 60 s at the
    critical scenario SI_bha 1.11, stick 21.8 % (open loop 0.838, 7.2 %).

    **The implementation (``structure="speed"``, default): SoftSpeed on a stiff speed
    loop.**  As on an industrial drive, the drive keeps a stiff speed loop and
    SoftSpeed modifies its speed command with the measured pipe torque at the
    surface ``T_s``: the table is commanded to move as the K&N-tuned *virtual* drive
    of inertia ``J_v`` would under that torque::

        w_cmd = w_d - F(s) (T_s - T_s0),   F(s) = s / (J_v s^2 + Kp s + Ki)
        (J_v v' = -Kp v - Ki int v - (T_s - T_s0),  w_cmd = w_d + v)

    so the pipe sees ``Z_d = J_v s + Kp + Ki/s`` (``Kp = Z``, ``Ki = w_s^2 J_v``: the
    K&N rule) as far as the speed loop is stiff; ``F(0) = 0``: the mean speed stays
    ``w_d`` whatever the mean torque (``T_s0``, the first sample, only starts it
    bumpless).  The speed loop hides the real table inertia, so ``J_v`` is a design
    choice: ``Q = w_s J_v / Z`` sets the absorption band, and ``J_v = Z / (2 w_s)``
    (``Q = 1/2``; **58.3 kg m^2**, ``Ki`` = **392 N m/rad**, default
    ``inertia="critical"``) is the one whose compliance returns fastest to ``w_d``:
    ``F``'s poles are then the double real pole ``-w_s`` (the largest decay rate
    over ``J_v``: below it one real pole slows towards 0, above it the pair turns
    oscillatory with real part ``-Z/(2 J_v)``), with the widest band that still has
    no resonance of its own.  ``inertia="table"`` takes the physical ``J_rt,eff``
    (``Q`` = 18) on the same structure: stable when sampled (-0.023 +- 3.02i, -0.046
    +- 2.23i) but narrow-band (60 s: SI_bha 0.829, stick 3.1 %).

    The speed loop is a PI on ``w_cmd - w_rt`` commanding motor torque through
    :class:`~agents.controllers.pid.TorqueDrive`, tuned like Z-Torque's
    (:func:`~agents.controllers.pid.pi_for_margin`, crossover 1.0 Hz, 60 deg) but on the loop it
    actually closes: the command depends on the measured torque, so the plant seen
    by the PI is ``(w_rt + F T_s) / T_m`` of the exact delayed linear model (the
    table admittance alone leaves the compliance pair at -0.058 +- 5.54i).  Default
    scenario: ``Kp_speed`` = 1.72e4 N m s/rad, ``Ki_speed`` = 1.29e4 N m/rad.
    The compliance is integrated at the control period (semi-implicit Euler,
    ``w_s dt`` = 0.13).

    Sampled-data closed loop (:func:`sampled_loop_roots`, the controller's own
    discrete equations on the exact-ZOH linear model): torsional pair -0.57 +- 1.05i
    1/s (damping ratio 0.48; open loop -0.008 +- 2.593i), speed/compliance pair
    -1.16 +- 5.05i (the motor's 2.1 Hz pair, -0.10 +- 13.28i open loop, absorbed in
    it); the open-loop pair -0.11 +- 16.02i and the 3.95 Hz axial bit bounce
    (+3.84 + 24.85i sampled) are out of the table's reach.  60 s at the critical
    scenario (``scripts/benchmark.py``): SI_bha 0.758, no sticking (open loop 0.838,
    7.2 %; Z-Torque 0.746).

    Surface signals only (``w_rt``, ``surface_torque``, ``motor_torque``, ``I_m``);
    the drawworks at its nominal voltage, the absorber at the episode-start setting;
    the speed integral stops while the voltage is beyond 0 .. 1.5 ``V_CD,nom`` in the
    error's direction (anti-windup).

    Parameters
    ----------
    kp, ki : float, optional
        Override the K&N gains (``ki`` then fixes ``J_v = ki / w_s^2`` in the speed
        structure).
    impedance : {"pipe", "lumped"}
        ``Z`` from the pipe section (default) or ``sqrt(K J)``.
    inertia : {"critical", "table"} or float
        ``J_v`` (speed structure): ``Z/(2 w_s)``, ``J_rt,eff`` or a value [kg m^2].
    structure : {"speed", "torque"}
        SoftSpeed on a speed loop (default) or the direct torque PI (kept for
        reference: unstable at the 20 Hz control period, see above).
    f_speed, pm_speed : float
        Speed-loop crossover [Hz] and phase margin [deg].
    """

    name = "soft_torque"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", kp: float | None = None,
                 ki: float | None = None, impedance: str = "pipe",
                 inertia: str | float = "critical", structure: str = "speed",
                 f_speed: float = 1.0, pm_speed: float = 60.0):
        super().__init__(env, obs_mode)
        sc = episode_scenario(self.env, type(self).__name__)
        p = sc.params
        if impedance not in ("pipe", "lumped"):
            raise ValueError(f"impedance must be 'pipe' or 'lumped', got {impedance!r}")
        if structure not in ("speed", "torque"):
            raise ValueError(f"structure must be 'speed' or 'torque', got {structure!r}")
        self.sc = sc
        self.structure = structure
        self.Z = pipe_impedance(p) if impedance == "pipe" else math.sqrt(p.K * p.J)
        self.f_tune = torsional_frequency(sc)
        w_s = 2 * math.pi * self.f_tune
        self.kp = self.Z if kp is None else float(kp)
        if structure == "torque":
            self.J_v = p.J_rt_eff
        elif inertia == "critical":
            self.J_v = self.kp / (2 * w_s)
        elif inertia == "table":
            self.J_v = p.J_rt_eff
        elif isinstance(inertia, (int, float)) and inertia > 0:
            self.J_v = float(inertia)
        else:
            raise ValueError(f"inertia must be 'critical', 'table' or > 0, got {inertia!r}")
        if ki is not None:
            self.ki = float(ki)
            if structure == "speed":
                self.J_v = self.ki / w_s ** 2
        else:
            self.ki = w_s ** 2 * self.J_v
        self.drive = TorqueDrive(p, self.control_dt)
        dt = self.control_dt
        # compliance J_v v' = -kp v - ki x - dT_s, x' = v (semi-implicit Euler)
        a11, a12 = 1.0 - self.kp * dt / self.J_v, -self.ki * dt / self.J_v
        self._F = ((a11, a12), (dt * a11, 1.0 + dt * a12))
        self._G = (-dt / self.J_v, -dt * dt / self.J_v)
        if structure == "speed":
            w_c = 2 * math.pi * f_speed
            lm = linearize(sc)
            self.kp_speed, self.ki_speed = pi_for_margin(
                self._speed_plant(lm, 1j * w_c), w_c, pm_speed)
        else:
            self.kp_speed = self.ki_speed = None
        self.reset()

    def _speed_plant(self, lm, s: complex) -> complex:
        """``(w_rt + F(s) T_s) / T_m`` of the exact delayed model: what the speed PI
        sees when its command is ``w_d - F T_s``."""
        from .pid import _O

        H = lm.transfer(s)
        F = s / (self.J_v * s * s + self.kp * s + self.ki)
        return complex((H[_O["w_rt"], 0] + F * H[_O["surface_torque"], 0])
                       / H[_O["motor_torque"], 0])

    @classmethod
    def from_env(cls, env, **kwargs):
        return cls(env, **_init_env(env, kwargs))

    @property
    def tuning(self) -> dict:
        return {"Z": self.Z, "f_tune_hz": self.f_tune, "kp": self.kp, "ki": self.ki,
                "J_v": self.J_v, "structure": self.structure, "kp_speed": self.kp_speed,
                "ki_speed": self.ki_speed}

    def reset(self, seed=None):
        self._int = None
        self._v = self._x = 0.0
        self._ts0 = None
        self.sc = self.env.scenario or self.sc

    def _command(self, ts: float) -> float:
        """Advance the compliance by one period; the speed-command deviation ``v``."""
        if self._ts0 is None:
            self._ts0 = ts
        (a11, a12), (a21, a22) = self._F
        dT = ts - self._ts0
        v, x = self._v, self._x
        self._v = a11 * v + a12 * x + self._G[0] * dT
        self._x = a21 * v + a22 * x + self._G[1] * dT
        return self._v

    def act(self, obs, info):
        m = self.measure(info)
        sc = self.sc
        if self.structure == "torque":
            kp, ki, e = self.kp, self.ki, sc.wd - m["w_rt"]
        else:
            kp, ki = self.kp_speed, self.ki_speed
            e = sc.wd + self._command(m["surface_torque"]) - m["w_rt"]
        if self._int is None:
            self._int = m["motor_torque"] - kp * e
        torque = kp * e + self._int
        v_cd = self.drive.voltage(torque, m)
        if not saturates(v_cd, 0.0, 1.5 * sc.v_cd, e):
            self._int += ki * e * self.control_dt
        return self.action(v_cd=v_cd, v_c=sc.v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)

    def discrete_matrices(self):
        """The controller as the discrete linear system of its deviations
        ``xc+ = Ac xc + Bc y``, ``dV_CD = Cc xc + Dc y`` with ``y = (w_rt,
        surface_torque, motor_torque, I_m)`` (no saturation): for
        :func:`sampled_loop_roots`."""
        import numpy as np

        g, row = _drive_rows(self.drive)
        dt = self.control_dt
        ew = np.array([-1.0, 0.0, 0.0, 0.0])
        if self.structure == "torque":
            return (np.eye(1), (self.ki * dt * ew)[None, :], np.array([g]),
                    g * self.kp * ew + row)
        F, G = np.array(self._F), np.array(self._G)
        ts = np.array([0.0, 1.0, 0.0, 0.0])
        ec = np.array([F[0, 0], F[0, 1], 0.0])  # e = v+ - w_rt, states (v, x, int)
        ey = G[0] * ts + ew
        Ac, Bc = np.zeros((3, 3)), np.zeros((3, 4))
        Ac[:2, :2], Bc[:2] = F, np.outer(G, ts)
        Ac[2] = self.ki_speed * dt * ec
        Ac[2, 2] += 1.0
        Bc[2] = self.ki_speed * dt * ey
        Cc = g * (self.kp_speed * ec + np.array([0.0, 0.0, 1.0]))
        return Ac, Bc, Cc, g * self.kp_speed * ey + row


class ZTorque(Controller):
    """Dwars' Z-Torque: torque feedback that matches the pipe impedance.

    Speed command ``w_cmd = w_d - (T_s - T_s,mean) / Z`` with ``T_s`` the measured
    pipe torque at the surface (``surface_torque``), ``T_s,mean`` its first-order
    low-pass (time constant ``tau_mean`` = 5 s, ~2 stick-slip periods: the
    high-pass / drift compensation that keeps the mean table speed at ``w_d`` and
    lets the torsional waves at 0.41 Hz through with < 3 deg phase error) and ``Z =
    I_p sqrt(G_p rho_b)`` = 302.3 N m s/rad.  A torsional wave reaching the surface
    then sees the table move with ``delta w_rt = -delta T / Z``: the non-reflecting
    termination of the pipe.

    The speed command is realised by a stiff speed loop: a PI on ``w_cmd - w_rt``
    commanding motor torque (:class:`~agents.controllers.pid.TorqueDrive`), tuned by
    :func:`~agents.controllers.pid.pi_for_margin` on the table admittance of the linear model
    for a crossover of 1.0 Hz (2.4x the torsional mode, within the one-period current
    loop's bandwidth and the 10 Hz Nyquist rate) with a 60 deg margin: at the
    default scenario ``Kp`` = 1.14e4 N m s/rad, ``Ki`` = 4.13e4 N m/rad.  On the
    linear model (:func:`agents.controllers.pid.table_loop_roots`) the torsional pair moves
    from -0.008 +- 2.593i (open loop) to -1.40 +- 1.48i 1/s (damping ratio 0.69);
    the speed loop's own pair is at -0.83 +- 6.28i, the axial 3.95 Hz bit-bounce
    root (+3.864 + 24.85i) is out of the table's reach.

    Parameters
    ----------
    tau_mean : float
        Time constant of the mean-torque low-pass [s].
    f_speed, pm_speed : float
        Speed-loop crossover [Hz] and phase margin [deg].
    impedance : {"pipe", "lumped"}
    """

    name = "z_torque"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", tau_mean: float = 5.0,
                 f_speed: float = 1.0, pm_speed: float = 60.0, impedance: str = "pipe"):
        super().__init__(env, obs_mode)
        sc = episode_scenario(self.env, type(self).__name__)
        p = sc.params
        self.sc = sc
        self.Z = pipe_impedance(p) if impedance == "pipe" else math.sqrt(p.K * p.J)
        self.tau_mean = float(tau_mean)
        w_c = 2 * math.pi * f_speed
        lm = linearize(sc)
        self.kp, self.ki = pi_for_margin(table_admittance(lm, 1j * w_c), w_c, pm_speed)
        self.drive = TorqueDrive(p, self.control_dt)
        self.reset()

    @classmethod
    def from_env(cls, env, **kwargs):
        return cls(env, **_init_env(env, kwargs))

    @property
    def tuning(self) -> dict:
        return {"Z": self.Z, "tau_mean_s": self.tau_mean, "kp": self.kp, "ki": self.ki}

    def reset(self, seed=None):
        self._int = None
        self._tmean = None
        self.sc = self.env.scenario or self.sc

    def act(self, obs, info):
        m = self.measure(info)
        sc = self.sc
        ts = m["surface_torque"]
        if self._tmean is None:
            self._tmean = ts
        a = self.control_dt / (self.tau_mean + self.control_dt)
        self._tmean += a * (ts - self._tmean)
        w_cmd = sc.wd - (ts - self._tmean) / self.Z
        e = w_cmd - m["w_rt"]
        if self._int is None:
            self._int = m["motor_torque"] - self.kp * e
        torque = self.kp * e + self._int
        v_cd = self.drive.voltage(torque, m)
        if not saturates(v_cd, 0.0, 1.5 * sc.v_cd, e):
            self._int += self.ki * e * self.control_dt
        return self.action(v_cd=v_cd, v_c=sc.v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)
