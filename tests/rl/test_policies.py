"""The policies shipped in ``agents/policies/``: each loads through the registry (as
the benchmark loads it), runs an episode, and acts deterministically."""

import json

import numpy as np
import pytest

from agents.controllers import registry
from agents.controllers.runner import run_episode

POLICIES = sorted(registry.POLICY_DIR.glob("*.zip"))


def test_a_full_a_surface_and_a_field_policy_are_shipped():
    obs = {json.loads(p.with_suffix(".json").read_text())["obs"] for p in POLICIES}
    assert {"full", "surface", "field"} <= obs, [p.name for p in POLICIES]
    for p in POLICIES:
        assert p.with_name(p.stem + ".vecnormalize.pkl").is_file(), p


@pytest.mark.parametrize("path", POLICIES, ids=lambda p: p.stem)
def test_shipped_policy_runs_an_episode_deterministically(path):
    registry.discover_policies()
    entry = registry.get(path.stem)
    assert entry.kind == "rl"
    env = registry.make_env(path.stem, episode_s=3.0, wd_rpm=110.0)
    runs = []
    for _ in range(2):
        res = run_episode(env, registry.make(path.stem, env), seed=3, record=True)
        runs.append((res, res.actions))
    (r1, a1), (r2, a2) = runs
    assert r1.steps == 60 and not r1.metrics["terminated"]
    assert np.isfinite(r1.metrics["si_bha"]) and r1.metrics["si_bha"] < 2.0
    np.testing.assert_array_equal(a1, a2)  # deterministic=True, fixed seed
    assert r1.ret == r2.ret
    assert a1.dtype == np.float32 and np.all(np.abs(a1) <= 1.0)


@pytest.mark.slow
def test_best_shipped_policy_beats_the_best_classical_on_the_held_out_set():
    """The RL issue's claim under the benchmark's protocol (60 s episodes, the seeded
    independent starts 0-2 of :func:`agents.bench.runs.run_cell`, paired): on the
    pre-registered held-out scenarios (agents.bench.protocol.HELD_OUT) ``ppo_residual_rock`` has a
    held-out mean SI (BHA) below 0.8 x that of SoftTorque + the closed-loop-tuned absorber
    (the oracle classical controller).  A mean over 12 episodes, not one chaotic
    trajectory: the README's K = 5 block gives 0.268 [0.218, 0.358] against 0.548
    [0.416, 0.772]."""
    from agents.bench import protocol
    from agents.bench import runs

    registry.discover_policies()
    starts = [0, 1, 2]
    mean = {}
    for name in ("ppo_residual_rock", "soft_torque_absorber"):
        sis = []
        for i, h in enumerate(protocol.HELD_OUT):
            task = {"entry": registry.get(name), "scenario": f"h{i}", "held_out": True,
                    "options": dict(protocol.CRITICAL, **h), "seeds": starts,
                    "start_extras": [protocol.start_extra_s(k) for k in starts],
                    "start_gaps": [protocol.start_gap_m(k) for k in starts], "quick": False,
                    "episode_s": protocol.DEFAULT_EPISODE_S, "record_seed": None,
                    "keep_going": False}
            sis += [r["row"]["si_bha"] for r in runs.run_cell(task)]
        mean[name] = float(np.mean(sis))
    assert mean["ppo_residual_rock"] < 0.8 * mean["soft_torque_absorber"], mean
