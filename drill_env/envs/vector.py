"""The native vector environment: ``N`` rigs in one batched numba kernel call per step."""

from __future__ import annotations

import numpy as np

import gymnasium as gym
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ..task.rig import MAX_ENVS, MAX_HORIZON, check_threads
from .drill_string import CoreViews, draw_row, make_core
from ..sim.options import check_int
from .._support.pickling import OwnsArrays


class DrillStringVectorEnv(OwnsArrays, CoreViews, VectorEnv):
    """``num_envs`` independent :class:`~drill_env.envs.drill_string.DrillStringEnv` rows of any model,
    batched in one core (see :mod:`drill_env.envs.drill_string` for the core contract).

    Main rig: all rigs live in one :class:`~drill_env.task.rig.RigBatch` and are advanced
    by one :func:`drill_env.sim.dynamics.advance_batch` call per step (plus one for the
    ``settle_s`` of rows that autoreset with ``start="equilibrium"``).  Variant models
    (``model="rgd"`` etc.): the rows of :class:`~drill_env.models.task.ModelCore` are
    advanced one after the other.  Every row runs the scalar code path, so the
    trajectories equal ``num_envs`` scalar envs bit for bit.  Made by
    ``gymnasium.make_vec(id, num_envs=N)`` for every registered id (the registered
    ``vector_entry_point``), or directly.

    * Arguments: ``num_envs``, ``max_episode_steps`` (truncation; default
      ``episode_s / control_dt`` = 1200; ``make_vec`` passes a ``-v0`` id's registered
      limit, the ``-v1`` ids register none; ``spec.max_episode_steps`` is the smaller
      of the two, the episode the env runs) and every
      keyword argument of :class:`~drill_env.envs.drill_string.DrillStringEnv`, which documents
      the spaces, reward, options and info.
    * Spaces: ``single_observation_space``/``single_action_space`` are the scalar
      env's; ``observation_space``/``action_space`` are batched (``(N, m)``,
      ``(N, n)`` float32 boxes).
    * Autoreset: ``autoreset_mode`` (the attribute and ``metadata["autoreset_mode"]``),
      ``AutoresetMode.DISABLED`` (TorchRL's choice: rows are reset only by
      ``reset(options={"reset_mask": mask})``; a row stepped past its end keeps
      drilling and keeps reporting ``truncated``) or, by default,
      ``AutoresetMode.NEXT_STEP`` (Gymnasium's default): the step after a row terminated or truncated
      resets it (its action is ignored; reward 0, ``terminated = truncated =
      False``, the reset observation and info).  Autoresets use the constructor's
      scenario defaults and ``randomize``, drawn from the row's own RNG.
    * Seeding: ``reset(seed=s)`` seeds row ``i`` with ``s + i`` (a list gives one
      seed per row, ``None`` keeps or randomly creates each row's RNG), exactly as
      ``N`` scalar envs ``reset(seed=s + i)``.  ``reset(options=...)`` applies the
      same options to every row; ``options["reset_mask"]`` (bool array) resets
      only those rows.
    * Info: the vector convention of Gymnasium 1.x: ``info[key]`` is an ``(N,)``
      array and ``info["_" + key]`` a bool mask of the rows that have it
      (``termination`` only where terminated); the scalar env's ``info`` is flat,
      so no nested dicts.  It equals what ``SyncVectorEnv`` builds from scalar
      envs.
    * Threads: ``num_threads`` (default ``None``: numba's current thread count, all
      cores unless ``NUMBA_NUM_THREADS`` or ``numba.set_num_threads`` says otherwise)
      spreads the main rig's rows over that many of numba's threads; ``1`` runs the
      serial kernel (no parallel region), the choice beside torch or in several
      processes, where numba's idle workers spin and take the cores from the others
      (the measurements are in ``scripts/train.py --help``).  The rows are independent,
      so every count gives the same bits.  Variant models advance their rows serially.
    * Rendering: ``render_mode="rgb_array"``; :meth:`render` returns a tuple of
      the ``N`` strip-chart frames.
    * Attributes of the core are readable on the env (``batch``, ``model``, ...).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20,
                "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, max_episode_steps: int | None = None,
                 render_mode: str | None = None,
                 autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                 num_threads: int | None = None, **kwargs):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or "
                             f"None, got {render_mode!r}")
        n = check_int("num_envs", num_envs, 1, MAX_ENVS)
        threads = check_threads(num_threads)
        self.num_envs = n
        self.render_mode = render_mode
        self.core = make_core(n, render_mode, kwargs, "DrillStringVectorEnv")
        batch = getattr(self.core, "batch", None)
        if batch is not None:
            batch.threads = threads
        self.control_dt = self.core.control_dt
        if max_episode_steps is None:
            max_episode_steps = self.core.horizon
        self.max_episode_steps = check_int("max_episode_steps", max_episode_steps, 1,
                                           MAX_HORIZON, "steps")
        #: Gymnasium's vector-env attribute (as ``metadata["autoreset_mode"]``)
        self.autoreset_mode = _check_autoreset_mode(autoreset_mode)
        self.metadata = dict(self.metadata, autoreset_mode=self.autoreset_mode,
                             render_fps=max(1, int(round(1.0 / self.control_dt))))
        self.single_action_space = spaces.Box(-1.0, 1.0, (self.core.actions.dim,), np.float32)
        self.single_observation_space = spaces.Box(self.core.obs_low, self.core.obs_high,
                                                   dtype=np.float32)
        self.action_space = batch_space(self.single_action_space, n)
        self.observation_space = batch_space(self.single_observation_space, n)
        self._ashape = (n, self.core.actions.dim)
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds: list[int | None] = [None] * n
        self._autoreset = np.zeros(n, dtype=bool)
        self._started = False
        self._charts = None

    # -- introspection (obs_names, downhole_mask, obs_groups, action_names: CoreViews)
    @property
    def np_random(self) -> tuple:
        """The rows' random generators (created with random seeds if never seeded)."""
        for i in range(self.num_envs):
            if self._rngs[i] is None:
                self._rngs[i], self._seeds[i] = seeding.np_random()
        return tuple(self._rngs)

    @property
    def np_random_seed(self) -> tuple:
        self.np_random
        return tuple(self._seeds)

    def _episode_steps(self) -> int:
        return int(min(self.max_episode_steps, self.core.horizon))

    # -- API --------------------------------------------------------------------------
    def reset(self, *, seed: int | list | None = None, options: dict | None = None):
        self._own_arrays()  # unpickled from Ray's store: read-only arrays copied once
        n = self.num_envs
        if seed is None:
            seeds = [None] * n
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(n)]
        else:
            seeds = list(seed)
            if len(seeds) != n:
                raise ValueError(f"a list of seeds must have num_envs={n} entries, got "
                                 f"{len(seeds)}")
        options = dict(options) if options else {}
        mask = np.ones(n, dtype=bool)
        if "reset_mask" in options:
            mask = options.pop("reset_mask")
            if not (isinstance(mask, np.ndarray) and mask.dtype == np.bool_
                    and mask.shape == (n,)):
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},)")
            if not mask.any():
                raise ValueError("options['reset_mask'] must select at least one env")
            if not self._started and not mask.all():
                raise ValueError("the first reset must reset every env")
        rows = np.flatnonzero(mask)
        for i in rows:
            if seeds[i] is not None or self._rngs[i] is None:
                self._rngs[i], self._seeds[i] = seeding.np_random(seeds[i])
        episodes = [self.core.resolve(options or None, self._rngs[i]) for i in rows]
        self.core.reset_rows(rows, episodes)
        self._autoreset[rows] = False
        self._started = True
        return self.core.observe(), self._vector_info(mask)

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        self._own_arrays()
        a = self.core.actions.check(actions, self._ashape)
        active = None
        if self._autoreset.any():
            rows = np.flatnonzero(self._autoreset)
            episodes = [self.core.resolve(None, self._rngs[i]) for i in rows]
            self.core.reset_rows(rows, episodes)
            active = ~self._autoreset
        obs, reward, term, reasons = self.core.step(a, active)
        # as the scalar env: the episode ends at episode_s (or max_episode_steps)
        trunc = self.core.steps >= min(self.max_episode_steps, self.core.horizon)
        if active is not None:
            trunc &= active
        info = self._vector_info(None, term, reasons)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._autoreset = term | trunc
        return obs, reward, term, trunc, info

    def _vector_info(self, mask=None, term=None, reasons=None) -> dict:
        """Gymnasium's vector info: arrays plus ``_key`` masks (rows in ``mask``)."""
        n = self.num_envs
        flat = self.core.info_arrays()
        full = mask is None or mask.all()
        m = np.ones(n, dtype=bool) if full else mask

        def masked(arr):
            if full:
                return arr
            out = np.zeros_like(arr)
            out[m] = arr[m]
            return out

        info = {}
        for k, v in flat.items():
            info[k] = masked(v)
            info["_" + k] = m.copy()
        if term is not None and term.any():
            txt = np.full(n, None, dtype=object)
            for i in np.flatnonzero(term):
                txt[i] = reasons[i]
            info["termination"] = txt
            info["_termination"] = term.copy()
        return info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; set "
                            "render_mode='rgb_array' at construction")
            return None
        from .render import StripChart

        if self._charts is None:
            self._charts = StripChart()
        return tuple(draw_row(self._charts, self.core, i, self._started, label=f"env {i}")
                     for i in range(self.num_envs))

    def close_extras(self, **kwargs):
        if self._charts is not None:
            self._charts.close()
            self._charts = None


def _check_autoreset_mode(mode) -> AutoresetMode:
    """``NEXT_STEP`` or ``DISABLED`` (an ``AutoresetMode`` or its value string)."""
    modes = (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED)
    try:
        m = AutoresetMode(mode)
    except ValueError:
        m = None
    if m not in modes:
        raise ValueError(f"autoreset_mode must be one of {[x.value for x in modes]}, got "
                         f"{mode!r}")
    return m


__all__ = ["DrillStringVectorEnv"]
