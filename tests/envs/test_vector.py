"""Tests of the native vector env: batched physics bit-identical to scalar envs."""

import pickle

import numpy as np
import pytest

import gymnasium as gym
from gymnasium.vector import AutoresetMode

import drill_env  # noqa: F401
from drill_env.envs.vector import DrillStringVectorEnv

# A configuration that exercises everything an autoreset does: short episodes, per-row
# randomised scenarios (drawn from each row's RNG), the equilibrium start with a settle,
# and terminations (twist-off below the stick-slip torque peaks) at row-dependent times.
KW = dict(randomize={"kmr_pct": (2.0, 100.0, "log"), "eps_mpa": (40.0, 50.0)},
          start="equilibrium", settle_s=0.3, twist_off_torque=6.0e3)


def _assert_info_equal(a, b, path="info"):
    assert set(a) == set(b), (path, set(a) ^ set(b))
    for k in b:
        if isinstance(b[k], dict):
            _assert_info_equal(a[k], b[k], f"{path}.{k}")
        else:
            x, y = np.asarray(a[k]), np.asarray(b[k])
            assert x.dtype == y.dtype, (path, k, x.dtype, y.dtype)
            assert x.shape == y.shape, (path, k)
            if x.dtype == object:
                assert list(x) == list(y), (path, k)
            else:
                assert np.array_equal(x, y), (path, k, x, y)


def _compare(venv, ref, actions, seed):
    o1, i1 = venv.reset(seed=seed)
    o2, i2 = ref.reset(seed=seed)
    assert o1.dtype == o2.dtype == np.float32 and np.array_equal(o1, o2)
    _assert_info_equal(i1, i2)
    n_term = n_trunc = 0
    for a in actions:
        s1, s2 = venv.step(a), ref.step(a)
        for x, y in zip(s1[:4], s2[:4]):
            assert x.dtype == y.dtype and np.array_equal(x, y)
        _assert_info_equal(s1[4], s2[4])
        n_term += int(np.sum(s1[2]))
        n_trunc += int(np.sum(s1[3]))
    return n_term, n_trunc


def test_make_vec_gives_native_vector_env():
    envs = gym.make_vec("DrillString-v0", num_envs=4, vectorization_mode="vector_entry_point")
    assert isinstance(envs, DrillStringVectorEnv)
    assert gym.make_vec("DrillString-v0", num_envs=2).__class__ is DrillStringVectorEnv
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.max_episode_steps == 1200
    assert envs.single_action_space == gym.spaces.Box(-1, 1, (4,), np.float32)
    assert envs.action_space.shape == (4, 4) and envs.observation_space.shape == (4, 18)
    assert envs.single_observation_space == gym.make("DrillString-v0").observation_space
    ab = gym.make_vec("DrillString-Absorber-v0", num_envs=3, obs="surface")
    assert ab.single_action_space.shape == (2,) and ab.single_observation_space.shape == (12,)
    obs, info = envs.reset(seed=0)
    assert obs.shape == (4, 18) and obs in envs.observation_space
    obs, rew, term, trunc, info = envs.step(envs.action_space.sample())
    assert rew.shape == term.shape == trunc.shape == (4,) and rew.dtype == np.float64
    assert info["si_bha"].shape == (4,) and info["_si_bha"].all()
    assert info["w"].shape == (4,) and info["_w"].all()
    assert not any(isinstance(v, dict) for v in info.values())  # flat
    with pytest.raises(ValueError, match="finite"):
        envs.step(np.full((4, 4), np.nan, np.float32))
    with pytest.raises(ValueError, match="shape"):
        envs.step(np.zeros((3, 4), np.float32))
    with pytest.raises(TypeError):
        DrillStringVectorEnv(num_envs=2, no_such_argument=1)


def test_vector_n1_equals_scalar():
    venv = gym.make_vec("DrillString-v0", num_envs=1, vectorization_mode="vector_entry_point")
    env = gym.make("DrillString-v0")
    rng = np.random.default_rng(1)
    o1, _ = venv.reset(seed=7)
    o2, _ = env.reset(seed=7)
    assert np.array_equal(o1[0], o2)
    for a in rng.uniform(-1.1, 1.1, (30, 4)).astype(np.float32):
        v, s = venv.step(a[None]), env.step(a)
        assert np.array_equal(v[0][0], s[0])
        assert v[1][0] == s[1] and v[2][0] == s[2] and v[3][0] == s[3]
        for k, val in s[4].items():
            if isinstance(val, dict):
                assert {kk: v[4][k][kk][0] for kk in val} == val
            else:
                assert v[4][k][0] == val, k


def test_vector_n3_equals_sync_vector_of_scalar_envs_across_autoresets():
    kw = dict(KW, max_episode_steps=15, twist_off_torque=5.6e3)
    venv = gym.make_vec("DrillString-v0", num_envs=3, vectorization_mode="vector_entry_point",
                        **kw)
    sync = gym.make_vec("DrillString-v0", num_envs=3, vectorization_mode="sync", **kw)
    rng = np.random.default_rng(5)
    actions = rng.uniform(-1.0, 1.0, (50, 3, 4)).astype(np.float32)
    n_term, n_trunc = _compare(venv, sync, actions, seed=100)
    assert n_term >= 2 and n_trunc >= 2  # autoresets after both, at row-dependent times
    # terminations happened too (twist-off), with the reason in the info
    venv.reset(seed=100)
    seen = False
    for a in actions:
        _, _, term, _, info = venv.step(a)
        if term.any():
            assert info["_termination"].tolist() == term.tolist()
            assert all("twist-off" in info["termination"][i] for i in np.flatnonzero(term))
            seen = True
    assert seen


def test_vector_n17_equals_scalar_envs():
    """17 rows: numpy's SIMD main loop and tail both in use; rows stay bit-identical."""
    n = 17
    venv = DrillStringVectorEnv(num_envs=n, action_set="absorber", start="equilibrium",
                                settle_s=0.2, randomize={"kmr_pct": (0.3, 100.0, "log")})
    envs = [drill_env.DrillStringEnv(action_set="absorber", start="equilibrium", settle_s=0.2,
                                     randomize={"kmr_pct": (0.3, 100.0, "log")})
            for _ in range(n)]
    obs, _ = venv.reset(seed=40)
    for i, e in enumerate(envs):
        assert np.array_equal(obs[i], e.reset(seed=40 + i)[0])
    rng = np.random.default_rng(2)
    for a in rng.uniform(-1, 1, (4, n, 2)).astype(np.float32):
        obs, rew, _, _, _ = venv.step(a)
        for i, e in enumerate(envs):
            o, r, *_ = e.step(a[i])
            assert np.array_equal(obs[i], o) and rew[i] == r


@pytest.mark.parametrize("threads", [1, 2])
def test_vector_num_threads_gives_the_same_bits(threads, monkeypatch):
    """``num_threads`` chooses the kernel and its thread count, never the result: 1 runs
    the serial kernels (the parallel ones are never called), 2 the parallel ones on two
    threads, with numba's own setting restored after each call; both equal the default
    env across autoresets and equilibrium settles."""
    import numba as nb

    from drill_env.sim import dynamics as dyn
    from drill_env.task import stepkernel as sk

    if threads > nb.config.NUMBA_NUM_THREADS:
        pytest.skip(f"numba has {nb.config.NUMBA_NUM_THREADS} thread(s)")
    calls = []
    for mod, name in ((sk, "step_rows_parallel"), (dyn, "advance_batch_parallel")):
        orig = getattr(mod, name)

        def spy(*args, _orig=orig, _name=name):
            calls.append((_name, nb.get_num_threads()))
            return _orig(*args)
        monkeypatch.setattr(mod, name, spy)
    before = nb.get_num_threads()

    def run(**kw):
        venv = DrillStringVectorEnv(num_envs=3, max_episode_steps=6, **kw, **KW)
        out = [venv.reset(seed=3)[0]]
        rng = np.random.default_rng(0)
        for a in rng.uniform(-1, 1, (14, 3, 4)).astype(np.float32):
            out += list(venv.step(a)[:4])
        return venv, out

    venv, mine = run(num_threads=threads)
    assert venv.batch.threads == threads and nb.get_num_threads() == before
    if threads == 1:
        assert calls == []  # the serial kernels only
    else:
        assert ("step_rows_parallel", threads) in calls
        assert {n for _, n in calls} == {threads}
    calls.clear()
    ref, theirs = run()
    assert ref.batch.threads is None and ("step_rows_parallel", before) in calls
    assert {n for _, n in calls} == {before}
    assert all(np.array_equal(x, y) for x, y in zip(mine, theirs))
    with pytest.raises(ValueError, match="num_threads must be a whole number"):
        DrillStringVectorEnv(num_envs=2, num_threads=0)
    with pytest.raises(ValueError, match="num_threads"):
        DrillStringVectorEnv(num_envs=2, num_threads=nb.config.NUMBA_NUM_THREADS + 1)


def test_vector_determinism_and_seeds():
    def run(seed):
        venv = DrillStringVectorEnv(num_envs=3, max_episode_steps=6, **KW)
        out = [venv.reset(seed=seed)[0]]
        rng = np.random.default_rng(0)
        for a in rng.uniform(-1, 1, (15, 3, 4)).astype(np.float32):
            o, r, te, tr, _ = venv.step(a)
            out += [o, r, te, tr]
        return out

    r1, r2 = run(9), run(9)
    assert all(np.array_equal(a, b) for a, b in zip(r1, r2))
    r3 = run(10)
    assert not np.array_equal(r1[0], r3[0])
    # seed s seeds row i with s + i; a list of seeds row by row
    v = DrillStringVectorEnv(num_envs=3, **KW)
    o_int, _ = v.reset(seed=20)
    o_list, _ = v.reset(seed=[20, 21, 22])
    assert np.array_equal(o_int, o_list)
    assert v.np_random_seed == (20, 21, 22)
    with pytest.raises(ValueError):
        v.reset(seed=[1, 2])


def test_partial_reset_with_mask():
    v = DrillStringVectorEnv(num_envs=3, **KW)
    obs0, _ = v.reset(seed=1)
    for _ in range(3):
        obs, *_ = v.step(np.zeros((3, 4), np.float32))
    mask = np.array([False, True, False])
    obs2, info = v.reset(seed=50, options={"reset_mask": mask})
    assert np.array_equal(obs2[[0, 2]], obs[[0, 2]])
    assert info["_t"].tolist() == mask.tolist() and info["t"][1] == 0.0
    ref = drill_env.DrillStringEnv(**KW)
    assert np.array_equal(obs2[1], ref.reset(seed=51)[0])  # row 1 got seed 50 + 1
    with pytest.raises(ValueError):
        v.reset(options={"reset_mask": np.zeros(3, bool)})


def test_vector_pickle_continues_identically():
    v = DrillStringVectorEnv(num_envs=2, max_episode_steps=5, **KW)
    v.reset(seed=0)
    rng = np.random.default_rng(4)
    for a in rng.uniform(-1, 1, (3, 2, 4)).astype(np.float32):
        v.step(a)
    c = pickle.loads(pickle.dumps(v))
    for a in rng.uniform(-1, 1, (8, 2, 4)).astype(np.float32):  # includes an autoreset
        s1, s2 = v.step(a), c.step(a)
        for x, y in zip(s1[:4], s2[:4]):
            assert np.array_equal(x, y)


def test_vector_render_rgb_array():
    v = DrillStringVectorEnv(num_envs=2, render_mode="rgb_array", action_set="absorber")
    v.reset(seed=0)
    v.step(np.zeros((2, 2), np.float32))
    frames = v.render()
    assert len(frames) == 2 and all(f.dtype == np.uint8 and f.shape == (480, 640, 3)
                                    for f in frames)
    v.close()
