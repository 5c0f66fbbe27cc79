"""Bounded work: long kernel calls are chunked (Ctrl-C is seen between the chunks) and
the chunks take exactly the steps of one call (hashes of the states before/after)."""

import hashlib

import numpy as np
import pytest

from drill_env.sim import dynamics as dyn
from drill_env.task.rig import RigBatch
from drill_env.sim.simulator import Scenario, equilibrium_state


def _digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def _batch(scenarios, n_cells=64):
    b = RigBatch(len(scenarios), n_cells=n_cells)
    for i, sc in enumerate(scenarios):
        b.load(i, equilibrium_state(sc, n_cells), sc)
    return b


@pytest.mark.parametrize("n", [1, 3])
def test_equilibrium_settle_chunked_is_bit_identical(n):
    """RigBatch.settle (chunks of ~1 s) == one advance_batch call, bit for bit, over a
    settle of several seconds (stick-slip onset at the paper's point)."""
    scs = [Scenario.paper(), Scenario.paper(wd_rpm=90, vd_mm_s=5, kmr_pct=0.4),
           Scenario.paper(wd_rpm=150)][:n]
    dur = np.array([3.7, 2.2, 0.0])[:n]
    one, chunked = _batch(scs), _batch(scs)
    one.advance(dur)
    chunked.settle(dur)
    for b in (one, chunked):
        assert np.all(b.STATUS == dyn.OK)
    fields = ("Y", "PROF", "META", "T", "ACC")
    assert _digest(*(getattr(one, f) for f in fields)) == \
        _digest(*(getattr(chunked, f) for f in fields))
    assert np.array_equal(one.HST[:, 1:3], chunked.HST[:, 1:3])  # same accepted/rejected
    assert np.array_equal(one.OBS[dur > 0], chunked.OBS[dur > 0])


def test_model_simulator_chunked_is_bit_identical():
    """ModelSimulator.advance returns to Python every PAUSE units: the same steps, samples
    and accumulators as one kernel call."""
    from drill_env.models import base, make_model

    m = make_model("rgd")
    res = []
    for pause in (np.inf, 1.0):
        sim = base.ModelSimulator(m)
        st = m.stationary(sim.n_cells)
        st.y[m.i_w] *= 1.5
        sim.reset(st)
        old = base.PAUSE
        base.PAUSE = pause
        try:
            rec = sim.advance(7.3, sample_dt=0.25)
        finally:
            base.PAUSE = old
        s = sim.state
        res.append((_digest(s.y, s.profile, s.meta, rec.data,
                            np.array(list(rec.acc.values()))), sim.steps))
    assert res[0] == res[1]
