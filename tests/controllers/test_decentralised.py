"""agents/controllers/decentralised.py: the same episode as two PettingZoo agents and as one
single-agent controller; each part sees only its side's signals."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="pettingzoo not installed (pip install -e '.[marl]')")

from agents.controllers.decentralised import Decentralised  # noqa: E402
from drill_env.envs.drill_string import DrillStringEnv  # noqa: E402
from drill_env.envs.multiagent import DrillStringParallelEnv  # noqa: E402


@pytest.mark.parametrize("law", ["fixed", "skyhook"])
def test_parallel_and_single_agent_runs_are_identical(law):
    kw = dict(sensing="field", episode_s=3.0)
    par = DrillStringParallelEnv(**kw)
    obs_p, infos = par.reset(seed=9)
    cp = Decentralised(par, law=law)
    cp.reset(seed=9)
    single = DrillStringEnv(**kw)
    obs_s, info = single.reset(seed=9)
    cs = Decentralised(single, law=law)
    cs.reset(seed=9)
    ret_p = ret_s = 0.0
    n = 0
    while par.agents:
        a_p = cp.actions(obs_p, infos)
        a_s = cs.act(obs_s, info)
        assert np.array_equal(np.concatenate([a_p["surface"], a_p["downhole"]]), a_s)
        obs_p, rew, term, trunc, infos = par.step(a_p)
        obs_s, r, te, tr, info = single.step(a_s)
        assert rew["surface"] == r
        ret_p += rew["downhole"]
        ret_s += r
        n += 1
        assert (term["surface"] or trunc["surface"]) == (te or tr)
    assert n == 60 and ret_p == ret_s
    assert cs.name == f"decentralised_{law}"


def test_parts_see_only_their_side():
    env = DrillStringEnv(sensing="field", episode_s=1.0)
    env.reset(seed=0)
    ctrl = Decentralised(env, law="skyhook")
    _, info = env.step(np.zeros(4, np.float32))[::4][0], env.step(np.zeros(4, np.float32))[4]
    info_s, info_d = ctrl.split(info)
    assert "w" not in info_s and "wob" not in info_s and "w_rt" in info_s
    assert "w_rt" not in info_d and "hook_load" not in info_d and "wob" in info_d
    with pytest.raises(KeyError):  # the surface part cannot run on downhole signals
        ctrl.act_surface(None, info_d)


@pytest.mark.parametrize("sensing, law", [("field", "skyhook"), ("field", "clipped_optimal"),
                                          ("full", "groundhook")])
def test_the_registry_composite_is_the_decentralised_controller(sensing, law):
    """``soft_torque_<law>`` (one controller on the flat info, in the env's observation
    mode) and Decentralised (each part on its side's info only) act the same, step for
    step: under ``field`` both read only the field sensors (the surface part the noisy
    surface signals, the downhole law the tool's noisy signals)."""
    from agents.controllers.semiactive import SoftTorqueSemiActive

    a, b = (DrillStringEnv(sensing=sensing, episode_s=3.0) for _ in range(2))
    a.reset(seed=2)
    b.reset(seed=2)
    ca = SoftTorqueSemiActive(a, obs_mode=a.unwrapped.obs_set, law=law)
    cb = Decentralised(b, law=law)
    for c in (ca, cb):
        c.reset(seed=2)
    oa, ia = a.reset(seed=2)
    ob, ib = b.reset(seed=2)
    for _ in range(60):
        x, y = ca.act(oa, ia), cb.act(ob, ib)
        assert np.array_equal(x, y)
        oa, _, ta, tra, ia = a.step(x)
        ob, _, tb, trb, ib = b.step(y)
        if ta or tra:
            break
    assert ca.parts[1].measure.side == "downhole"
    assert ca.parts[0].measure.obs_mode == sensing


def test_field_laws_do_not_read_the_truth():
    """Under ``field`` a semi-active law reads the tool's noisy signals: its commands
    differ from the same law on the exact signals of the same states."""
    from agents.controllers.semiactive import Skyhook

    env = DrillStringEnv(sensing="field", episode_s=2.0)
    obs, info = env.reset(seed=3)
    field = Skyhook(env, obs_mode="field")
    exact = Skyhook(env, obs_mode="full")
    assert field.local(info)["v_a"] == info["tool_v_a"] != exact.local(info)["v_a"]
