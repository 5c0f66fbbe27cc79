"""PID baseline: a PI speed loop on the rotary table and a PI feed loop on the
drawworks, both tuned on the linearised delay model (:mod:`drill_env.analysis.linear`).

Shared pieces (also used by :mod:`agents.controllers.softtorque`):

* :func:`pi_for_margin` -- the PI gains giving a crossover ``w_c`` with phase margin
  ``pm`` on a plant known by its frequency response at ``w_c`` (exact loop shaping);
* :func:`table_admittance` -- the table speed per motor torque ``w_rt / T_m`` of the
  exact delayed linear model (the ratio of its ``V_CD -> w_rt`` and ``V_CD ->
  motor_torque`` responses: ``V_CD`` acts only through the motor torque);
* :class:`TorqueDrive` -- realises a motor-torque command on the rotary-table voltage
  with the DC-motor model (a current loop from surface measurements).
"""

from __future__ import annotations

import math

import numpy as np

from drill_env._support.fixedla import round_design
from drill_env.analysis.linear import OUTPUT_NAMES, linearize

from .base import Controller, episode_scenario

_O = {n: i for i, n in enumerate(OUTPUT_NAMES)}


def pi_for_margin(P: complex, w_c: float, pm_deg: float) -> tuple[float, float]:
    """PI gains ``(Kp, Ki)`` of ``C(s) = Kp + Ki/s`` with ``|C P| = 1`` and
    ``arg(C P) = -180 deg + pm`` at ``s = j w_c``.

    Raises ``ValueError`` when the PI cannot give that margin there (a PI adds a
    phase in ``(-90, 0)`` deg only).  The gains are rounded by
    :func:`drill_env._support.fixedla.round_design`: ``P`` comes from LAPACK solves (the linear
    model's transfer function), whose last bits depend on the BLAS kernel.
    """
    c = np.exp(1j * math.radians(pm_deg - 180.0)) / complex(P)
    kp, ki = round_design(float(c.real)), round_design(float(-c.imag * w_c))
    if not (kp > 0 and ki > 0):
        raise ValueError(f"no PI gives a {pm_deg} deg margin at {w_c:.3g} rad/s on a plant "
                         f"with phase {math.degrees(np.angle(P)):.1f} deg")
    return kp, ki


def saturates(u: float, lo: float, hi: float, e: float) -> bool:
    """Anti-windup (conditional integration): True when the command ``u`` is beyond
    the actuator range ``[lo, hi]`` and the error ``e`` would push it further (the
    integral is then frozen for the step)."""
    return (u >= hi and e > 0) or (u <= lo and e < 0)


def table_admittance(lm, s: complex) -> complex:
    """``w_rt / T_m`` [rad/s per N m] of the linear model ``lm`` at ``s`` (exact,
    delays included): the rotary-table + string admittance seen by the motor."""
    H = lm.transfer(s)
    return complex(H[_O["w_rt"], 0] / H[_O["motor_torque"], 0])


def table_loop_roots(scenario, kp: float, ki: float, z: float | None = None,
                     tau_mean: float = 5.0, t_c: float = 0.05, pade_order: int = 6,
                     k: int = 8):
    """Rightmost closed-loop eigenvalues [1/s] of the table PI (``T* = kp e + ki int
    e``, ``e = w_ref - w_rt``) through the continuous :class:`TorqueDrive` law on the
    Pade model of :func:`drill_env.analysis.linear.linearize` (``reduced=True``).  With ``z``
    the Z-Torque reference ``w_ref = -(T_s - T_mean)/z`` (``T_mean`` a first-order
    low-pass of ``tau_mean``); otherwise ``w_ref = 0`` (deviations).  A design
    check: the sampling at the control period is not modelled."""
    lm = linearize(scenario)
    sys = lm.pade(order=pade_order, reduced=True)
    A, B, C = np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C)
    on = list(sys.output_labels)
    cw, cI, cT = (C[on.index(n)] for n in ("w_rt", "I_m", "surface_torque"))
    r = scenario.params.rotary
    kn, R, L = r.K_mo * r.n_o, r.R_mo, r.L_i
    n = A.shape[0]
    ex, em = (-cw, 0.0) if z is None else (-cw - cT / z, 1.0 / z)
    g = (R + L / t_c) / kn
    vx = g * kp * ex + kn * cw - (L / t_c) * cI
    bv = B[:, 0]
    Acl = np.zeros((n + 2, n + 2))
    Acl[:n, :n] = A + np.outer(bv, vx)
    Acl[:n, n] = bv * g
    Acl[:n, n + 1] = bv * g * kp * em
    Acl[n, :n] = ki * ex
    Acl[n, n + 1] = ki * em
    if z is None:
        Acl[n + 1, n + 1] = -1.0
    else:
        Acl[n + 1, :n] = cT / tau_mean
        Acl[n + 1, n + 1] = -1.0 / tau_mean
    ev = np.linalg.eigvals(Acl)
    return ev[np.argsort(-ev.real)][:k]


class TorqueDrive:
    """Turns a motor-torque command into the rotary-table voltage.

    The DC-motor model ``L_i I' = V - R_mo I - K_mo n_o w_rt``, motor torque
    ``T_m = K_mo n_o I``, gives for the current ``I* = T*/(K_mo n_o)``::

        V = R_mo I* + K_mo n_o w_rt^ + L_i (I* - I_m) / T_c

    the steady-state law ``V = R_mo I + K_mo n_o w_rt`` plus an inductive current
    correction (a current loop of time constant ``T_c``, default one control period,
    0.05 s: deadbeat over a period), with ``w_rt^`` the table speed
    predicted to the middle of the coming period from the surface torque balance
    ``J_rt,eff dw_rt/dt = T_m - T_surface``.  Without the current term the current
    would follow ``I*`` only with the armature's ``L_i/R_mo`` = 5 s, and the motor's
    2.1 Hz electromechanical resonance would stay undamped.  The lag of this loop
    matters for torque-commanding impedance controllers: on the linear model (Pade 6,
    :func:`table_loop_roots`) SoftTorque in its torque-command form
    (``structure="torque"``) has a torsional pair at real part +0.11 1/s with
    ``T_c`` = 0.1 s, +0.047 with 0.05 s and -0.028 with an ideal (5 ms) loop; the
    sampled loop cannot go below one period, which is why the default SoftTorque
    acts on the speed command instead (see :mod:`agents.controllers.softtorque`).  Reads only surface
    signals (``w_rt``, ``I_m``, ``motor_torque``, ``surface_torque``).
    """

    def __init__(self, params, control_dt: float, t_c: float | None = None):
        r = params.rotary
        self.kn = r.K_mo * r.n_o
        self.R, self.L = r.R_mo, r.L_i
        self.J = params.J_rt_eff
        self.dt = float(control_dt)
        self.t_c = self.dt if t_c is None else float(t_c)

    def voltage(self, torque_cmd: float, m: dict) -> float:
        i_cmd = torque_cmd / self.kn
        wdot = (m["motor_torque"] - m["surface_torque"]) / self.J
        w_hat = m["w_rt"] + 0.5 * self.dt * wdot
        return self.R * i_cmd + self.kn * w_hat + self.L * (i_cmd - m["I_m"]) / self.t_c


class PIDController(Controller):
    """PI table-speed loop (through a motor-torque/current loop) and a PI feed loop.

    **Table.**  A PI on the table-speed error ``w_d - w_rt`` commands the motor
    torque, realised on ``V_CD`` by :class:`TorqueDrive` (whose back-EMF term
    ``K_mo n_o w_rt`` is the nominal voltage ``K_mo n_o w_d`` at the set-point: the
    feed-forward).  The voltage itself is a poor actuator for a speed PI: the
    ``V_CD -> w_rt`` response of the linear model is flat (1/(K_mo n_o) = 0.023
    rad/s/V) up to the motor's 2.1 Hz resonance, where it peaks 51 times higher
    with zeta < 0.01, so any integral crossover above ~0.02 Hz has no gain margin.
    Through the torque loop the plant is the table + string admittance
    ``w_rt/T_m`` of the exact delayed model (:func:`table_admittance`; at low
    frequency ``1/((J_rt,eff + J) s)``).  Gains: :func:`pi_for_margin` at the
    crossover ``f_c`` = 0.1 Hz (a quarter of the 0.42 Hz torsional mode) with a
    60 deg phase margin.  At the default scenario: ``Kp`` = 1.32e3 N m s/rad,
    ``Ki`` = 4.63e2 N m/rad (integral zero at 0.056 Hz); closed-loop torsional root
    on the linear model (:func:`table_loop_roots`) -0.028 + 2.686i 1/s (open loop
    -0.008 + 2.593i); the 3.95 Hz axial bit-bounce root (+3.864 + 24.85i) is
    untouched: no table loop reaches it.

    **Feed.**  A PI on the block-velocity error ``V_d - v_top`` (surface) on
    ``V_c`` around the nominal ``V_c``: the linear ``V_c -> v_top`` response is
    static (8.65e-4 m/s/V, phase > -3 deg below 2 Hz), so no PI can give less than
    a 90 deg margin; the design takes the crossover at 0.05 Hz with a 100 deg
    margin (:func:`pi_for_margin`): ``Kp`` = 206 V s/m, ``Ki`` = 357 V/m at the
    default scenario (a slow ROP-holding loop; it must stay well below the
    drawworks' 2-3 Hz ringing).  ``feed="wob"`` regulates instead the surface WOB
    estimate (hanging weight - hook load) to the operating point's WOB, crossover
    0.05 Hz, 100 deg, on the ``V_c -> hook_load`` response.

    Both integrators stop while their voltage is beyond the action range (0 ..
    1.5 ``V_CD,nom``, 0 .. 2 ``V_c,nom``) in the error's direction (conditional
    integration, :func:`saturates`).  The absorber is held at the episode-start setting.  Surface signals only, so it
    runs in both observation modes.

    Parameters
    ----------
    f_c, pm_deg : float
        Table loop crossover [Hz] and phase margin [deg] (0.1, 60).
    feed : {"velocity", "wob"}
    f_feed, pm_feed : float
        Feed loop crossover [Hz] and phase margin [deg] (0.05, 100).
    """

    name = "pid"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", f_c: float = 0.1, pm_deg: float = 60.0,
                 feed: str = "velocity", f_feed: float = 0.05, pm_feed: float = 100.0):
        super().__init__(env, obs_mode)
        if feed not in ("velocity", "wob"):
            raise ValueError(f"feed must be 'velocity' or 'wob', got {feed!r}")
        sc = episode_scenario(self.env, type(self).__name__)
        self.sc = sc
        self.feed = feed
        lm = linearize(sc)
        self.lm = lm
        w_c = 2 * math.pi * f_c
        self.kp, self.ki = pi_for_margin(table_admittance(lm, 1j * w_c), w_c, pm_deg)
        w_f = 2 * math.pi * f_feed
        H = lm.transfer(1j * w_f)
        if feed == "velocity":
            P_f = H[_O["v_top"], 1]
        else:  # WOB estimate = W_hang - hook load: the sign flips
            P_f = -H[_O["hook_load"], 1]
        self.kp_f, self.ki_f = pi_for_margin(P_f, w_f, pm_feed)
        self.drive = TorqueDrive(sc.params, self.control_dt)
        self.w_hang = sc.params.total_weight
        self.wob_ref = float(lm.op.wob)
        self.reset()

    @classmethod
    def from_env(cls, env, **kwargs):
        if env.unwrapped.scenario is None:
            env.reset(seed=0)
        kwargs.setdefault("obs_mode", getattr(env.unwrapped, "obs_set", "full"))
        return cls(env, **kwargs)

    @property
    def tuning(self) -> dict:
        return {"kp": self.kp, "ki": self.ki, "kp_feed": self.kp_f, "ki_feed": self.ki_f,
                "feed": self.feed}

    def reset(self, seed=None):
        self._int_t = None  # torque integrator, initialised bumpless at the first step
        self._int_f = 0.0
        self.sc = self.env.scenario or self.sc

    def act(self, obs, info):
        m = self.measure(info)
        sc = self.sc
        e = sc.wd - m["w_rt"]
        if self._int_t is None:
            self._int_t = m["motor_torque"] - self.kp * e
        torque = self.kp * e + self._int_t
        v_cd = self.drive.voltage(torque, m)
        if not saturates(v_cd, 0.0, 1.5 * sc.v_cd, e):
            self._int_t += self.ki * e * self.control_dt
        if self.feed == "velocity":
            ef = sc.vd - m["v_top"]
        else:
            ef = self.wob_ref - (self.w_hang - m["hook_load"])
        v_c = sc.v_c + self.kp_f * ef + self._int_f
        if not saturates(v_c, 0.0, 2.0 * sc.v_c, ef):
            self._int_f += self.ki_f * ef * self.control_dt
        return self.action(v_cd=v_cd, v_c=v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)
