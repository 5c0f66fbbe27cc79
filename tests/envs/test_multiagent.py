"""The PettingZoo two-agent env (drill_env.envs.multiagent): PettingZoo's API and seed tests,
and equality with the single-agent env."""

import numpy as np
import pytest

pytest.importorskip("pettingzoo", reason="pettingzoo not installed (pip install -e '.[marl]')")

from pettingzoo.test import parallel_api_test  # noqa: E402

from drill_env.envs.drill_string import DrillStringEnv  # noqa: E402
from drill_env.envs.multiagent import (AGENTS, DOWNHOLE_FIELD_INFO, DOWNHOLE_INFO,
                                       SURFACE_FIELD_INFO, SURFACE_INFO, DrillStringParallelEnv)
from drill_env.task.sensing import LOCAL_NAMES  # noqa: E402


@pytest.mark.filterwarnings("ignore:.*ignores options")
@pytest.mark.parametrize("sensing", ["field", "full"])
def test_parallel_api_test(sensing):
    parallel_api_test(DrillStringParallelEnv(sensing=sensing, episode_s=2.0), num_cycles=60)


@pytest.mark.filterwarnings("ignore:.*ignores options")
def test_parallel_seed_test():
    seed_test = pytest.importorskip("pettingzoo.test.seed_test")
    seed_test.parallel_seed_test(lambda: DrillStringParallelEnv(episode_s=2.0), num_cycles=50)


def test_spaces_and_infos():
    env = DrillStringParallelEnv()
    assert env.possible_agents == list(AGENTS)
    assert env.observation_space("surface").shape == (17,)
    assert "k_mr" not in env.surface_names and "mwd_age" in env.surface_names
    assert env.observation_space("downhole").shape == (len(LOCAL_NAMES),)
    obs, infos = env.reset(seed=0)
    # under field (the default) each side also gets its own field measurements only
    assert set(infos["surface"]) == set(SURFACE_INFO) | set(SURFACE_FIELD_INFO)
    assert set(infos["downhole"]) == set(DOWNHOLE_INFO) | set(DOWNHOLE_FIELD_INFO)
    assert "w_rt" not in infos["downhole"] and "w" not in infos["surface"]
    assert not any(k.startswith("tool_") for k in infos["surface"])
    assert not any(k.startswith(("meas_", "mwd_")) for k in infos["downhole"])
    _, infos = DrillStringParallelEnv(sensing="full").reset(seed=0)
    assert set(infos["surface"]) == set(SURFACE_INFO)
    assert set(infos["downhole"]) == set(DOWNHOLE_INFO)
    for a in AGENTS:
        assert env.observation_space(a).contains(obs[a])
    with pytest.raises(KeyError):
        env.step({"surface": np.zeros(2)})
    with pytest.raises(TypeError, match="fixed"):
        DrillStringParallelEnv(obs="surface")


def test_equals_the_single_agent_env():
    steps = 50
    acts = np.random.default_rng(3).uniform(-1, 1, (steps, 4)).astype(np.float32)
    par = DrillStringParallelEnv(sensing="field", episode_s=2.0)
    single = DrillStringEnv(sensing="field", episode_s=2.0)
    obs_p, _ = par.reset(seed=5)
    obs_s, _ = single.reset(seed=5)
    for k in range(steps):
        assert np.array_equal(obs_p["surface"], obs_s[par.surface_index])
        assert np.array_equal(obs_p["downhole"], single.unwrapped.core.local_obs()[0])
        if not par.agents:
            break
        obs_p, rew, term, trunc, _ = par.step({"surface": acts[k, :2], "downhole": acts[k, 2:]})
        obs_s, r, te, tr, info = single.step(acts[k])
        assert rew == {"surface": r, "downhole": r}
        assert term["surface"] == te and trunc["downhole"] == tr
        assert par.last_info == info
    assert k == 40 and not par.agents  # truncated after 2 s = 40 steps
