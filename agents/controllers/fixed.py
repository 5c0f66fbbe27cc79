"""Open-loop baselines: the paper's nominal voltages with a held absorber.

* :class:`OpenLoop` -- the scenario's nominal voltages and the episode-start
  absorber setting (at the default scenario 100 %/100 %, the rigid absorber), held.
* :class:`FixedAbsorber` -- the nominal voltages with the absorber held at the
  setting a grid search of the smoothness index picked (:func:`tune_absorber`, the
  paper's Fig. 8 tuning done from the env's own start state and horizon).
"""

from __future__ import annotations

import json
import math
import os
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from drill_env.sim import metrics
from drill_env.sim.simulator import Inputs, Scenario, SimulationDiverged, Simulator, steady_start

from .base import Controller, episode_scenario

#: the default tuning grid (percent of the 100 % absorber values)
DEFAULT_K_PCTS = (0.1, 0.2, 0.3, 0.4, 0.6, 1.0, 100.0)
DEFAULT_C_PCTS = (25.0, 50.0, 75.0, 100.0)
DEFAULT_EPISODE_S = 60.0

_CACHE: dict = {}
_CACHE_LOCK = threading.Lock()


def _default_obs_mode(env, kwargs):
    kwargs.setdefault("obs_mode", getattr(env.unwrapped, "obs_set", "full"))
    return kwargs


def _grid_key(scenario: Scenario, k_pcts, c_pcts, episode_s: float, alpha: float) -> str:
    ks = ",".join(f"{float(k):.6g}" for k in k_pcts)
    cs = ",".join(f"{float(c):.6g}" for c in c_pcts)
    return f"{scenario.key()}|K={ks}|C={cs}|T={float(episode_s):g}|a={float(alpha):g}"


def absorber_si(scenario: Scenario, k_pct: float, c_pct: float,
                episode_s: float = DEFAULT_EPISODE_S, alpha: float = 0.5) -> float:
    """SI (BHA variant) of one episode with the absorber held at ``(k_pct, c_pct)``.

    The episode is the env's: it starts from :func:`~drill_env.sim.simulator.steady_start`
    of ``scenario`` (the episode-start absorber of ``scenario``), switches to the
    nominal voltages and the candidate absorber (semi-active: the spring force stays
    continuous) and runs ``episode_s`` seconds; the SI is
    :func:`drill_env.sim.metrics.smoothness_index` of ``w`` and ``v_a`` sampled at 10 ms.
    A diverged run scores ``inf``.
    """
    p = scenario.params
    sim = Simulator(scenario)
    sim.reset(steady_start(scenario))
    inp = Inputs(scenario.v_cd, scenario.v_c, p.k_mr(k_pct / 100.0), p.c_mr(c_pct / 100.0))
    try:
        rec = sim.advance(float(episode_s), inp, sample_dt=0.01)
    except SimulationDiverged:
        return math.inf
    return float(metrics.smoothness_index(rec.t, rec.w, rec.v_a, scenario.wd, scenario.vd,
                                          alpha=alpha))


def _point(args):
    return absorber_si(*args)


def tune_absorber(scenario: Scenario, k_pcts=DEFAULT_K_PCTS, c_pcts=DEFAULT_C_PCTS,
                  episode_s: float = DEFAULT_EPISODE_S, workers: int = 1, alpha: float = 0.5,
                  cache_file: str | os.PathLike | None = None) -> dict:
    """Grid search of the smoothness index over ``K_mr x C_mr`` at ``scenario``.

    Parameters
    ----------
    scenario : Scenario
        The operating point; its own absorber setting is the episode-start state.
    k_pcts, c_pcts : sequences of float
        Candidate ``K_mr`` and ``C_mr`` in percent of the 100 % values.
    episode_s : float
        Horizon of each simulation [s] (the env episode's, 60 s by default).
    workers : int
        Processes for the grid points (1: serial).  The result does not depend on it.
    alpha : float
        SI weight of the speed term (0.5, the paper's).
    cache_file : path, optional
        A JSON file to read the result from and write it to (keyed like the memory
        cache).  Results are always cached in memory per (scenario key, grid,
        horizon, alpha).

    Returns
    -------
    dict
        ``k_pct``, ``c_pct`` (the best point; ties go to the first in grid order),
        ``si`` (its SI), ``grid`` (SI matrix, rows ``k_pcts``, columns ``c_pcts``),
        ``k_pcts``, ``c_pcts``, ``key``.
    """
    key = _grid_key(scenario, k_pcts, c_pcts, episode_s, alpha)
    with _CACHE_LOCK:
        if key in _CACHE:
            return json.loads(json.dumps(_CACHE[key]))
    disk = {}
    if cache_file is not None and Path(cache_file).exists():
        try:
            disk = json.loads(Path(cache_file).read_text())
        except (OSError, ValueError):
            disk = {}
        if key in disk:
            with _CACHE_LOCK:
                _CACHE[key] = disk[key]
            return json.loads(json.dumps(disk[key]))
    pts = [(scenario, float(k), float(c), float(episode_s), float(alpha))
           for k in k_pcts for c in c_pcts]
    if workers and workers > 1:
        with ProcessPoolExecutor(max_workers=int(workers)) as ex:
            sis = list(ex.map(_point, pts))
    else:
        sis = [_point(a) for a in pts]
    grid = np.array(sis, dtype=float).reshape(len(k_pcts), len(c_pcts))
    flat = np.where(np.isfinite(grid), grid, np.inf).ravel()
    i = int(np.argmin(flat))
    ik, ic = divmod(i, len(c_pcts))
    res = {"k_pct": float(k_pcts[ik]), "c_pct": float(c_pcts[ic]), "si": float(grid[ik, ic]),
           "grid": [[(float(v) if math.isfinite(v) else None) for v in row] for row in grid],
           "k_pcts": [float(k) for k in k_pcts], "c_pcts": [float(c) for c in c_pcts],
           "key": key}
    with _CACHE_LOCK:
        _CACHE[key] = res
    if cache_file is not None:
        try:
            disk = {}
            if Path(cache_file).exists():
                disk = json.loads(Path(cache_file).read_text())
            disk[key] = res
            Path(cache_file).parent.mkdir(parents=True, exist_ok=True)
            tmp = Path(f"{cache_file}.{os.getpid()}.tmp")
            tmp.write_text(json.dumps(disk, indent=1))
            os.replace(tmp, cache_file)
        except (OSError, ValueError):
            pass
    return json.loads(json.dumps(res))


class OpenLoop(Controller):
    """The paper's open loop: nominal voltages, episode-start absorber, held.

    ``V_CD = K_mo n_o w_d`` and ``V_c = K_m n_dw N V_d / R_dw`` (542.9 V and 8.01 V
    at 120 rpm / 7 mm/s) and the absorber of the episode start (``kmr_pct``,
    ``cmr_pct`` of the env; 100 %/100 % by default).  No tuning.  At the default
    scenario this is full torsional stick-slip: SI (BHA) 0.838, stick fraction
    7.2 % over the 60 s episode.
    """

    name = "open_loop"
    action_set = "full"

    @classmethod
    def from_env(cls, env, **kwargs) -> "OpenLoop":
        return cls(env, **_default_obs_mode(env, kwargs))

    def act(self, obs, info):
        sc = self.env.scenario
        return self.action(v_cd=sc.v_cd, v_c=sc.v_c, k_mr=sc.k_mr, c_mr=sc.c_mr)


class FixedAbsorber(Controller):
    """Nominal voltages with the absorber held at a tuned ``(K_mr, C_mr)``.

    Tuning (:func:`tune_absorber`): a grid search of the SI (BHA axial velocity,
    alpha = 0.5) over ``K_mr`` {0.1, 0.2, 0.3, 0.4, 0.6, 1, 100} % x ``C_mr``
    {25, 50, 75, 100} %, each point simulated from the env's start state
    (:func:`~drill_env.sim.simulator.steady_start`) over the env's horizon with the
    inputs held -- exactly what an episode of this controller does -- and cached
    per scenario.  At the default scenario (120 rpm, 7 mm/s, start 100 %/100 %,
    i.e. from fully developed stick-slip) the 60 s grid picks ``K_mr`` 0.3 %,
    ``C_mr`` 25 % with SI 0.566 (grid rows K 0.1 .. 100 %: 0.67-0.77, 0.58-0.64,
    0.57-0.61, 0.57-0.60, 0.59, 0.58, 0.84; 100 %/100 %: 0.839).  The switch from
    the rigid start unloads the spring (a softening keeps the elastic deflection,
    :func:`drill_env.sim.dynamics.apply_inputs`), the BHA settles onto the soft spring,
    and the developed stick-slip cycle survives the switch: a fixed absorber alone
    calms the axial BHA motion but not the torsion (see
    :class:`agents.controllers.composite.Composite` for the absorber beside a torsional loop).
    The tuning is
    done once, at the scenario the env has when the controller is built.

    Parameters
    ----------
    k_pct, c_pct : float, optional
        The absorber setting [%]; tuned by :func:`tune_absorber` when either is None.
    tune_kw : dict, optional
        Keyword arguments for :func:`tune_absorber` (grid, horizon, workers, cache file).
    """

    name = "fixed_absorber"
    action_set = "full"

    def __init__(self, env, obs_mode: str = "full", k_pct: float | None = None,
                 c_pct: float | None = None, tune_kw: dict | None = None):
        super().__init__(env, obs_mode)
        self.tuning = None
        if k_pct is None or c_pct is None:
            sc = episode_scenario(self.env, type(self).__name__)
            kw = dict(tune_kw or {})
            kw.setdefault("episode_s", float(getattr(self.env, "episode_s", DEFAULT_EPISODE_S)))
            self.tuning = tune_absorber(sc, **kw)
            k_pct = self.tuning["k_pct"] if k_pct is None else k_pct
            c_pct = self.tuning["c_pct"] if c_pct is None else c_pct
        self.k_pct, self.c_pct = float(k_pct), float(c_pct)

    @classmethod
    def from_env(cls, env, k_pct: float | None = None, c_pct: float | None = None,
                 **kwargs) -> "FixedAbsorber":
        """Build for ``env``; tunes the absorber at the env's current scenario
        (``env.reset()`` first; the scenario of the default options otherwise)."""
        u = env.unwrapped
        if u.scenario is None:
            env.reset(seed=0)
        return cls(env, k_pct=k_pct, c_pct=c_pct, **_default_obs_mode(env, kwargs))

    def act(self, obs, info):
        sc = self.env.scenario
        p = sc.params
        return self.action(v_cd=sc.v_cd, v_c=sc.v_c, k_mr=p.k_mr(self.k_pct / 100.0),
                           c_mr=p.c_mr(self.c_pct / 100.0))
