"""Run a controller through an environment episode: the one loop every baseline and
every policy uses (benchmark, evaluation, tests)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from drill_env.sim import metrics

TRACE_SIGNALS = ("t", "w", "w_rt", "v_bit", "v_a", "v_top", "wob", "tob", "doc",
                 "surface_torque")


@dataclass
class EpisodeResult:
    """Metrics of one episode and (optionally) its traces at the control rate and the
    actions taken (``(steps, n)`` float32, with ``record=True``).  ``act_cpu_s`` is the
    CPU time the controller's ``act`` took over the episode (this process; a
    machine-dependent figure, not a metric)."""

    metrics: dict
    traces: dict = field(default_factory=dict)
    actions: np.ndarray | None = None
    steps: int = 0
    ret: float = 0.0
    termination: str | None = None
    act_cpu_s: float = 0.0


def run_episode(env, controller, seed: int | None = None, options: dict | None = None,
                record: bool = False, start=None) -> EpisodeResult:
    """Run one episode of ``controller`` in ``env`` (a scalar ``DrillString`` env).

    The metrics are the env's episode figures at the end (``si_bha``, ``si_bit``,
    ``ssi``, ``stick_fraction``, ``off_bottom_fraction``, ``rop_mm_s``) plus the
    mechanical specific energy and the energy per metre from the control-rate
    traces of WOB, TOB, bit speed and position.

    ``start``: optional ``start(scenario, state) -> SimState``, the state the episode
    starts from instead of ``state``, the env's own start (the cached steady start;
    the benchmark's seeded start perturbation, :func:`agents.bench.protocol.perturbed_start`);
    called during the env's reset with the episode's scenario.
    Everything else about the reset (clock at 0, accumulators, observer, action map)
    is the env's own, so the episode is an ordinary env episode from that state.
    """
    if start is None:
        obs, info = env.reset(seed=seed, options=options)
    else:
        obs, info = _reset_from(env, start, seed, options)
    controller.reset(seed=seed)
    u = env.unwrapped
    rows = [[info[k] for k in TRACE_SIGNALS + ("x_bit",)]]
    actions = []
    ret, steps, term_reason, act_cpu = 0.0, 0, None, 0.0
    while True:
        c0 = time.process_time()
        action = controller.act(obs, info)
        act_cpu += time.process_time() - c0
        if record:
            actions.append(np.array(action, dtype=np.float32))
        obs, reward, terminated, truncated, info = env.step(action)
        ret += float(reward)
        steps += 1
        rows.append([info[k] for k in TRACE_SIGNALS + ("x_bit",)])
        if terminated or truncated:
            if terminated:
                term_reason = str(info.get("termination", "terminated"))
            break
    tr = np.array(rows)
    traces = {k: tr[:, i] for i, k in enumerate(TRACE_SIGNALS + ("x_bit",))}
    t = traces["t"]
    m = {"si_bha": float(info["si_bha"]), "si_bit": float(info["si_bit"]),
         "ssi": float(info["ssi"]), "stick_fraction": float(info["stick_fraction"]),
         "off_bottom_fraction": float(info["off_bottom_fraction"]),
         "rop_mm_s": float(info["rop"]) * 1e3, "return": ret, "steps": steps,
         "terminated": term_reason is not None}
    if len(t) > 2 and t[-1] > t[0]:
        R_b = u.scenario.params.R_b
        m["mse_mpa"] = metrics.mechanical_specific_energy(
            t, traces["wob"], traces["tob"], traces["w"], traces["v_bit"], traces["x_bit"],
            R_b) / 1e6
        m["energy_per_m_mj"] = metrics.energy_per_metre(
            t, traces["wob"], traces["tob"], traces["w"], traces["v_bit"], traces["x_bit"]) / 1e6
    return EpisodeResult(metrics=m, traces=traces if record else {}, steps=steps, ret=ret,
                         termination=term_reason, act_cpu_s=act_cpu,
                         actions=np.array(actions) if record else None)


def _reset_from(env, start, seed, options):
    """``env.reset(seed, options)`` with the row's start state replaced by
    ``start(scenario, state)``: the env loads its start state through
    ``core.batch.load`` (:meth:`drill_env.task.rig.RigBatch.load`); for this one reset the
    batch's ``load`` is shadowed on the instance.  Checked afterwards: if the env did
    not start from the given state (its reset no longer goes through ``load``), this
    raises instead of silently running the unperturbed start."""
    u = env.unwrapped
    batch = u.core.batch
    orig = batch.load
    used = []

    def load(i, state, scenario):
        new = start(scenario, state)
        used.append(new)
        orig(i, new, scenario)

    batch.load = load
    try:
        obs, info = env.reset(seed=seed, options=options)
    finally:
        del batch.load
    if len(used) != 1 or not np.array_equal(batch.Y[0], used[0].y) or info["t"] != 0.0:
        raise RuntimeError("the env's reset did not start from the given start state "
                           "(agents.controllers.runner._reset_from: has DrillCore.reset_rows stopped "
                           "loading through RigBatch.load?)")
    return obs, info
