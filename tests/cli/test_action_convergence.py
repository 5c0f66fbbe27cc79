"""The default step settings under random actions (``scripts/action_convergence.py``).

The validation set holds the absorber fixed; exploration switches it at every control
step (``K_mr`` from 0.001 to 100 %: each change sets the bit's mode on the absorber
ringing, at up to 1.26 kHz, above ``dynamics.RES_HZ``).  24 seeded windows of 10 uniform
random control steps (0.5 s) from the env's steady start run at the default, at
(5e-4, 1e-7) and at the script's reference (2.5e-5, 1e-8: its largest step alone
resolves the 1.26 kHz mode), and again at the reference from a kicked start.  The
windows are still predictable (the kick stays far below the tolerance), so a window's
difference from the reference is the integrator's error, and each window is compared
with itself -- not a threshold on a chaotic trajectory.  Errors are in units of each
metric's tolerance (SI 1 %; the off-bottom and stick fractions 5 % or 0.2 % of the
time).  Any change of the step control for the modes above ``RES_HZ`` must pass here:
letting the L-stable method damp them (the bit's error weights ignored while its mode is
above ``RES_HZ``) took 506 instead of 781 integrator steps per control step here, and
failed: 6 of the 24 windows off by more than 1 % in ``si_bit`` (1 at the default), the
median window 0.15 tolerances off (0.024).
"""

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

from drill_env.sim import dynamics as dyn
from drill_env.sim.simulator import Scenario

ROOT = Path(__file__).resolve().parents[2]
SEEDS, STEPS = 24, 10
COMPARED = ("si_bit", "si_bha", "off_bottom_fraction")

pytestmark = pytest.mark.chaos


def _script():
    mod = importlib.import_module('agents.cli.action_convergence')
    return mod


@pytest.fixture(scope="module")
def ac():
    return _script()


@pytest.fixture(scope="module")
def run(ac):
    lad = ac.convergence.LADDER
    return ac.run_all(SEEDS, STEPS, (lad[0], lad[2], ac.REFERENCE))


def _errors(ac, run, windows, metric):
    return ac.errors(windows, run["rungs"][-1], STEPS, metric)


def test_the_windows_switch_the_absorber_across_its_range(run):
    """The windows exercise what the validation set does not: stiff absorbers whose mode
    is above RES_HZ, and nearly free bits."""
    k = np.concatenate([w["k_frac"] for w in run["rungs"][0]])
    par = Scenario.paper().params
    k_res = dyn.RES_W2 * par.string.m_bit / par.K_mr_max  # the bit's mode at RES_HZ
    assert k.size == SEEDS * STEPS
    assert np.mean(k > k_res) >= 0.10
    assert np.mean(k < 1e-4) >= 0.10


def test_the_windows_are_predictable(ac, run):
    """A kick of 1e-6 of the start's rotary speed grows to at most a quarter of the
    tolerance: the windows are short enough to be compared one by one.  (Some windows
    amplify it a thousandfold in 0.5 s: seed 8's si_bit moves by 0.12 tolerances; over
    48 windows of 1 s, one moves by 2.)"""
    for m in COMPARED:
        e = _errors(ac, run, run["kicked"], m)
        assert e.size == SEEDS and e.max() <= 0.25, (m, e.max())


def test_the_ladder_converges_on_every_window(ac, run):
    """(5e-4, 1e-7) is within the tolerance of the reference on every window, and
    closer to it than the default."""
    for m in COMPARED:
        e_mid = _errors(ac, run, run["rungs"][1], m)
        e_def = _errors(ac, run, run["rungs"][0], m)
        assert e_mid.size == SEEDS and e_mid.max() <= 1.0, (m, e_mid.max())
        assert np.median(e_mid) < np.median(e_def) / 3, (m, np.median(e_mid), np.median(e_def))


def test_the_default_follows_the_random_windows(ac, run):
    """The default's median window is within a tenth of the tolerance, and at most one
    window in ten fails.  Not every window passes: a nearly free, lightly damped bit
    that bounces on the rock (K_mr ~ 0.001 %, C_mr ~ 1 %) leaves some windows 1-5 % off
    in si_bit at tol 1e-5 (3 of 48 in ``scripts/action_convergence.py``'s default run;
    tol 1e-7 follows them)."""
    for m in COMPARED:
        e = _errors(ac, run, run["rungs"][0], m)
        assert np.median(e) <= 0.1, (m, np.median(e))
        assert np.mean(e > 1.0) <= 0.10, (m, np.sort(e)[-3:])


def _flaky(x, fail_at, calls):
    """``x`` squared as a result with int keys and tuples; raises at ``fail_at`` and
    counts its calls in the file ``calls`` (one line per call)."""
    with open(calls, "a") as fh:
        fh.write(f"{x}\n")
    if x == fail_at:
        raise KeyboardInterrupt
    return {"metrics": {x: (float(x) ** 0.5, x * x)}, "t": x / 3.0}


def test_an_interrupted_run_keeps_its_results_and_the_next_one_resumes(tmp_path):
    """``convergence.journalled_map`` appends each result as it completes: interrupted
    after three of six jobs, the journal holds those three (exactly, int keys and tuples
    included), and the next run computes only the other three."""
    from agents.cli import convergence

    journal, calls = tmp_path / "j.jsonl", tmp_path / "calls"
    jobs = [(x, 3, str(calls)) for x in range(6)]
    with pytest.raises(KeyboardInterrupt):
        convergence.journalled_map(_flaky, jobs, 1, journal, pool=False)
    assert len(journal.read_text().splitlines()) == 3
    calls.write_text("")
    jobs_after = [(x, -1, str(calls)) for x in range(6)]  # other jobs: nothing reused
    fresh = convergence.journalled_map(_flaky, jobs_after, 1, None, pool=False)
    calls.write_text("")
    with open(journal, "a") as fh:
        fh.write('{"code": "cut sh')  # a line cut short by a crash is skipped
    resumed = convergence.journalled_map(_flaky, [(x, 3, str(calls)) for x in range(3)]
                                         + [(x, -1, str(calls)) for x in range(3, 6)],
                                         1, journal, pool=False)
    assert calls.read_text().split() == ["3", "4", "5"]  # 0-2 came from the journal
    assert resumed == fresh and resumed[1] == {"metrics": {1: (1.0, 1)}, "t": 1 / 3.0}
