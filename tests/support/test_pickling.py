"""Envs and simulators survive Ray's object store: unpickled with read-only arrays
(Ray's zero-copy numpy views), they step and continue bit for bit as the original
(drill_env/_support/pickling.py)."""

from __future__ import annotations

import importlib.util
import pickle

import gymnasium as gym
import numpy as np
import pytest

import drill_env  # noqa: F401  (registers the ids)
from drill_env.models.base import ModelSimulator
from drill_env.models import make_model
from drill_env._support.pickling import own_arrays
from agents.sweep import init_ray

N_STEPS = 4


def readonly_graph(obj) -> int:
    """What Ray's zero-copy does: every ndarray in the object graph made read-only
    (all objects, not only the package's).  Returns the number of arrays."""
    seen, n = set(), 0
    todo = [obj]
    while todo:
        o = todo.pop()
        if id(o) in seen or isinstance(o, (type, str, bytes, int, float, bool)) or o is None:
            continue
        seen.add(id(o))
        if isinstance(o, np.ndarray):
            o.setflags(write=False)
            n += 1
            continue
        if isinstance(o, dict):
            todo.extend(o.values())
        elif isinstance(o, (list, tuple, set, frozenset)):
            todo.extend(o)
        if hasattr(o, "__dict__"):
            todo.extend(vars(o).values())
    return n


def zero_copy_roundtrip(obj):
    """pickle protocol 5 with out-of-band buffers handed back read-only: Ray's path."""
    bufs = []
    data = pickle.dumps(obj, protocol=5, buffer_callback=bufs.append)
    return pickle.loads(data, buffers=[b.raw().toreadonly() for b in bufs])


def _actions(shape, n=N_STEPS, seed=1):
    rng = np.random.default_rng(seed)
    return [rng.uniform(-0.3, 0.3, shape).astype(np.float32) for _ in range(n)]


def _plain(x):
    """A step's output as comparable Python values (floats by their bits)."""
    if isinstance(x, np.ndarray):
        return ("nd", x.dtype.str, x.shape, x.tobytes())
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return tuple(_plain(v) for v in x)
    if isinstance(x, float):
        return ("f", np.float64(x).tobytes())
    return x


def _run(env, actions):
    return [_plain(env.step(a)) for a in actions]


def _scalar_env():
    env = gym.make("DrillString-v0")
    env.reset(seed=0, options={"start": "equilibrium", "settle_s": 0.5})
    env.step(np.zeros(4, np.float32))
    return env


def _vector_env():
    env = gym.make_vec("DrillString-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       start="equilibrium", settle_s=0.5)
    env.reset(seed=0)
    env.step(np.zeros((3, 4), np.float32))
    return env


def _model_env():
    env = gym.make("DrillString-RGD-v0")
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, np.float32))
    return env


MAKERS = {"scalar": _scalar_env, "vector": _vector_env, "rgd": _model_env}


@pytest.mark.parametrize("which", list(MAKERS))
def test_readonly_unpickled_env_continues_bit_for_bit(which):
    env = MAKERS[which]()
    clone = pickle.loads(pickle.dumps(env))
    assert readonly_graph(clone) > 20
    acts = _actions(env.action_space.shape)
    assert _run(clone, acts) == _run(env, acts)
    # and a reset of the clone (still its arrays, now owned) equals one of the original
    r1, r2 = env.reset(seed=5), clone.reset(seed=5)
    assert _plain(r1) == _plain(r2)
    assert _run(clone, acts[:2]) == _run(env, acts[:2])


@pytest.mark.parametrize("which", list(MAKERS))
def test_zero_copy_unpickled_env_continues_bit_for_bit(which):
    env = MAKERS[which]()
    clone = zero_copy_roundtrip(env)
    # the buffers did come back read-only (the spaces are not the env's to copy) ...
    assert not clone.action_space.low.flags.writeable
    # ... but the env's own arrays are writable copies
    core = getattr(clone.unwrapped, "core", None)
    if hasattr(core, "batch"):  # the main rig's core
        assert core.batch.Y.flags.writeable and core.actions.z.flags.writeable
    acts = _actions(env.action_space.shape)
    assert _run(clone, acts) == _run(env, acts)
    if core is not None and not hasattr(core, "batch"):  # a variant's core, after steps
        assert core.ACC.flags.writeable and core.actions.U_held.flags.writeable
        assert core.sims[0]._require().y.flags.writeable


def test_readonly_model_simulator_continues_bit_for_bit():
    sim = ModelSimulator(make_model("rgd"))
    sim.reset_stationary()
    sim.advance(0.5)
    clone = pickle.loads(pickle.dumps(sim))
    readonly_graph(clone)
    a, b = sim.advance(1.0, sample_dt=0.1), clone.advance(1.0, sample_dt=0.1)
    assert a.data.tobytes() == b.data.tobytes()
    assert _plain(sim.state.__dict__) == _plain(clone.state.__dict__)


def test_own_arrays_keeps_values_order_and_sharing():
    class Holder:  # a root object is always searched
        pass

    base = np.asfortranarray(np.arange(6.0).reshape(2, 3))
    base.setflags(write=False)
    h = Holder()
    h.a, h.b, h.t, h.d = base, base, (base, 1), {"x": [base]}
    assert own_arrays(h) == 1  # one array, referenced four times: one copy
    assert h.a is h.b is h.t[0] is h.d["x"][0]
    assert h.a.flags.writeable and h.a.flags.f_contiguous
    assert h.a.tobytes("A") == base.tobytes("A")
    assert own_arrays(h) == 0  # writable arrays are left alone


# -- real Ray ------------------------------------------------------------------------------
ray_missing = importlib.util.find_spec("ray") is None


@pytest.fixture(scope="module")
def ray_one_cpu():
    ray = pytest.importorskip("ray")
    started = not ray.is_initialized()
    if started:
        init_ray(num_cpus=1, log_to_driver=False)
    yield ray
    if started:
        ray.shutdown()


@pytest.mark.skipif(ray_missing, reason="ray is not installed")
@pytest.mark.parametrize("which", ["scalar", "vector"])
def test_env_through_ray_object_store_steps(ray_one_cpu, which):
    ray = ray_one_cpu
    env = MAKERS[which]()
    acts = _actions(env.action_space.shape)
    clone = ray.get(ray.put(env))
    assert _run(clone, acts) == _run(env, acts)

    def remote_steps(e, actions):  # a local function (no module globals): by value
        return [e.step(a) for a in actions]

    more = _actions(env.action_space.shape, seed=2)
    task = ray.remote(num_cpus=1)(remote_steps)
    got = ray.get(task.remote(ray.put(env), more))  # the env as a task argument
    assert [_plain(g) for g in got] == _run(env, more)
