"""The semi-active classics of the MR-damper literature as absorber controllers, each
reading only what a downhole tool at the MRE-F absorber measures, and each combined
with SoftTorque on the surface.

The absorber (``drill_env/sim/dynamics.py``) sits between the BHA (mass ``m_a`` ~ 50 t,
position ``x_a``, velocity ``v_a``, positive downward) and the bit (``m_bit`` = 120 kg,
``x_bit``, ``v_bit``).  It carries the WOB through a spring of commanded stiffness
``K_mr`` and a damper of commanded damping ``C_mr``: with the compression rate
``s = v_a - v_bit`` the damper pushes the bit down and the BHA up with the force
``f = C_mr s``.  A semi-active device only chooses ``C_mr`` in ``[C_min, C_max]``
(1 % .. 100 % of 5.13e4 N s/m) and ``K_mr`` (0.001 % .. 100 % of 7.54e9 N/m); it can
only dissipate: ``f s = C_mr s^2 >= 0`` (and a change of ``K_mr`` never raises the
spring's stored energy, :func:`drill_env.sim.dynamics.apply_inputs`).

Laws (each a :class:`SemiActiveAbsorber`; tuning in a dataclass whose defaults are the
constants tuned once on the training box, :func:`tune`):

* :class:`Skyhook` (Karnopp, Crosby & Harwood 1974, on-off version): the BHA is the
  "sprung" mass; the ideal damper between the BHA and an inertial "sky" would apply
  ``-c v_abs`` to the BHA, with ``v_abs = v_a - V_d`` the BHA's velocity relative to
  the steady feed.  The absorber pushes the BHA with ``-f = -C s``, so it can help
  only when ``v_abs s > 0``: ``C = C_max`` then, ``C_min`` otherwise.
* :class:`Groundhook` (Valasek et al. 1997): the same for the "unsprung" bit, whose
  damper to the ground would apply ``-c v_bit,abs`` (``v_bit,abs = v_bit - V_d``); the
  absorber pushes the bit with ``+f = C s``: ``C = C_max`` when ``v_bit,abs s < 0``.
* :class:`OnOff` (the relative displacement-velocity on-off / bang-bang of Rakheja &
  Sankar 1985): damper on while the absorber deflects away from its mean deflection
  (the spring and damper forces act the same way, ``q s > 0`` with ``q`` the dynamic
  compression), off while the spring returns (they would oppose).  Optionally the
  stiffness switches with it (``k_off_pct``): stiff while deflecting, soft while
  returning, which with the device's energy-safe stiffness law dissipates the spring
  energy at the switch.
* :class:`ClippedOptimal` (Dyke, Spencer, Sain & Carlson 1996): an LQG design of the
  ideal *active* absorber force ``f_des`` on the linearised axial chain (BHA, bit, the
  pipe spring to a top moving at the nominal feed, the rock's cutting stiffness;
  :func:`design_clipped_optimal`), realised by the damper as far as passivity allows:
  ``C = clip(f_des / s, C_min, C_max)`` (``mode="clip"``, the default), or Dyke's
  on-off rule ``C = C_max`` if ``(f_des - f) f > 0`` else ``C_min`` with ``f = C s``
  the damper's present force (``mode="dyke"``).

The tuning run and the benchmark results: the documentation page "The semi-active
classics" (``docs/notes/semiactive.rst``).

Downhole-local measurements (:data:`DOWNHOLE_SIGNALS`)
------------------------------------------------------
The absorber's controller runs in the tool at the absorber; it reads, through
``self.measure(info)`` (:class:`agents.controllers.base.Measurements`) and nothing else, only these
physical signals (SI) -- exact under ``obs_mode="full"``; under ``"field"`` (the env's
``sensing="field"`` preset; the laws are ``side="downhole"``) as the tool measures them,
with the preset's downhole sensor noise at the control rate and no telemetry delay
(``tool_*`` of :data:`drill_env.task.sensing.FIELD_INFO_KEYS`):

=========  =====================================================================
signal     how a downhole tool measures it
=========  =====================================================================
``t``      the tool's own clock
``v_a``    BHA axial velocity: the tool's axial accelerometer on the BHA side,
           integrated.  An integrated accelerometer has no absolute DC level; the
           laws use only ``v_a - V_d``, the deviation from the feed set-point
           ``V_d`` (programmed into the tool before the run or downlinked), which
           is what a high-passed integrated accelerometer gives plus the known
           steady rate of penetration (the steady ROP is within 1 % of ``V_d``)
``x_a``,   read only as the difference ``x_bit - x_a``: the relative displacement
``x_bit``  across the absorber, an LVDT / magnetic position sensor inside the
           device (the tool knows its own stroke, not the absolute positions)
``v_a``,   likewise ``v_bit - v_a``: the relative velocity across the absorber
``v_bit``  (the LVDT differentiated, or a velocity coil); ``v_bit`` enters only
           through ``v_a + (v_bit - v_a)``, the accelerometer plus the stroke rate
``wob``    weight on bit: the strain-gauge sub between absorber and bit
``tob``    torque on bit: the same sub
``w``      bit rotary speed: a magnetometer in the tool
=========  =====================================================================

Nothing at the surface (table speed, hook load, block position, motor currents) and
no rock or bit-wear parameter is read.  The controllers run with ``obs="full"``
because :class:`~agents.controllers.base.Measurements` has no downhole-only mode (``"surface"``
hides exactly these signals); :meth:`SemiActiveAbsorber.local` then keeps only
:data:`DOWNHOLE_SIGNALS` of what it returns, so a signal outside the set cannot be
used by mistake (``tests/controllers/test_semiactive.py`` feeds a dict with only these signals).
The clipped-optimal design uses the set-points ``w_d``, ``V_d`` (programmed) and the
nominal rock and bit of :class:`~drill_env.sim.params.RigParams` (the tool does not know
the formation), never the episode's rock.

Tuning (once, on the training box)
----------------------------------
Each law's constants are the best point of a small grid (:data:`TUNING_GRIDS`) of the
SI (BHA) of the SoftTorque composite over :data:`TUNING_SCENARIOS` -- six scenarios
drawn from the residual-PPO training box (``agents/hyperparams/ppo_residual_rock.yml``
``randomize``: 80-170 rpm, 4-10 mm/s, eps and sigma 30-90 MPa, wear flat 0.5-2.6 mm)
with ``numpy.random.default_rng(TUNING_SEED)``, checked against
``agents.bench.protocol.HELD_OUT`` -- one 20 s episode each (the training episodes' length and
steady start), seed 0, scored by the geometric mean over the six (:func:`score`:
the box's hard-rock corners sit at SI ~ 70-150 under every law and would decide an
arithmetic mean alone; a terminated episode counts as SI 1000).  Command (about 10 min
on one core of a loaded machine)::

    NUMBA_NUM_THREADS=1 python -m agents.controllers.semiactive --tune

Per-step code is Python float arithmetic and :mod:`drill_env._support.fixedla` fixed-order
products (no BLAS/LAPACK): the same action bits on every CPU.  The clipped-optimal
design (``expm``, the Riccati equations) uses LAPACK and goes through
:func:`drill_env._support.fixedla.round_design`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from drill_env.task.rig import ACTION_SETS
from drill_env._support.fixedla import matvec, round_design

from ..bench.protocol import HELD_OUT_BOX, HELD_OUT_DIGITS
from .base import Controller, episode_scenario
from .composite import Composite

__all__ = ["DOWNHOLE_SIGNALS", "SkyhookTuning", "GroundhookTuning", "OnOffTuning",
           "ClippedOptimalTuning", "FixedTuning", "SemiActiveAbsorber", "Skyhook",
           "Groundhook", "OnOff", "ClippedOptimal", "ClippedOptimalDesign",
           "design_clipped_optimal", "SoftTorqueSemiActive", "LAWS", "TRAINING_BOX",
           "TUNING_SCENARIOS", "TUNING_GRIDS", "evaluate", "score", "tune"]

#: the physical signals (names of ``info["signals"]``) a downhole tool at the absorber
#: measures; the absorber laws read nothing else (module docstring: how each is measured)
DOWNHOLE_SIGNALS = ("t", "v_a", "x_a", "x_bit", "v_bit", "wob", "tob", "w")


# -- tuning dataclasses (defaults: the constants tuned once on the training box) --------
@dataclass(frozen=True)
class FixedTuning:
    """The held absorber of the reference composite ``soft_torque_fixed``.

    Attributes
    ----------
    k_pct, c_pct : float
        Stiffness and damping [%], tuned on the training box like the laws (K 0.2 %
        beat K 0.3 %, the residual PPO's base, at C 100 %).
    """

    k_pct: float = 0.2
    c_pct: float = 100.0


@dataclass(frozen=True)
class SkyhookTuning:
    """On-off skyhook on the BHA.

    Attributes
    ----------
    k_pct : float
        Fixed absorber stiffness [% of 7.54e9 N/m].
    c_min_pct, c_max_pct : float
        The two damping levels [% of 5.13e4 N s/m].
    """

    k_pct: float = 0.2
    c_min_pct: float = 25.0
    c_max_pct: float = 100.0


@dataclass(frozen=True)
class GroundhookTuning:
    """On-off groundhook on the bit (attributes as :class:`SkyhookTuning`)."""

    k_pct: float = 0.2
    c_min_pct: float = 25.0
    c_max_pct: float = 100.0


@dataclass(frozen=True)
class OnOffTuning:
    """Relative displacement-velocity on-off (Rakheja & Sankar).

    Attributes
    ----------
    k_pct : float
        Stiffness while on [%] (and while off unless ``k_off_pct``).
    k_off_pct : float or None
        Stiffness while off [%]; None: ``k_pct`` (fixed stiffness).
    c_min_pct, c_max_pct : float
        Damping while off / on [%].
    tau_mean_s : float
        Time constant [s] of the first-order low-pass whose output is the mean
        deflection (the static compression under the WOB); the dynamic compression
        ``q`` is the deviation from it.
    """

    k_pct: float = 0.2
    k_off_pct: float | None = None
    c_min_pct: float = 25.0
    c_max_pct: float = 100.0
    tau_mean_s: float = 1.0


@dataclass(frozen=True)
class ClippedOptimalTuning:
    """Clipped-optimal control (Dyke et al. 1996) on an LQG design.

    Attributes
    ----------
    k_pct : float
        Fixed absorber stiffness [%] (in the design model and commanded).
    c_min_pct, c_max_pct : float
        Damping range [%] the command is clipped to.
    r_force : float
        LQR weight of the force: cost ``(dv_a / V_d)^2 + r_force (f / WOB_op)^2``.
    q_bit : float
        Extra weight of the bit velocity, ``q_bit (dv_bit / V_d)^2``.
    mode : {"clip", "dyke"}
        ``C = clip(f_des / s, C_min, C_max)`` or Dyke's on-off rule.
    tau_mean_s : float
        Low-pass time constant [s] of the mean WOB removed from the WOB measurement.
    """

    k_pct: float = 0.2
    c_min_pct: float = 1.0
    c_max_pct: float = 100.0
    r_force: float = 1.0
    q_bit: float = 0.0
    mode: str = "clip"
    tau_mean_s: float = 1.0


# -- the absorber controllers ---------------------------------------------------------
class SemiActiveAbsorber(Controller):
    """Base class: a downhole absorber law on :data:`DOWNHOLE_SIGNALS`.

    Commands the nominal voltages (meant to be combined with a surface controller by
    :class:`SoftTorqueSemiActive`) and the absorber ``(K_mr, C_mr)`` of :meth:`law`.

    Parameters
    ----------
    env : gymnasium.Env
        A ``DrillString`` env with ``action_set="full"`` (reset before building).
    obs_mode : {"full", "field"}
    tuning : dataclass instance, optional
        The law's tuning; default the class's tuned defaults.
    **overrides
        Fields of the tuning dataclass to override.
    """

    name = "semi_active"
    action_set = "full"
    obs_modes = ("full", "field")
    side = "downhole"  # under "field": the tool's own measurements (agents.controllers.base.Measurements)
    signals = DOWNHOLE_SIGNALS
    tuning_cls = SkyhookTuning

    def __init__(self, env, obs_mode: str = "full", tuning=None, **overrides):
        super().__init__(env, obs_mode)
        sc = episode_scenario(self.env, type(self).__name__)
        tuning = self.tuning_cls() if tuning is None else tuning
        self.tuning = dataclasses.replace(tuning, **overrides)
        self.sc = sc
        self._setup()
        self.reset()

    @classmethod
    def from_env(cls, env, **kwargs) -> "SemiActiveAbsorber":
        u = env.unwrapped
        if u.scenario is None:
            env.reset(seed=0)
        kwargs.pop("quick", None)
        return cls(env, **kwargs)

    def _setup(self) -> None:
        p = self.sc.params
        t = self.tuning
        self.c_min = p.c_mr(t.c_min_pct / 100.0)
        self.c_max = p.c_mr(t.c_max_pct / 100.0)
        self.k_on = p.k_mr(t.k_pct / 100.0)

    def reset(self, seed: int | None = None) -> None:
        self.sc = self.env.scenario or self.sc
        self._setup()
        self.last_k = self.k_on
        self.last_c = self.c_min

    def local(self, info: dict) -> dict:
        """The downhole-local measurements: :data:`DOWNHOLE_SIGNALS` of
        ``self.measure(info)``, nothing else."""
        m = self.measure(info)
        return {k: float(m[k]) for k in self.signals}

    def law(self, m: dict) -> tuple[float, float]:
        """``(K_mr [N/m], C_mr [N s/m])`` for the downhole measurements ``m``."""
        raise NotImplementedError

    def act(self, obs, info):
        k, c = self.law(self.local(info))
        self.last_k, self.last_c = k, c
        sc = self.sc
        return self.action(v_cd=sc.v_cd, v_c=sc.v_c, k_mr=k, c_mr=c)

    # the signals the laws use (module docstring)
    def v_abs(self, m: dict) -> float:
        """BHA velocity relative to the feed set-point, ``v_a - V_d`` [m/s]."""
        return m["v_a"] - self.sc.vd

    @staticmethod
    def compression_rate(m: dict) -> float:
        """``s = v_a - v_bit = -(v_bit - v_a)`` [m/s] (the stroke rate)."""
        return -(m["v_bit"] - m["v_a"])


class Skyhook(SemiActiveAbsorber):
    """On-off skyhook on the BHA: ``C_max`` when ``(v_a - V_d) s > 0``, else ``C_min``;
    ``K_mr`` fixed (:class:`SkyhookTuning`)."""

    name = "skyhook"
    tuning_cls = SkyhookTuning

    def law(self, m):
        on = self.v_abs(m) * self.compression_rate(m) > 0.0
        return self.k_on, (self.c_max if on else self.c_min)


class Groundhook(SemiActiveAbsorber):
    """On-off groundhook on the bit: ``C_max`` when ``(v_bit - V_d) s < 0``, else
    ``C_min``, with ``v_bit = v_a + (v_bit - v_a)``; ``K_mr`` fixed."""

    name = "groundhook"
    tuning_cls = GroundhookTuning

    def law(self, m):
        s = self.compression_rate(m)
        v_bit_abs = self.v_abs(m) + (m["v_bit"] - m["v_a"])
        on = v_bit_abs * s < 0.0
        return self.k_on, (self.c_max if on else self.c_min)


class OnOff(SemiActiveAbsorber):
    """Relative displacement-velocity on-off: ``(K_on, C_max)`` when ``q s > 0`` (the
    absorber deflects away from its mean), ``(K_off, C_min)`` otherwise; ``q`` is the
    compression ``-(x_bit - x_a)`` minus its low-pass mean (:class:`OnOffTuning`)."""

    name = "onoff"
    tuning_cls = OnOffTuning

    def _setup(self):
        super()._setup()
        t = self.tuning
        p = self.sc.params
        self.k_off = self.k_on if t.k_off_pct is None else p.k_mr(t.k_off_pct / 100.0)
        self._a = self.control_dt / (t.tau_mean_s + self.control_dt)

    def reset(self, seed=None):
        super().reset(seed)
        self._qmean = None

    def law(self, m):
        comp = -(m["x_bit"] - m["x_a"])
        if self._qmean is None:
            self._qmean = comp
        q = comp - self._qmean
        self._qmean += self._a * (comp - self._qmean)
        on = q * self.compression_rate(m) > 0.0
        return (self.k_on, self.c_max) if on else (self.k_off, self.c_min)


@dataclass
class ClippedOptimalDesign:
    """The clipped-optimal design at one set-point (see :func:`design_clipped_optimal`).

    States ``x = (dx_a, dv_a, dx_bit, dv_bit)`` (deviations from steady drilling at
    the nominal feed), input the absorber force ``f`` (compression positive),
    measurements ``y = (v_a - V_d, v_bit - v_a, WOB - WOB_mean)``.
    """

    A: np.ndarray  # discrete (ZOH at the control period), 4 x 4
    B: np.ndarray  # (4,)
    C: np.ndarray  # 3 x 4
    K: np.ndarray  # (4,) LQR gain, f_des = -K x
    M: np.ndarray  # 4 x 3 Kalman measurement-update gain
    Ac: np.ndarray  # continuous model
    Bc: np.ndarray
    wob_op: float
    eig_cl: np.ndarray
    eig_est: np.ndarray


def design_clipped_optimal(wd_rpm: float, vd_mm_s: float, tuning: ClippedOptimalTuning,
                           Ts: float, params=None) -> ClippedOptimalDesign:
    """LQG design of the ideal active absorber force on the linearised axial chain.

    The model: rows ``x_a, v_a, x_bit, v_bit`` of ``A0`` of
    :func:`drill_env.analysis.linear.linearize` at the set-points (nominal rock and bit,
    absorber ``k_pct`` with its damper removed: the damper *is* the actuator), the
    top moving at the nominal feed, the torsion and the rock surface left by the
    previous blade held (the regenerative delay is a disturbance the estimator
    absorbs: the cutting stiffness ``n dWOB/dd`` ~ 2.4e7 N/m holds the bit).  Input
    the force ``f`` pushing the bit down and the BHA up, ``B = (0, -1/m_a, 0,
    1/m_bit)``.  ZOH at ``Ts``; LQR (``control.dlqr``) with state cost
    ``(dv_a/V_d)^2 + q_bit (dv_bit/V_d)^2`` and force cost ``r_force (f/WOB_op)^2``;
    Kalman filter (``control.dlqe``) with white force disturbances on the bit
    (0.1 ``WOB_op``) and the BHA (0.01 ``WOB_op``) and measurement noise stds 1 mm/s
    (velocities) and 1 % ``WOB_op``.  Results rounded by
    :func:`~drill_env._support.fixedla.round_design`.
    """
    import control
    import scipy.linalg as sla

    from drill_env.sim import dynamics as dyn
    from drill_env.analysis import linear
    from drill_env.sim.simulator import Scenario

    kw = {} if params is None else {"params": params}
    c1, c2 = 1.0, 100.0
    idx = [dyn.X_A, dyn.V_A, dyn.X_BIT, dyn.V_BIT]
    mats = []
    for c in (c1, c2):
        sc = Scenario.paper(wd_rpm=wd_rpm, vd_mm_s=vd_mm_s, kmr_pct=tuning.k_pct,
                            cmr_pct=c, **kw)
        lm = linear.linearize(sc)
        mats.append(lm.A0[np.ix_(idx, idx)])
    p = sc.params
    dA = (mats[1] - mats[0]) / (p.c_mr(c2 / 100.0) - p.c_mr(c1 / 100.0))
    Ac = mats[0] - p.c_mr(c1 / 100.0) * dA  # no damper
    Bc = dA[:, 1].copy()  # d(xdot)/dC per unit v_a: (0, -1/m_a, 0, 1/m_bit) = force column
    iw = list(lm.output_names).index("wob")
    c_wob = lm.C[iw, idx]
    wob_op = float(lm.op.wob)
    vd = vd_mm_s / 1000.0
    n = 4
    Mx = np.zeros((n + 3, n + 3))
    G = np.zeros((n, 2))
    G[1, 0], G[3, 1] = -Bc[1], Bc[3]  # force on the BHA, on the bit (per newton)
    Mx[:n, :n], Mx[:n, n], Mx[:n, n + 1:] = Ac, Bc, G
    E = sla.expm(Mx * Ts)
    Ad, Bd, Gd = E[:n, :n], E[:n, n:n + 1], E[:n, n + 1:]
    Q = np.diag([0.0, 1.0, 0.0, tuning.q_bit]) / vd ** 2
    R = np.array([[tuning.r_force / wob_op ** 2]])
    K, _, eig = control.dlqr(Ad, Bd, Q, R)
    Cm = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0], c_wob])
    W = np.diag([(0.01 * wob_op) ** 2, (0.1 * wob_op) ** 2])
    RN = np.diag([1e-3 ** 2, 1e-3 ** 2, (0.01 * wob_op) ** 2])
    L, P, E_est = control.dlqe(Ad, Gd, Cm, W, RN)
    P = np.asarray(P)
    Mk = np.linalg.solve(Cm @ P @ Cm.T + RN, Cm @ P).T
    return ClippedOptimalDesign(
        A=round_design(Ad), B=round_design(Bd[:, 0]), C=round_design(Cm),
        K=round_design(np.asarray(K, dtype=float)[0]), M=np.ascontiguousarray(round_design(Mk)),
        Ac=Ac, Bc=Bc, wob_op=round_design(wob_op), eig_cl=np.asarray(eig),
        eig_est=np.asarray(E_est))


_DESIGNS: dict = {}


class ClippedOptimal(SemiActiveAbsorber):
    """Clipped-optimal control: the LQG active force ``f_des`` of
    :func:`design_clipped_optimal` (designed at the scenario's set-points, nominal
    rock), realised by the damper within passivity, ``K_mr`` fixed
    (:class:`ClippedOptimalTuning`).

    Per step: the filter's measurement update ``xh = xp + M (y - C xp)``, ``f_des =
    -K xh``, the damping command (``mode``), then the prediction ``xp = A xh + B f``
    with ``f = C_mr s`` the force the damper actually applies at the measured stroke
    rate (all fixed-order products, :func:`drill_env._support.fixedla.matvec`)."""

    name = "clipped_optimal"
    tuning_cls = ClippedOptimalTuning

    def _setup(self):
        super()._setup()
        t = self.tuning
        if t.mode not in ("clip", "dyke"):
            raise ValueError(f"mode must be 'clip' or 'dyke', got {t.mode!r}")
        sc = self.sc
        key = (round(sc.wd, 12), round(sc.vd, 12), self.control_dt, t)
        if key not in _DESIGNS:
            _DESIGNS[key] = design_clipped_optimal(sc.wd * 30.0 / math.pi, sc.vd * 1000.0,
                                                   t, self.control_dt)
        self.design = _DESIGNS[key]
        self._a = self.control_dt / (t.tau_mean_s + self.control_dt)

    def reset(self, seed=None):
        super().reset(seed)
        self._xp = np.zeros(4)
        self._tmp4, self._tmp3 = np.empty(4), np.empty(3)
        self._wmean = None
        self.f_des = 0.0

    def damping(self, f_des: float, s: float) -> float:
        """The damping command for the desired force ``f_des`` [N] at the stroke rate
        ``s`` [m/s]: the clip of the active design to the device's passivity."""
        if self.tuning.mode == "dyke":
            f = self.last_c * s
            return self.c_max if (f_des - f) * f > 0.0 else self.c_min
        if s == 0.0:
            return self.c_min
        return min(max(f_des / s, self.c_min), self.c_max)

    def law(self, m):
        d = self.design
        wob = m["wob"]
        if self._wmean is None:
            self._wmean = wob
        y = np.array([self.v_abs(m), m["v_bit"] - m["v_a"], wob - self._wmean])
        self._wmean += self._a * (wob - self._wmean)
        innov = y - matvec(d.C, self._xp, self._tmp3)
        xh = self._xp + matvec(d.M, innov, self._tmp4)
        f_des = 0.0
        for i in range(4):
            f_des -= d.K[i] * xh[i]
        s = self.compression_rate(m)
        c = self.damping(f_des, s)
        self.f_des = f_des
        self._xp = matvec(d.A, xh, self._tmp4) + d.B * (c * s)
        return self.k_on, c


#: law name -> absorber controller class
LAWS = {"skyhook": Skyhook, "groundhook": Groundhook, "onoff": OnOff,
        "clipped_optimal": ClippedOptimal}


class SoftTorqueSemiActive(Composite):
    """SoftTorque on the table and the drawworks (surface signals), a semi-active law on
    the absorber (downhole-local signals); no per-scenario search.

    Parameters
    ----------
    env : gymnasium.Env
    obs_mode : {"full", "field"}
    law : str
        A key of :data:`LAWS` or ``"fixed"`` (the absorber held at ``k_pct``/``c_pct``,
        :class:`FixedTuning`: the non-oracle reference).
    surface_kw : dict, optional
        Keyword arguments of :class:`~agents.controllers.softtorque.SoftTorque`.
    quick : bool
        Ignored (nothing to tune per scenario).
    **tuning
        Fields of the law's tuning dataclass (``law="fixed"``: ``k_pct``, ``c_pct``).
    """

    name = "soft_torque_semiactive"
    obs_modes = ("full", "field")

    def __init__(self, env, obs_mode: str = "full", law: str = "skyhook",
                 surface_kw: dict | None = None, quick: bool = False, **tuning):
        Controller.__init__(self, env, obs_mode)
        from .fixed import FixedAbsorber
        from .softtorque import SoftTorque

        if self.env.scenario is None:
            env.reset(seed=0)
        if law == "fixed":
            kw = {**dataclasses.asdict(FixedTuning()), **tuning}
            absorber = FixedAbsorber(env, obs_mode, **kw)
            absorber.tuning = FixedTuning(**kw)
        elif law in LAWS:
            absorber = LAWS[law](env, obs_mode, **tuning)
        else:
            raise ValueError(f"law must be 'fixed' or one of {sorted(LAWS)}, got {law!r}")
        self.law = law
        self.name = f"soft_torque_{law}"
        self.parts = (SoftTorque.from_env(env, obs_mode=obs_mode, **dict(surface_kw or {})),
                      absorber)
        self.tuning = getattr(absorber, "tuning", None)
        self._channels = (np.array(ACTION_SETS["surface"]), np.array(ACTION_SETS["absorber"]))

    @classmethod
    def from_env(cls, env, **kwargs) -> "SoftTorqueSemiActive":
        return cls(env, **kwargs)


# -- the tuning on the training box ---------------------------------------------------
#: seed of the tuning scenarios' draw from the training box
TUNING_SEED = 20261216
#: the training box of agents/hyperparams/ppo_residual_rock.yml (``randomize``): the box
#: the held-out sets are drawn from (one definition, :data:`agents.bench.protocol.HELD_OUT_BOX`)
TRAINING_BOX = HELD_OUT_BOX


def _draw_tuning_scenarios(n: int = 6, seed: int = TUNING_SEED) -> tuple[dict, ...]:
    """``n`` scenarios uniform in :data:`TRAINING_BOX` (sorted-key order), rounded like
    ``agents.bench.protocol.HELD_OUT`` (1 rpm, 0.1 mm/s, 1 MPa, 0.1 mm), none of them held out."""
    from ..bench.protocol import HELD_OUT

    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        d = {k: round(float(rng.uniform(*TRAINING_BOX[k])), HELD_OUT_DIGITS[k])
             for k in sorted(TRAINING_BOX)}
        if d not in HELD_OUT:
            out.append(d)
    return tuple(out)


#: the tuning scenarios (``_draw_tuning_scenarios()``), absorber start 100 %/100 %
TUNING_SCENARIOS: tuple[dict, ...] = _draw_tuning_scenarios()
#: law -> list of tuning overrides tried by :func:`tune` (small: each point is six 20 s
#: episodes; the skyhook rows at K 0.1 % were run too, all worse, module docstring)
TUNING_GRIDS: dict[str, list[dict]] = {
    "fixed": [{"k_pct": k, "c_pct": 100.0} for k in (0.2, 0.3)],
    "skyhook": [{"k_pct": k, "c_min_pct": c} for k in (0.2, 0.3) for c in (1.0, 25.0)],
    "groundhook": [{"k_pct": k, "c_min_pct": c} for k in (0.2, 0.3) for c in (1.0, 25.0)],
    "onoff": [{"k_pct": k, "c_min_pct": c} for k in (0.2, 0.3) for c in (1.0, 25.0)]
    + [{"k_pct": 0.6, "k_off_pct": 0.2}],
    "clipped_optimal": [{"k_pct": 0.3, "r_force": r} for r in (0.01, 1.0, 100.0)]
    + [{"k_pct": 0.2, "r_force": 1.0}],
}


def evaluate(law: str, overrides: dict, scenarios=None, episode_s: float = 20.0,
             seed: int = 0) -> list[float]:
    """SI (BHA) of the SoftTorque composite with ``law`` tuned by ``overrides`` on each
    scenario (one ``episode_s`` episode from the steady start, ``seed``); a
    terminated episode scores inf."""
    from . import registry
    from .runner import run_episode

    out = []
    for opts in (TUNING_SCENARIOS if scenarios is None else scenarios):
        env = registry.make_env("soft_torque_absorber", episode_s=episode_s,
                                **{"kmr_pct": 100.0, "cmr_pct": 100.0, **opts})
        env.reset(seed=seed)
        ctrl = SoftTorqueSemiActive(env, law=law, **overrides)
        m = run_episode(env, ctrl, seed=seed).metrics
        out.append(math.inf if m["terminated"] else float(m["si_bha"]))
        env.close()
    return out


#: the SI a terminated (twisted-off or diverged) tuning episode counts as in :func:`score`
TERMINATED_SI = 1000.0


def score(si) -> float:
    """The tuning objective: the geometric mean of the SIs over the tuning scenarios (a
    terminated episode counts as :data:`TERMINATED_SI`).  Geometric, because the box's
    hard-rock corners reach SI ~ 100 (the bit bouncing) under every law, which would
    decide an arithmetic mean alone."""
    v = np.where(np.isfinite(si), np.asarray(si, dtype=float), TERMINATED_SI)
    return float(np.exp(np.mean(np.log(v))))


def tune(laws=None, episode_s: float = 20.0, verbose: bool = True) -> dict:
    """The grid search of :data:`TUNING_GRIDS` on :data:`TUNING_SCENARIOS` (module
    docstring); returns ``{law: (best overrides, its score, [(overrides, SIs), ...])}``;
    the best is the lowest :func:`score` (ties: the first in grid order)."""
    res = {}
    for law in (laws or list(TUNING_GRIDS)):
        rows = []
        for ov in TUNING_GRIDS[law]:
            si = evaluate(law, ov, episode_s=episode_s)
            rows.append((ov, si))
            if verbose:
                print(f"{law:16s} {ov}  SI {np.round(si, 3).tolist()}  mean {np.mean(si):.4f}"
                      f"  score {score(si):.4f}", flush=True)
        best = min(rows, key=lambda r: score(r[1]))
        res[law] = (best[0], score(best[1]), rows)
        if verbose:
            print(f"-> {law}: {best[0]} score {score(best[1]):.4f}", flush=True)
    return res


if __name__ == "__main__":  # pragma: no cover
    import argparse

    ap = argparse.ArgumentParser(description="tune the semi-active absorber laws once on "
                                 "the training box (module docstring of agents.controllers.semiactive)")
    ap.add_argument("--tune", action="store_true", help="run the grid search")
    ap.add_argument("--laws", default=None, help="comma-separated laws (default: all)")
    ap.add_argument("--episode-s", type=float, default=20.0)
    a = ap.parse_args()
    print("tuning scenarios:", TUNING_SCENARIOS)
    if a.tune:
        tune(a.laws.split(",") if a.laws else None, episode_s=a.episode_s)
