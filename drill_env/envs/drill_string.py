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
``step_info(i)`` (optional)                ``info_row(i)`` right after ``step``, from the
                                           numbers the step computed
``action_to_physical(a)``                  the physical inputs an action commands
``history_of(i)``, ``setpoints(i)``,       the render history (t, w, w_top, v_bit, v_a,
``title(i, label)``                        WOB, TOB), set-points and frame title
=========================================  ==============================================

Other public attributes of a core are readable on the environment
(``env.unwrapped.scenario``, ``.batch``, ``.params`` of the main rig; ``.model``,
``.sim`` of a variant), so agents see only the environment.
"""

from __future__ import annotations

import dataclasses
import inspect

import numpy as np

import gymnasium as gym
from gymnasium import spaces

from ..task.rig import CONTROL_DT_RANGE, TWIST_OFF_TORQUE, DrillCore
from ..sim.options import SCENARIO_OPTIONS, bounds_table, check_real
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
             randomize_points: int | None = None, start_gap_mm_max: float = 0.0,
             start_extra_s_max: float = 0.0) -> DrillCore:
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
                     randomize_points=randomize_points, start_gap_mm_max=start_gap_mm_max,
                     start_extra_s_max=start_extra_s_max)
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

    @property
    def actuator_rate(self) -> np.ndarray:
        """``(4,)`` rate limit of each physical input (``INPUT_NAMES`` order) in
        normalised units per second (inf: no limit); a copy."""
        return np.array(self.core.actions.rate, dtype=float)

    def _episode_steps(self) -> int:
        """The control steps after which this env truncates an episode."""
        return int(self.core.horizon)

    @property
    def spec(self):
        """The :class:`gymnasium.envs.registration.EnvSpec` that made this env (set by
        ``gymnasium.make``/``make_vec``; None otherwise), its ``max_episode_steps`` the
        episode this env runs: ``episode_s / control_dt`` (``episode_steps`` of a
        variant), whatever the registered value, so ``TimeFeatureWrapper`` and the
        like see the real horizon."""
        spec = self.__dict__.get("_spec")
        if spec is None:
            return None
        return dataclasses.replace(spec, max_episode_steps=self._episode_steps())

    @spec.setter
    def spec(self, value) -> None:
        self.__dict__["_spec"] = value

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

    A land rig drilling rock at a set-point table speed ``w_d`` and feed ``V_d`` (the
    Kamel, Muthalif & Falah 2025 rig): a drawworks DC motor feeds the string, a
    rotary-table DC motor turns it, the bit cuts rock (regenerative Detournay law), and
    an MRE-F axial absorber between the BHA and the bit has an adjustable stiffness
    ``K_mr`` and damping ``C_mr``.  At the default scenario (120 rpm, 7 mm/s, absorber
    rigid) the rig is in torsional stick-slip with coupled axial vibration.  The task:
    drill smoothly, i.e. minimise the paper's smoothness index (SI).  The physics is
    :mod:`drill_env.sim.simulator`.

    ``model=`` selects a variant model instead (``"rgd"``, ``"besselink"``,
    ``"liu8dof"``: :class:`drill_env.models.task.ModelCore`, in the model's own units):
    actions ``Box(-1, 1, (k,))`` over its ``action_inputs`` (``a = 0`` the stationary
    motion's inputs, ``+-1`` the model's bounds), observations its
    :meth:`~drill_env.models.base.Model.observe`, the same reward, a start
    ``"stationary"`` (bit speed kicked by ``perturb`` ``w_op U(-1, 1)``, seeded) or
    ``"developed"`` (``settle`` after a 50 % kick, advanced ``U(0, 2 pi)``), truncation
    after ``episode_steps`` (600); arguments ``params``, ``control_dt``,
    ``episode_steps``, ``action_inputs``, ``start``, ``perturb``, ``settle``, ``h_max``.

    ## Action Space

    ``Box(-1, 1, (n,), float32)``, ``n`` = 4 / 2 / 2 for ``action_set`` = ``"full"`` /
    ``"absorber"`` / ``"surface"``, held over one control period; values outside
    ``[-1, 1]`` are clipped, NaN/inf raise ``ValueError``.  Channels outside the set hold
    their episode-start value (nominal voltages; ``kmr_pct``/``cmr_pct``).

    | Num (full) | absorber | surface | Input | Physical range | Mapping of `a` |
    |---|---|---|---|---|---|
    | 0 | -  | 0 | table voltage `V_CD` | 0 .. 1.5 `V_CD,nom` (814 V at 120 rpm) | `V_nom (1 + a)` for `a < 0`, `V_nom (1 + a/2)` for `a >= 0` |
    | 1 | -  | 1 | drawworks voltage `V_c` | 0 .. 2 `V_c,nom` (16.0 V at 7 mm/s) | `V_nom (1 + a)` |
    | 2 | 0  | - | absorber stiffness `K_mr` | 0.001 % .. 100 % of 7.54e9 N/m | `K_max 10^(5 (a - 1)/2)` (log; `a=0`: 0.316 %) |
    | 3 | 1  | - | absorber damping `C_mr` | 1 % .. 100 % of 5.13e4 N s/m | `C_max 10^(a - 1)` (log; `a=0`: 10 %) |

    ``env.unwrapped.action_names``; ``action_to_physical``/``physical_to_action``
    convert; ``action_zero="start"`` puts ``a = 0`` at the episode-start inputs.

    ## Observation Space

    ``Box(-obs_clip, obs_clip, (m,), float32)`` (``obs_clip`` 10): deviations from the
    scenario's analytic steady drilling (subscript ``op``), about 0 when drilling
    steadily.  ``obs="full"``: the 18 entries; ``obs="surface"``: the 12 without the
    downhole group; ``sensing="field"``: the 18 noisy, the downhole ones by mud-pulse
    telemetry, plus ``mwd_age`` (:mod:`drill_env.task.sensing`).  ``env.unwrapped``'s
    ``obs_names``, ``obs_groups`` and ``downhole_mask`` describe them.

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

    ## Rewards

    Minus the control-period mean of the SI integrand,
    ``r = -(1/dt) int [alpha (1 - w/w_d)^2 + (1 - alpha)(1 - v/V_d)^2] dt``, exact over
    every integrator step: ``v`` the BHA velocity (``reward_velocity="bha"``) or the
    bit's (``"bit"``), ``alpha`` 0.5.  An episode of ``N`` steps returns ``-N SI^2``.
    On termination the steps left to ``episode_s`` are charged ``-charge_remaining``
    (1) each.

    ## Starting State

    ``start="steady"`` (default): the scenario's state after the paper's start, the bit
    lowered onto the rock and 60 s of drilling under the nominal inputs
    (:func:`~drill_env.sim.simulator.steady_start`: about 0.3 s once per scenario,
    then cached in memory and on disk); ``"equilibrium"``: the analytic steady state
    settled ``settle_s`` (5 s).  The clock starts at 0.

    * ``-v1``: ``reset(seed=s)`` draws the benchmark protocol's start
      (:func:`drill_env.task.rig.seeded_start`): the rock a further
      U[0, ``start_gap_mm_max`` = 1 mm] below the hanging bit (whole micrometres), then
      a further U[0, ``start_extra_s_max`` = 5 s] under the nominal inputs (whole
      milliseconds; with ``"equilibrium"`` added to ``settle_s``, no gap).  Reset
      options ``start_gap_mm``, ``start_extra_s`` pin them; ``{"start_gap_mm": 0,
      "start_extra_s": 0}`` is the paper's deterministic start.  With
      ``randomize_points=M`` the gap belongs to each of the M library points.
    * ``-v0``: the paper's start whatever the seed (both maxima 0).

    ``reset(options=...)`` (constructor arguments of the same names set the defaults):
    ``wd_rpm``, ``vd_mm_s``, ``kmr_pct``, ``cmr_pct``, ``eps_mpa``, ``sigma_mpa``,
    ``kc_mn_m``, ``ln_mm``, ``lp_m`` (scenario), ``start``, ``settle_s``,
    ``randomize={name: (lo, hi) or (lo, hi, "log")}`` (drawn from ``np_random``; explicit
    values win), ``start_gap_mm``, ``start_extra_s``.

    ## Episode End

    * Truncation after ``episode_s`` (60 s = 1200 steps at ``control_dt`` 0.05 s), by
      the env itself; ``env.spec.max_episode_steps`` is that number on ``-v1``
      (``gym.make(..., max_episode_steps=N)`` can only shorten it).  The ``-v0`` ids
      keep their registered ``TimeLimit`` (1200): pass ``max_episode_steps`` with
      ``episode_s``.
    * Termination on a real failure, ``info["termination"]`` the reason: numerical
      divergence, or twist-off (pipe torque at the surface beyond ``twist_off_torque``
      = 57.3 kN m, :data:`drill_env.task.rig.TWIST_OFF_TORQUE`).

    ``info`` is flat: ``t``, ``si_bha``, ``si_bit``, ``ssi``, ``stick``, ``off_bottom``,
    ``stick_fraction``, ``off_bottom_fraction``, ``wob``, ``tob``, ``doc``, ``rop``
    (:data:`drill_env.task.rig.INFO_KEYS`), every physical signal of
    :data:`drill_env.sim.dynamics.OBS_NAMES` (SI) and ``input_v_cd``, ``input_v_c``,
    ``input_k_mr``, ``input_c_mr`` (held inputs).

    ## Arguments

    ```python
    >>> import gymnasium as gym
    >>> env = gym.make("drill_env:DrillString-v1")     # imports drill_env itself
    >>> env = gym.make("DrillString-v1", action_set="absorber", obs="surface")
    >>> obs, info = env.reset(seed=0, options={"kmr_pct": 0.4, "cmr_pct": 100})
    >>> envs = gym.make_vec("DrillString-v1", num_envs=16)    # native vector env

    ```

    ``action_set``, ``obs``, ``sensing`` (None, ``"full"``, ``"surface"``, ``"field"`` or
    a ``FieldSensing``), ``control_dt`` (0.05 s), ``alpha``, ``reward_velocity``, the
    scenario options above, ``randomize``, ``randomize_points``, ``start``,
    ``settle_s``, ``start_gap_mm_max``, ``start_extra_s_max``, ``params`` (a
    :class:`~drill_env.sim.params.RigParams`), ``actuator_tau``, ``actuator_rate``,
    ``twist_off_torque`` (None: off), ``charge_remaining``, ``episode_s`` (60 s),
    ``obs_clip``, ``dt``, ``tol``, ``n_cells``, ``history_s``, ``action_zero``,
    ``model``; ``render_mode`` ``"rgb_array"`` (a strip chart) or ``"human"``.  Every
    value is checked: a one-line :class:`~drill_env.sim.params.OptionError` names the
    argument, its unit and range (below).

    ## Bounds

    | argument / option | range | unit |
    |---|---|---|
    {option_bounds}
    | `start_gap_mm`, `start_gap_mm_max` | 0 .. 100 | mm |
    | `start_extra_s`, `start_extra_s_max` | 0 .. 60 | s |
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

    The reset options' rows are generated from :data:`drill_env.sim.options.OPTIONS`.
    Actions must be real-valued arrays (integer or float dtype).

    ## Version History

    * v1: seeded starts by default (above); no registered ``TimeLimit``: the env
      truncates after ``episode_s`` and ``spec.max_episode_steps`` follows it (the
      variant models' ``-v1``: the spec only, their start was already seeded).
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
        core = self.core
        a = core.actions.check(action, self._ashape)[None, :]
        obs, reward, term, reasons = core.step(a)
        step_info = getattr(core, "step_info", None)  # the step's own numbers (main rig)
        info = step_info(0) if step_info is not None else core.info_row(0)
        terminated = bool(term[0])
        if terminated:  # a real failure: the next step needs a reset
            info["termination"] = reasons[0]
            self._started = False
        # the episode ends after the core's horizon (episode_s / control_dt of the main
        # rig, episode_steps of a variant); the registered TimeLimit is the same limit at
        # the defaults (for longer episodes pass max_episode_steps to gymnasium.make too)
        truncated = not terminated and bool(core.steps[0] >= core.horizon)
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


if DrillStringEnv.__doc__:  # the reset options' bounds, generated from the option table
    DrillStringEnv.__doc__ = DrillStringEnv.__doc__.replace("{option_bounds}", bounds_table(
        (*SCENARIO_OPTIONS, "settle_s"), header=False, what=False).replace("\n", "\n    "))


def draw_row(chart, core, i: int, started: bool, label: str = "") -> np.ndarray:
    """Row ``i`` of ``core`` drawn by a :class:`~drill_env.envs.render.StripChart`; the title
    shows the commanded inputs (held now), not the scenario's start setting."""
    hist = core.history_of(i) if started else np.zeros((0, 7))
    title = core.title(i, label) if started else label
    wd, vd = core.setpoints(i) if started else (float("nan"), float("nan"))
    return chart.draw(hist, wd, vd, title)
