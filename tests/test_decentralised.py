"""agents/decentralised.py: the same episode as two PettingZoo agents and as one
single-agent controller; each part sees only its side's signals."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="pettingzoo not installed (pip install -e '.[marl]')")

from agents.decentralised import Decentralised  # noqa: E402
from drill_env.env import DrillStringEnv  # noqa: E402
from drill_env.multiagent import DrillStringParallelEnv  # noqa: E402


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
