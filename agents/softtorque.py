"""The industrial torsional-vibration controllers on the rotary table.

* :class:`SoftTorque` -- the tuned PI speed controller of Kyllingstad & Nessjoen
  (2009, SPE/IADC 119660, "SoftSpeed"/"SoftTorque"): the top drive made to look, at
  the stick-slip frequency, like a damper matched to the drill pipe's torsional
  impedance, so torsional waves arriving at the surface are absorbed instead of
  reflected.
* :class:`ZTorque` -- the Z-Torque / torque-feedback impedance matching of Dwars
  (2015, SPE/IADC 173042): the speed command is lowered by the measured pipe
  torque at the surface divided by the impedance (its slow mean removed), realised
  by a stiff speed loop.

Both read only surface signals (``w_rt``, ``surface_torque``, ``motor_torque``,
``I_m``), hold the drawworks at its nominal voltage and the absorber at the
episode-start setting, and realise motor torque on the rotary-table voltage with
:class:`agents.pid.TorqueDrive` (the DC-motor model); the integral stops while the
voltage is beyond 0 .. 1.5 ``V_CD,nom`` in the error's direction (anti-windup).
"""

from __future__ import annotations

import math

from drill_env.linear import linearize

from .base import Controller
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
    among the Pade model's eigenvalues; ``sqrt(K/J)/(2 pi)`` if that fails."""
    import numpy as np

    p = scenario.params
    w0 = math.sqrt(p.K / p.J)
    try:
        sys = linearize(scenario).pade(order=6, reduced=True)
        ev = np.linalg.eigvals(sys.A)
        ev = ev[ev.imag > 0]
        k = int(np.argmin(np.abs(ev.imag - w0)))
        if abs(ev[k].imag - w0) < 0.2 * w0:
            return float(ev[k].imag / (2 * math.pi))
    except (ValueError, np.linalg.LinAlgError):
        pass
    return w0 / (2 * math.pi)


def _init_env(env, kwargs):
    if env.unwrapped.scenario is None:
        env.reset(seed=0)
    kwargs.setdefault("obs_mode", getattr(env.unwrapped, "obs_set", "full"))
    return kwargs


class SoftTorque(Controller):
    """Kyllingstad & Nessjoen's tuned PI speed controller (SoftTorque/SoftSpeed).

    Motor torque ``T = T_0 + Kp (w_d - w_rt) + Ki int (w_d - w_rt) dt`` (``T_0``
    the measured motor torque at the episode start: bumpless), realised on ``V_CD``
    with the DC-motor model (:class:`~agents.pid.TorqueDrive`: ``V = R_mo I +
    K_mo n_o w_rt`` with ``I = T/(K_mo n_o)``, plus a one-period current loop).

    Tuning (the paper's rules, from the rig's parameters):

    * ``Kp = Z = I_p sqrt(G_p rho_b)`` = 1.219e-5 m^4 x sqrt(76.9 GPa x 8000 kg/m^3)
      = **302.3 N m s/rad**: the drill pipe's characteristic impedance (the
      lumped model's analogue ``sqrt(K J)`` = 355.7; ``impedance="lumped"``).
    * ``Ki = (2 pi f_tune)^2 J_rt,eff`` with ``f_tune`` the stick-slip frequency:
      the linear model's torsional root 2.593 rad/s = 0.413 Hz
      (:func:`torsional_frequency`; ``sqrt(K/J)/(2 pi)`` = 0.419 Hz), ``J_rt,eff``
      = 2122 kg m^2: **Ki = 1.427e4 N m/rad**.  The table inertia and the integral
      "spring" then resonate at ``f_tune``, where the controller's mechanical
      impedance is the pure damping ``Kp = Z``.

    On this rig the rule does not damp the torsional mode: the table is 16 times
    the bit's inertia, so the tuned table resonance and the string mode split into
    two lightly damped pairs, and the torque loop's lag (one 0.05 s control period)
    tips them over: on the linear model (:func:`agents.pid.table_loop_roots`) the
    pairs are +0.047 +- 2.945i and +0.038 +- 2.271i 1/s (-0.028 and -0.005 with an
    ideal torque drive), against -0.008 +- 2.593i open loop.  Reported as it is.

    Parameters
    ----------
    kp, ki : float, optional
        Override the tuned gains.
    impedance : {"pipe", "lumped"}
        ``Z`` from the pipe section (default) or ``sqrt(K J)``.
    """

    name = "soft_torque"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", kp: float | None = None,
                 ki: float | None = None, impedance: str = "pipe"):
        super().__init__(env, obs_mode)
        sc = self.env.scenario
        if sc is None:
            raise RuntimeError("reset the env before building the controller")
        p = sc.params
        if impedance not in ("pipe", "lumped"):
            raise ValueError(f"impedance must be 'pipe' or 'lumped', got {impedance!r}")
        self.sc = sc
        self.Z = pipe_impedance(p) if impedance == "pipe" else math.sqrt(p.K * p.J)
        self.f_tune = torsional_frequency(sc)
        self.kp = self.Z if kp is None else float(kp)
        self.ki = (2 * math.pi * self.f_tune) ** 2 * p.J_rt_eff if ki is None else float(ki)
        self.drive = TorqueDrive(p, self.control_dt)
        self.reset()

    @classmethod
    def from_env(cls, env, **kwargs):
        return cls(env, **_init_env(env, kwargs))

    @property
    def tuning(self) -> dict:
        return {"Z": self.Z, "f_tune_hz": self.f_tune, "kp": self.kp, "ki": self.ki}

    def reset(self, seed=None):
        self._int = None
        self.sc = self.env.scenario or self.sc

    def act(self, obs, info):
        m = self.measure(info)
        sc = self.sc
        e = sc.wd - m["w_rt"]
        if self._int is None:
            self._int = m["motor_torque"] - self.kp * e
        torque = self.kp * e + self._int
        v_cd = self.drive.voltage(torque, m)
        if not saturates(v_cd, 0.0, 1.5 * sc.v_cd, e):
            self._int += self.ki * e * self.control_dt
        return self.action(v_cd=v_cd, v_c=sc.v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)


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
    commanding motor torque (:class:`~agents.pid.TorqueDrive`), tuned by
    :func:`~agents.pid.pi_for_margin` on the table admittance of the linear model
    for a crossover of 1.0 Hz (2.4x the torsional mode, within the one-period current
    loop's bandwidth and the 10 Hz Nyquist rate) with a 60 deg margin: at the
    default scenario ``Kp`` = 1.14e4 N m s/rad, ``Ki`` = 4.13e4 N m/rad.  On the
    linear model (:func:`agents.pid.table_loop_roots`) the torsional pair moves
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
        sc = self.env.scenario
        if sc is None:
            raise RuntimeError("reset the env before building the controller")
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
