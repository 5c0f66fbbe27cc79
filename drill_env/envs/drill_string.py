"""The Gymnasium environment over every drilling model: ``DrillStringEnv``.

One environment layer serves every model (the vector env,
:class:`drill_env.envs.vector.DrillStringVectorEnv`, is the same layer over ``N`` rows).
The layer composes a *core*: the control task over ``N`` rows of one model, with no
Gymnasium in it.  The main rig's core is :class:`drill_env.task.rig.DrillCore` (its
specialised kernel, :mod:`drill_env.sim.dynamics`); the literature's variants share
:class:`drill_env.models.task.ModelCore` (the generic kernel, :mod:`drill_env.models`).

The core contract (what the layer uses; both cores implement it):

=========================================  ==============================================
member                                     meaning
=========================================  ==============================================
``n``, ``control_dt``, ``horizon``         rows, control period, steps of an episode
``steps``                                  ``(N,)`` control steps since each row's reset
``actions.dim``, ``actions.names``,        the action box's size and names; the action
``actions.check(a, shape)``                check (one-line ``OptionError``)
``obs_low``, ``obs_high``, ``obs_names``,  the observation box, names, groups, downhole
``obs_groups``, ``downhole_mask``          entries
``resolve(options, rng)``                  reset options to an episode (draws from ``rng``)
``reset_rows(rows, episodes)``             start episodes in rows
``step(actions, active)``                  one control period of the active rows:
                                           ``(obs, reward, terminated, reasons)``
``observe()``, ``info_row(i)``,            observations ``(N, m)`` float32; flat ``info``
``info_arrays()``                          of a row (Python scalars) or of all (arrays)
``action_to_physical(a)``                  the physical inputs an action commands
``history_of(i)``, ``setpoints(i)``,       the render history (t, w, w_top, v_bit, v_a,
``title(i, label)``                        WOB, TOB), set-points and frame title
=========================================  ==============================================

Other public attributes of a core are readable on the environment
(``env.unwrapped.scenario``, ``.batch``, ``.params`` of the main rig; ``.model``,
``.sim`` of a variant), so agents see only the environment.
"""

from __future__ import annotations

import inspect

import numpy as np

import gymnasium as gym
from gymnasium import spaces

from ..task.rig import CONTROL_DT_RANGE, TWIST_OFF_TORQUE, DrillCore
from ..sim.params import check_real
from .._support.pickling import OwnsArrays
from ..sim.bottomhole import DEFAULT_CELLS
from ..sim.simulator import DEFAULT_DT, DEFAULT_TOL

DEFAULT_CONTROL_DT = 0.05  #: default control period [s] (20 Hz)
DEFAULT_EPISODE_S = 60.0  #: default episode length [s] of drilling
EPISODE_MAX_S = 86_400.0  #: longest episode [s]
HISTORY_MAX_S = 3600.0  #: longest rendered history [s]
SCENARIO_ARGS = ("wd_rpm", "vd_mm_s", "kmr_pct", "cmr_pct", "eps_mpa", "sigma_mpa", "kc_mn_m",
                 "ln_mm", "lp_m")
MAIN_MODEL = "kamel2025"  #: the ``model`` key of the main rig (the default)


def rig_core(n: int, render_mode: str | None = None, action_set: str = "full",
             obs: str | None = None, control_dt: float = DEFAULT_CONTROL_DT, alpha: float = 0.5,
             reward_velocity: str = "bha", wd_rpm: float = 120.0, vd_mm_s: float = 7.0,
             kmr_pct: float = 100.0, cmr_pct: float = 100.0, eps_mpa: float | None = None,
             sigma_mpa: float | None = None, kc_mn_m: float | None = None,
             ln_mm: float | None = None, lp_m: float | None = None,
             randomize: dict | None = None, start: str = "steady", settle_s: float = 5.0,
             params=None, actuator_tau=None, actuator_rate=None,
             twist_off_torque: float | None = TWIST_OFF_TORQUE,
             charge_remaining: float = 1.0, episode_s: float = DEFAULT_EPISODE_S,
             obs_clip: float = 10.0, dt: float = DEFAULT_DT, tol: float = DEFAULT_TOL,
             n_cells: int = DEFAULT_CELLS, history_s: float = 10.0,
             action_zero: str = "absolute", sensing=None,
             randomize_points: int | None = None) -> DrillCore:
    """The main rig's :class:`DrillCore` of ``n`` rows from the environment's keyword
    arguments (documented in :class:`DrillStringEnv`)."""
    episode_s = check_real("episode_s", episode_s, 0.0, EPISODE_MAX_S, "s", lo_open=True)
    control_dt = check_real("control_dt", control_dt, *CONTROL_DT_RANGE, "s")
    history_s = check_real("history_s", history_s, 0.0, HISTORY_MAX_S, "s")
    history = int(round(history_s / control_dt)) + 1 if render_mode is not None else 0
    scope = locals()
    defaults = {k: scope[k] for k in SCENARIO_ARGS}
    core = DrillCore(n=n, action_set=action_set, obs=obs, control_dt=control_dt, alpha=alpha,
                     reward_velocity=reward_velocity, defaults=defaults, randomize=randomize,
                     start=start, settle_s=settle_s, params=params, actuator_tau=actuator_tau,
                     actuator_rate=actuator_rate, twist_off_torque=twist_off_torque,
                     charge_remaining=charge_remaining, obs_clip=obs_clip, dt=dt, tol=tol,
                     n_cells=n_cells, history=history,
                     horizon=max(1, int(round(episode_s / control_dt))),
                     action_zero=action_zero, sensing=sensing,
                     randomize_points=randomize_points)
    core.episode_s = float(episode_s)
    core.action_set, core.obs_set = action_set, core.sensing_preset
    return core


def variant_core(n: int, render_mode: str | None = None, model="rgd", history_s: float = 10.0,
                 **kwargs):
    """A variant model's :class:`~drill_env.models.task.ModelCore` of ``n`` rows
    (keyword arguments as documented in :class:`DrillStringEnv`, *Variant models*)."""
    from ..models.task import ModelCore

    history_s = check_real("history_s", history_s, 0.0, HISTORY_MAX_S, "time units")
    return ModelCore(n, model=model, history_s=history_s if render_mode is not None else 0.0,
                     **kwargs)


def make_core(n: int, render_mode: str | None, kwargs: dict, where: str):
    """The core of ``n`` rows for the environment's keyword arguments ``kwargs``
    (``model`` selects it: :data:`MAIN_MODEL`, a key of :data:`drill_env.models.MODELS`
    or a :class:`~drill_env.models.base.Model`); an unknown argument raises a
    ``TypeError`` naming it and ``where``."""
    kwargs = dict(kwargs)
    model = kwargs.pop("model", MAIN_MODEL)
    if isinstance(model, str) and model == MAIN_MODEL:
        fn, extra = rig_core, {}
    else:
        from ..models import MODELS
        from ..models.base import Model

        if not isinstance(model, Model) and not (isinstance(model, str) and model in MODELS):
            raise ValueError(f"unknown model {model!r}: model must be {MAIN_MODEL!r}, a key of "
                             f"drill_env.models.MODELS {sorted(MODELS)} or a Model")
        fn, extra = variant_core, {"model": model}
    try:
        inspect.signature(fn).bind(n, render_mode=render_mode, **extra, **kwargs)
    except TypeError as exc:
        raise TypeError(f"{where}(model={getattr(model, 'name', model)!r}): {exc}") from None
    return fn(n, render_mode=render_mode, **extra, **kwargs)


class CoreViews:
    """Read-only views of the composed core, shared by the scalar and vector envs."""

    @property
    def obs_names(self) -> tuple:
        """Names of the observation entries, in order."""
        return self.core.obs_names

    @property
    def downhole_mask(self) -> np.ndarray:
        """True for the downhole observation entries (measured at the bit/BHA)."""
        return np.array(self.core.downhole_mask, dtype=bool)

    @property
    def obs_groups(self) -> tuple:
        """Group of each observation entry: surface, downhole, actuator or setpoint."""
        return self.core.obs_groups

    @property
    def action_names(self) -> tuple:
        """Names of the action entries (physical inputs), in order."""
        return self.core.actions.names

    def __getattr__(self, name: str):
        # public attributes of the core (scenario, batch, params; model, sim, ...)
        if name.startswith("_") or name == "core" or "core" not in self.__dict__:
            raise AttributeError(name)
        try:
            return getattr(self.__dict__["core"], name)
        except AttributeError:
            raise AttributeError(f"{type(self).__name__!r} object (model core "
                                 f"{type(self.__dict__['core']).__name__}) has no attribute "
                                 f"{name!r}") from None


class DrillStringEnv(OwnsArrays, CoreViews, gym.Env):
    """
    ## Description

    A land drilling rig drilling rock at a set-point table speed ``w_d`` and feed
    ``V_d`` (the Kamel, Muthalif & Falah 2025 rig; physics spec in the design notes' MODEL.md):
    a drawworks DC motor lowers the string through the drill line, a rotary-table
    DC motor turns it, and the bit cuts rock with the regenerative Detournay law.
    An MRE-F axial absorber between the BHA and the bit has an adjustable
    stiffness ``K_mr`` and damping ``C_mr``.  With the absorber rigid (100 %/100 %)
    and the nominal voltages, the rig falls into torsional stick-slip (the bit
    speed swings between 0 and about twice ``w_d`` at 0.4 Hz) with coupled axial
    vibration; a soft, well-damped absorber (e.g. ``K_mr`` 0.4 %, ``C_mr`` 100 %)
    set from the start (``kmr_pct``/``cmr_pct`` reset options) drills smoothly.
    Switched on during fully developed stick-slip it does not quench it within a
    minute (SI 0.57 over 60 s): the stick-slip limit cycle coexists with the
    stable steady motion, so the task is not trivial.  The task: drill smoothly,
    i.e. minimise the paper's smoothness index.  The physics is :mod:`drill_env.sim.simulator` (14 states plus
    the bottom-hole profile, adaptive L-stable Rosenbrock integration); this
    class adds none of its own.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, ``n`` = 4, 2 or 2 for ``action_set`` =
    ``"full"``, ``"absorber"``, ``"surface"``.  Each action is held for one control
    period.  Out-of-range values are **clipped** to ``[-1, 1]``; NaN/inf raise
    ``ValueError``.

    | Num (full) | absorber | surface | Input | Physical range | Mapping of `a` |
    |---|---|---|---|---|---|
    | 0 | -  | 0 | table voltage `V_CD` | 0 .. 1.5 `V_CD,nom` (814 V at 120 rpm) | `V_nom (1 + a)` for `a < 0`, `V_nom (1 + a/2)` for `a >= 0` |
    | 1 | -  | 1 | drawworks voltage `V_c` | 0 .. 2 `V_c,nom` (16.0 V at 7 mm/s) | `V_nom (1 + a)` |
    | 2 | 0  | - | absorber stiffness `K_mr` | 0.001 % .. 100 % of 7.54e9 N/m | `K_max 10^(5 (a - 1)/2)` (log; `a=0`: 0.316 %) |
    | 3 | 1  | - | absorber damping `C_mr` | 1 % .. 100 % of 5.13e4 N s/m | `C_max 10^(a - 1)` (log; `a=0`: 10 %) |

    ``V_CD,nom = K_mo n_o w_d`` and ``V_c,nom = K_m n_dw N V_d / R_dw`` are the
    scenario's nominal voltages (``a = 0``).  Channels outside the action set
    hold their episode-start value: the nominal voltages (``"absorber"``) or the
    start absorber setting ``kmr_pct``/``cmr_pct`` (``"surface"``).  Optional
    actuator realism, default OFF: ``actuator_tau`` (first-order lag [s]) and
    ``actuator_rate`` (rate limit [normalised units/s]) per channel, see
    :class:`drill_env.task.rig.ActionMap` (exact discrete lag at the control
    instants, period-mean held).  A change of ``K_mr`` is semi-active: the spring
    force stays continuous (:func:`drill_env.sim.dynamics.apply_inputs`).
    ``env.unwrapped.action_to_physical`` / ``physical_to_action`` convert.

    ## Observation Space

    ``Box(-10, 10, (m,), float32)``: deviations from the scenario's analytic
    steady-drilling solution (subscript ``op``, :func:`~drill_env.sim.simulator.operating_point`),
    so steady drilling at the operating point reads about 0; every entry is
    clipped to ``[-obs_clip, obs_clip]`` (default 10).  ``obs="full"`` has all
    18 entries, ``obs="surface"`` the 12 that a rig measures or knows at the
    surface (no downhole entries).  ``env.unwrapped.obs_names`` names them and
    ``env.unwrapped.downhole_mask`` marks the downhole ones (used by
    :class:`drill_env.envs.wrappers.MWDTelemetry`).

    | Num (full) | surface | Name | Group | Normalisation |
    |---|---|---|---|---|
    | 0  | 0  | `table_speed`    | surface  | `w_rt / w_op - 1` |
    | 1  | 1  | `surface_torque` | surface  | `K (th_rt - th) / T_op - 1` (pipe torque at the table) |
    | 2  | 2  | `motor_current`  | surface  | `I_m / I_m,op - 1` (table motor) |
    | 3  | 3  | `hook_load`      | surface  | `(F_hook - F_hook,op) / WOB_op` |
    | 4  | 4  | `drum_speed`     | surface  | `w_dw / w_dw,op - 1` |
    | 5  | 5  | `block_position` | surface  | `(x_top - x_top,0 - v_op t) / (v_op 10 s)` (feed lead over the nominal feed, in 10 s units) |
    | 6  | -  | `bit_speed`      | downhole | `w / w_op - 1` (-1: stuck) |
    | 7  | -  | `bit_velocity`   | downhole | `v_bit / v_op - 1` |
    | 8  | -  | `bha_velocity`   | downhole | `v_a / v_op - 1` |
    | 9  | -  | `wob`            | downhole | `WOB / WOB_op - 1` |
    | 10 | -  | `tob`            | downhole | `TOB / TOB_op - 1` |
    | 11 | -  | `doc`            | downhole | `d / d_op - 1` (depth of cut) |
    | 12 | 6  | `v_cd`           | actuator | `V_CD / V_CD,nom - 1` (held) |
    | 13 | 7  | `v_c`            | actuator | `V_c / V_c,nom - 1` (held) |
    | 14 | 8  | `k_mr`           | actuator | `K_mr` on the action's log scale (-1 .. 1) |
    | 15 | 9  | `c_mr`           | actuator | `C_mr` on the action's log scale (-1 .. 1) |
    | 16 | 10 | `wd`             | setpoint | `w_d / (120 rpm) - 1` |
    | 17 | 11 | `vd`             | setpoint | `V_d / (7 mm/s) - 1` |

    At the paper's point (120 rpm, 7 mm/s): ``w_op = 12.56 rad/s``, ``v_op =
    7.06 mm/s``, ``WOB_op = 63.6 kN``, ``TOB_op = 5.37 kN m``, ``d_op = 3.53 mm``.

    ## Information structures (``sensing``)

    Named presets of what the controller observes and how the actuators respond
    (:mod:`drill_env.task.sensing` has the details, the defaults and their sources); the
    scalar and the native vector env alike, row by row (the vector env stays equal to
    ``N`` scalar envs bit for bit):

    | `sensing` | observation | noise | telemetry (downhole entries) | actuators |
    |---|---|---|---|---|
    | `"full"` (default) | the 18 entries above, exact, at the control rate | - | - | ideal (unless `actuator_tau`/`actuator_rate`) |
    | `"surface"` | the 12 surface/actuator/set-point entries (= `obs="surface"`) | - | - (no downhole entries) | ideal (idem) |
    | `"field"` | the 18 entries + `mwd_age` (19) | surface 1 %, downhole 2 % of the operating value (std) | mud-pulse MWD: a frame every 6 s, 7 s late, 8 bit on [-1, 3], 5 % of frames lost (the last frame held) | `K_mr`, `C_mr` lag 30 ms; `V_CD`, `V_c` rate-limited to the full range in 1 s |

    ``sensing=None`` (the default) follows ``obs``, so ``obs="surface"`` alone is the
    ``surface`` preset as before; with a preset, ``obs`` is omitted (or agrees).
    ``sensing=drill_env.task.sensing.FieldSensing(...)`` is a ``field`` preset with other
    figures (``update_s``, ``delay_s``, ``bits``, ``lo``, ``hi``, ``dropout``,
    ``noise_surface``, ``noise_downhole``, ``actuator_tau``, ``actuator_rate``);
    explicit ``actuator_tau``/``actuator_rate`` arguments win over the preset's.  The
    ``field`` noise and frame losses come from generators seeded per episode by a draw
    from the env's RNG (the vector row's), so ``reset(seed=s)`` repeats an episode bit
    for bit; ``full``/``surface`` draw nothing.  ``info`` (and the reward) is the
    physical truth in every preset; under ``field`` ``info`` also carries what the
    field sensors deliver, in SI (``meas_*`` the noisy surface signals, ``mwd_*`` and
    ``mwd_age`` the telemetry, ``tool_*`` the absorber tool's noisy signals:
    :data:`drill_env.task.sensing.FIELD_INFO_KEYS`), which controllers on physical signals
    read in ``agents.controllers.base.Measurements`` mode ``"field"``.  ``env.unwrapped.core.local_obs()`` gives the
    downhole-local signals a tool at the absorber measures (every preset; noisy under
    ``field``): the ``downhole`` agent's observation in
    :class:`drill_env.envs.multiagent.DrillStringParallelEnv` (the PettingZoo two-agent
    env: ``surface`` commands ``V_CD, V_c``, ``downhole`` ``K_mr, C_mr``, shared
    reward).  Presets are for the main rig (a variant model refuses ``sensing``).

    ## Rewards

    Minus the control-period mean of the smoothness-index integrand (MODEL.md):

    *r = -(1/Δt) ∫ [α (1 - w/w<sub>d</sub>)<sup>2</sup> + (1 - α)(1 - v/V<sub>d</sub>)<sup>2</sup>] dt*

    over the control period ``Δt = control_dt``, integrated exactly over every
    integrator step (:class:`drill_env.task.rig.SmoothnessReward`); ``v`` is the BHA
    velocity (``reward_velocity="bha"``, the paper's) or the bit velocity
    (``"bit"``), ``α = alpha`` (0.5).  An episode of ``N`` steps (``T = N Δt``)
    returns exactly **-N SI²** with SI over ``[0, T]``; smooth drilling at the
    set-points gives 0, a stopped rig (w = 0, v = 0) -1 per step.  On
    termination the steps left to the time limit are charged as a stopped rig
    (``-charge_remaining`` each, default 1, for the steps left to ``episode_s /
    control_dt`` = 1200) so that failing is never cheaper than drilling badly; set
    ``charge_remaining=0`` to disable.

    ## Starting State

    ``reset()`` starts from the cached steady-drilling state of the scenario
    (:func:`~drill_env.sim.simulator.steady_start`: the paper's lowering onto the
    rock and 60 s of drilling under the nominal inputs, simulated once per
    scenario and process -- ~0.05-2 s -- then served from memory and the disk
    cache), with the clock at 0.  At the default scenario that is fully
    developed stick-slip.  ``start="equilibrium"`` starts instead from the
    analytic steady-drilling state (:func:`~drill_env.sim.simulator.equilibrium_state`)
    settled for ``settle_s`` (5 s) under the nominal inputs: much cheaper per new
    parameter set, so use it for domain randomisation over continuous ranges
    (every new scenario would cost a 60 s settle, and a cache entry, with
    ``"steady"``); it is not the fully developed stick-slip cycle of an unstable
    operating point, only its onset.  Or keep ``"steady"`` and pass
    ``randomize_points=M`` (the start library): each reset then draws one of M
    fixed, seeded points of the ``randomize`` box (point ``j`` from
    ``default_rng([POINTS_SEED, j])``, the same in every process) instead of a new
    continuous draw, so every start after the first of its point comes from the
    cache; ``scripts/train.py`` computes the library's starts on all cores before
    training (:func:`~drill_env.sim.simulator.prefill_steady_starts`).

    ``reset(options=...)`` accepts (one episode; constructor arguments of the
    same names set the defaults that later resets and vector autoresets use):
    ``wd_rpm``, ``vd_mm_s`` (set-points), ``kmr_pct``, ``cmr_pct`` (absorber start,
    % in [0.001, 100] and [1, 100]), ``eps_mpa``, ``sigma_mpa``, ``kc_mn_m`` (rock:
    ε, σ, k_c), ``ln_mm`` (bit wear-flat length), ``lp_m`` (drill-pipe length),
    ``start``, ``settle_s`` and ``randomize={name: (lo, hi)}`` or ``(lo, hi, "log")``
    for any scenario option, drawn from ``self.np_random`` (uniform or
    log-uniform, in sorted-name order; an explicit value in the same options
    wins).  Unknown keys, non-positive or non-finite values raise ``ValueError``.

    ## Episode End

    * Truncation: after ``episode_s`` of drilling (default 60 s = 1200 steps at the
      default control period); the registered ``TimeLimit`` (``max_episode_steps``
      = 1200) is the same limit at the defaults -- for ``episode_s`` > 60 s pass
      ``max_episode_steps`` to ``gymnasium.make`` as well.
    * Termination, only on a real failure, with ``info["termination"]`` the
      reason: numerical divergence (kernel status not OK) or twist-off, the pipe
      torque at the surface beyond ``twist_off_torque`` = 57.3 kN m (torsional
      yield of the API 5 in 19.5 lb/ft E-75 drill pipe whose section the model's
      lumped pipe has: ``A_p``, ``I_p`` give a 127.0 x 108.6 mm tube; see
      :data:`drill_env.task.rig.TWIST_OFF_TORQUE`), checked at the control instants.

    ## Info

    ``t`` (episode time [s]); ``si_bha``, ``si_bit`` (running SI of the episode with
    the BHA / bit velocity, from the exact accumulators); ``ssi`` (stick-slip
    severity ``(max w - min w) / (2 mean w)`` over the episode, the mean from the
    bit angle); ``stick`` (``w < 1 % w_d`` now), ``off_bottom`` (bit off the rock
    now); ``stick_fraction``, ``off_bottom_fraction`` (episode time fractions);
    ``wob`` [N], ``tob`` [N m], ``doc`` [m] (now); ``rop`` (episode-mean rate of
    penetration [m/s]); every raw physical signal of
    :data:`drill_env.sim.dynamics.OBS_NAMES` under its own name (SI: ``w``, ``w_rt``,
    ``v_bit``, ``v_a``, ``hook_load``, ``surface_torque``, ... ; ``t``, ``wob``,
    ``tob``, ``doc`` are the same values as above); ``input_v_cd``, ``input_v_c``
    [V], ``input_k_mr`` [N/m], ``input_c_mr`` [N s/m] (the physical inputs held over
    the last period); ``termination`` (only when terminated).  The ``info`` is
    *flat* (no nested dicts), so Gymnasium's vector envs and TorchRL batch it.

    ## Variant models

    ``model=`` selects the model: ``"kamel2025"`` (the main rig above, the default)
    or a key of :data:`drill_env.models.MODELS` (``"rgd"``, ``"besselink"``,
    ``"liu8dof"``; registered as ``DrillString-RGD-v0`` etc.) or a
    :class:`~drill_env.models.base.Model`.  A variant is the control task of
    :class:`drill_env.models.task.ModelCore` on the shared generic kernel, in the
    model's own units (``model.time_unit``: ``t*`` for the dimensionless RGD and
    Besselink models):

    * Actions: ``Box(-1, 1, (k,))`` over ``action_inputs`` (default: the model's);
      ``u = u_nom + a (u_nom - u_low)`` for ``a < 0``, ``u_nom + a (u_high - u_nom)``
      for ``a >= 0`` (:func:`drill_env.task.rig.piecewise_action`): ``a = 0`` holds the
      nominal inputs of the stationary motion, ``+-1`` the model's input bounds.
    * Observations: the model's :meth:`~drill_env.models.base.Model.observe`
      (``bit_speed``, ``bit_velocity``, ``wob``, ``tob``, ``doc``, ``in_<input>``
      relative to the stationary motion, a model may add entries), clipped to
      ``obs_clip``.
    * Reward: the same smoothness-index reward; on divergence the failing step and
      the steps left are charged ``-charge_remaining`` each.
    * Start: ``start="stationary"`` (the stationary motion, bit speed kicked by
      ``perturb w_op U(-1, 1)``) or ``"developed"`` (the state ``settle`` time units
      after a 50 % kick, advanced a further ``U(0, 2 pi)``); reset options
      ``start``, ``perturb``, ``settle``.
    * End: truncation after ``episode_steps`` (600, the registered limit);
      termination on divergence.
    * Info: ``t``, ``si_bha``, ``si_bit``, ``stick``, ``off_bottom``,
      ``stick_fraction``, ``off_bottom_fraction``, ``wob``, ``tob``, ``doc``, every
      state by its name, ``phase``, ``input_<name>``, and the model's own entries.
    * Arguments: ``model``, ``params`` (the model's params dataclass), ``control_dt``
      (default ``model.control_dt``), ``episode_steps``, ``action_inputs``, ``alpha``,
      ``reward_velocity``, ``start``, ``perturb`` (0.05), ``settle`` (default
      ``model.settle_time``), ``charge_remaining``, ``obs_clip``, ``h_max``, ``tol``,
      ``n_cells``, ``history_s``.  The rendered chart shows the model's signals in
      its own units (the axis labels are the main rig's SI units).

    ## Rendering

    ``render_mode="rgb_array"``: a strip chart (matplotlib, headless) of the last
    ``history_s`` (10 s) of bit/table speed, BHA/bit axial velocity and WOB/TOB
    as an RGB ``uint8`` array; ``"human"`` shows it in a pyplot window after every
    step (nothing is shown under a non-interactive backend).

    ## Arguments

    ```python
    >>> import gymnasium as gym, drill_env
    >>> env = gym.make("DrillString-v0")                      # all four actions
    >>> env = gym.make("DrillString-v0", action_set="absorber", obs="surface")
    >>> obs, info = env.reset(seed=0, options={"kmr_pct": 0.4, "cmr_pct": 100})
    >>> envs = gym.make_vec("DrillString-v0", num_envs=16)    # native vector env

    ```

    ``action_set`` ("full" | "absorber" | "surface"), ``obs`` ("full" | "surface"),
    ``sensing`` (None | "full" | "surface" | "field" | a ``FieldSensing``, see
    *Information structures*),
    ``control_dt`` (0.05 s: the torsional stick-slip mode is at 0.4 Hz and the
    lightly damped drawworks and table-motor loops ring at 2-3 Hz; 20 Hz resolves
    all of them with a margin of ~7 samples per period of the fastest, and is a
    rate a rig PLC can run; the simulator sub-steps adaptively inside),
    ``alpha`` (0.5), ``reward_velocity`` ("bha" | "bit"), the scenario defaults
    above, ``randomize``, ``randomize_points`` (None: continuous draws; M in
    [1, 1e6]: the start library above), ``start`` ("steady" | "equilibrium"), ``settle_s``,
    ``params`` (a :class:`~drill_env.sim.params.RigParams` base), ``actuator_tau``,
    ``actuator_rate``, ``twist_off_torque`` [N m] (None: off), ``charge_remaining``,
    ``episode_s`` (60 s: the horizon of the termination charge; the registered
    ``max_episode_steps`` = 1200 matches it -- change both together), ``obs_clip``,
    the integrator's ``dt`` (largest step, :data:`drill_env.sim.simulator.DEFAULT_DT` =
    2e-3 s) and ``tol`` (:data:`~drill_env.sim.simulator.DEFAULT_TOL` = 1e-5), ``n_cells``
    (profile cells), ``history_s``, ``action_zero`` (``"absolute"``, the default: the
    fixed maps of the action table, ``a = 0`` is ``K_mr`` 0.316 %, ``C_mr`` 10 % at
    the nominal voltages; ``"start"``: ``a = 0`` holds the episode-start inputs --
    the nominal voltages and the ``kmr_pct``/``cmr_pct`` start setting -- and ``+-1``
    reach the ends of each range, :class:`drill_env.task.rig.ActionMap`), and ``model``
    (see *Variant models*).

    ## Bounds

    Every argument and reset option is checked when given (a
    :class:`~drill_env.sim.params.OptionError`, a ``ValueError``, naming it with its unit and
    range, one line): real numbers only (``int``, ``float``, numpy real scalars; not
    ``bool``, strings or complex numbers), finite, within

    | argument / option | range | unit |
    |---|---|---|
    | `wd_rpm` | 10 .. 400 | rpm |
    | `vd_mm_s` | 0.5 .. 30 | mm/s |
    | `kmr_pct`, `cmr_pct` | the device range `100 K_frac_min` .. 100, `100 C_frac_min` .. 100 (0.001 .. 100, 1 .. 100) | % |
    | `eps_mpa`, `sigma_mpa` | 1 .. 1000 | MPa |
    | `kc_mn_m` | 0.1 .. 10 000 | MN/m |
    | `ln_mm` | 0.01 .. 20 | mm |
    | `lp_m` | 10 .. 10 000 | m |
    | `settle_s` | 0 .. 3600 (chunked: Ctrl-C is seen every simulated second) | s |
    | `control_dt` | 0.001 .. 10 | s |
    | `episode_s` | (0, 86 400] (at most 1e7 control steps) | s |
    | `history_s` | 0 .. 3600 | s |
    | `dt` | (0, 0.01] | s |
    | `tol` | 1e-12 .. 0.1 | - |
    | `n_cells` | 16 .. 100 000 | - |
    | `num_envs` (vector env) | 1 .. 4096 | - |
    | `alpha` | 0 .. 1 | - |
    | `obs_clip` | (0, 1e6] | - |
    | `charge_remaining` | 0 .. 1e6 | per step |
    | `actuator_tau` | 0 .. 3600 | s |
    | `actuator_rate` | (0, 1e9] or inf | units/s |
    | `twist_off_torque` | (0, 1e9] or None | N m |

    (the sources: :data:`drill_env.sim.params.PARAM_RANGES`, the bounds table of
    :mod:`drill_env.sim.simulator`, :data:`drill_env.task.rig.CONTROL_DT_RANGE`).  Actions must be
    real-valued arrays (integer or float dtype; complex, masked, string or object arrays
    raise an ``OptionError`` naming ``action``).

    ## Version History

    * v0: Initial version.
    """

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, render_mode: str | None = None, **kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        self.render_mode = render_mode
        self.core = make_core(1, render_mode, kwargs, "DrillStringEnv")
        self.control_dt = self.core.control_dt
        self.metadata = dict(self.metadata, render_fps=max(1, int(round(1.0 / self.control_dt))))
        self.action_space = spaces.Box(-1.0, 1.0, (self.core.actions.dim,), np.float32)
        self.observation_space = spaces.Box(self.core.obs_low, self.core.obs_high,
                                            dtype=np.float32)
        self._ashape = (self.core.actions.dim,)
        self._chart = None
        self._viewer = None
        self._started = False

    # -- introspection (obs_names, downhole_mask, obs_groups, action_names: CoreViews)
    @property
    def scenario(self):
        """The scenario of the current episode (main rig; None before the first reset)."""
        ep = self.core.episodes[0]
        return getattr(ep, "scenario", None)

    def action_to_physical(self, action) -> dict:
        """The physical inputs an action would command now (no lag), by input name."""
        return self.core.action_to_physical(action)

    def physical_to_action(self, **inputs) -> np.ndarray:
        """The action commanding the physical inputs ``v_cd, v_c`` [V], ``k_mr`` [N/m],
        ``c_mr`` [N s/m] (omitted: the episode-start value), float32, unclipped (main
        rig)."""
        return self.core.actions.to_action(**inputs)[0].astype(np.float32)

    # -- API ------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._own_arrays()  # unpickled from Ray's store: read-only arrays copied once
        super().reset(seed=seed)
        ep = self.core.resolve(options, self.np_random)
        self.core.reset_rows([0], [ep])
        self._started = True
        obs = self.core.observe()[0]
        info = self.core.info_row(0)
        if self.render_mode == "human":
            self.render()
        return obs, info

    def step(self, action):
        if not self._started:
            raise RuntimeError("call reset() before step() (and after a termination)")
        self._own_arrays()
        a = self.core.actions.check(action, self._ashape)[None, :]
        obs, reward, term, reasons = self.core.step(a)
        info = self.core.info_row(0)
        terminated = bool(term[0])
        if terminated:  # a real failure: the next step needs a reset
            info["termination"] = reasons[0]
            self._started = False
        # the episode ends after the core's horizon (episode_s / control_dt of the main
        # rig, episode_steps of a variant); the registered TimeLimit is the same limit at
        # the defaults (for longer episodes pass max_episode_steps to gymnasium.make too)
        truncated = not terminated and bool(self.core.steps[0] >= self.core.horizon)
        if self.render_mode == "human":
            self.render()
        return obs[0], float(reward[0]), terminated, truncated, info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; set render_mode="
                            "'rgb_array' or 'human' at construction")
            return None
        frame = self._frame()
        if self.render_mode == "rgb_array":
            return frame
        if self._viewer is None:
            from .render import HumanViewer

            self._viewer = HumanViewer(self.metadata["render_fps"])
        self._viewer.show(frame)
        return None

    def _frame(self) -> np.ndarray:
        from .render import StripChart

        if self._chart is None:
            self._chart = StripChart()
        return draw_row(self._chart, self.core, 0, self._started)

    def close(self):
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        if self._chart is not None:
            self._chart.close()
            self._chart = None
        super().close()


def draw_row(chart, core, i: int, started: bool, label: str = "") -> np.ndarray:
    """Row ``i`` of ``core`` drawn by a :class:`~drill_env.envs.render.StripChart`; the title
    shows the commanded inputs (held now), not the scenario's start setting."""
    hist = core.history_of(i) if started else np.zeros((0, 7))
    title = core.title(i, label) if started else label
    wd, vd = core.setpoints(i) if started else (float("nan"), float("nan"))
    return chart.draw(hist, wd, vd, title)
