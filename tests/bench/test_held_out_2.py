"""The second pre-registered held-out set (agents.bench.protocol.HELD_OUT_2): its draw,
its place in the training box, that nothing trained or tuned on it, the benchmark's
``--held-out-set`` option, and its ranking by distinguishable groups (Holm-adjusted
paired tests, agents.bench.stats.paired_groups) in the board and the report."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np
import pytest

from agents.bench import protocol
from agents.bench.protocol import SCENARIO_KEYS
from agents.bench.stats import holm, paired_groups, paired_test, relative_difference_ci

ROOT = Path(__file__).resolve().parents[2]
HYPER = ROOT / "agents" / "hyperparams"


def test_held_out_2_is_the_committed_latin_hypercube_of_the_training_box():
    from agents.rl.training import env_kwargs, load_config

    h2 = protocol.HELD_OUT_2
    assert len(h2) >= 12
    assert protocol.draw_latin_hypercube(len(h2), protocol.HELD_OUT_2_SEED) == h2
    box = env_kwargs(load_config(HYPER / "ppo_residual_rock.yml"))["randomize"]
    assert {k: tuple(v) for k, v in protocol.HELD_OUT_BOX.items()} == box
    n = len(h2)
    exact = protocol.draw_latin_hypercube(n, protocol.HELD_OUT_2_SEED,
                                          digits={k: 12 for k in box})
    for k, (lo, hi) in box.items():
        # one scenario per stratum of every key's range: both ends covered within 1/n
        strata = sorted(int((h[k] - lo) / (hi - lo) * n) for h in exact)
        assert strata == list(range(n)), (k, strata)
        unit = 10.0 ** -protocol.HELD_OUT_DIGITS[k]
        assert all(abs(h[k] - e[k]) <= unit / 2 + 1e-9 for h, e in zip(h2, exact))
        assert all(lo <= h[k] <= hi for h in h2)
    assert len({protocol.scenario_name(h) for h in h2}) == n


def test_held_out_2_was_seen_by_no_training_tuning_or_selection():
    from agents.controllers.semiactive import TUNING_SCENARIOS
    from agents.rl.training import eval_scenarios, load_config

    h2 = [dict(h) for h in protocol.HELD_OUT_2]
    assert not [h for h in h2 if h in [dict(x) for x in protocol.HELD_OUT]]
    assert not [h for h in h2 if h in [dict(x) for x in TUNING_SCENARIOS]]
    names = {protocol.scenario_name(h) for h in h2}
    for path in sorted(HYPER.glob("*.yml")):
        ev = [n for n, _ in eval_scenarios(load_config(path)["eval"]["scenarios"])]
        assert not set(ev) & names, path.name
    for h in h2:  # and no eval block may select on them
        spec = ",".join(f"{k}={v:g}" for k, v in h.items())
        with pytest.raises(ValueError, match="HELD_OUT_2"):
            eval_scenarios(["critical", spec])


def test_benchmark_scenarios_keep_set_1_by_default_and_add_set_2_on_request():
    default = protocol.benchmark_scenarios()
    assert [n for n, _, h in default if h] == [protocol.scenario_name(h)
                                               for h in protocol.HELD_OUT]
    two = protocol.benchmark_scenarios(held_out_set="2")
    assert [n for n, _, h in two if h] == [protocol.scenario_name(h)
                                           for h in protocol.HELD_OUT_2]
    both = protocol.benchmark_scenarios(held_out_set="both")
    assert len([1 for *_, h in both if h]) == len(protocol.HELD_OUT) + len(protocol.HELD_OUT_2)
    for n, opts, h in two:
        if h:
            assert opts["kmr_pct"] == 100.0 and opts["cmr_pct"] == 100.0
    with pytest.raises(ValueError, match="held-out set"):
        protocol.benchmark_scenarios(held_out_set="3")


def test_benchmark_cli_held_out_set_option():
    from agents.cli.benchmark import parse_args

    a = parse_args(["--held-out-set", "2", "--controllers", "open_loop", "--out", "/tmp/x"])
    assert a.starts == protocol.HELD_OUT_2_STARTS and a.held_out
    assert sum(h for *_, h in a.scenarios) == len(protocol.HELD_OUT_2)
    a = parse_args(["--controllers", "open_loop", "--out", "/tmp/x"])
    assert a.starts == protocol.DEFAULT_STARTS and a.held_out_set == "1"
    assert sum(h for *_, h in a.scenarios) == len(protocol.HELD_OUT)
    a = parse_args(["--held-out-set", "both", "--starts", "3", "--controllers", "open_loop",
                    "--out", "/tmp/x"])
    assert a.starts == 3
    with pytest.raises(SystemExit):
        parse_args(["--held-out-set", "2", "--no-held-out", "--controllers", "open_loop"])


# -- the statistics of the groups --------------------------------------------------------
def test_holm_step_down():
    # m = 4: thresholds 0.0125, 0.0167, 0.025, 0.05 on the sorted p-values
    assert holm([0.01, 0.04, 0.015, 0.03]) == [True, False, True, False]
    assert holm([0.2, 0.001, 0.04]) == [False, True, False]
    assert holm([0.01, 0.012, 0.02, 0.03]) == [True, True, True, True]
    assert holm([math.nan, 0.001]) == [False, True]


def _rows(rng, effects, n_scen=6, K=8, start_sd=0.3, noise=0.03):
    """Rows whose per-start values share a large start effect; row i is exp(effect_i)
    times the others."""
    shared = [rng.normal(0, start_sd, K) for _ in range(n_scen)]
    levels = rng.uniform(0.3, 1.0, n_scen)
    return [[lv * np.exp(sh + e + rng.normal(0, noise, K)) for lv, sh in zip(levels, shared)]
            for e in effects]


def test_paired_test_is_consistent_with_its_interval_and_pairs_the_starts():
    rng = np.random.default_rng(5)
    a, b = _rows(rng, [0.0, -0.05])
    v, lo, hi, p = paired_test(a, b, "iqm")
    assert hi < 0 and p < 0.05
    # unpaired (the starts shuffled for b) the shared start effect swamps the 5 %
    b_shuffled = [rng.permutation(x) for x in b]
    v2, lo2, hi2, p2 = paired_test(a, b_shuffled, "iqm")
    assert hi2 - lo2 > 3 * (hi - lo) and p2 > 0.05
    assert paired_test(a, a)[3] == 1.0
    # a (members, K) stratum is its members' values at each start, paired by column
    pool = [np.stack([x * 0.9, x * 1.1]) for x in b]
    v3, lo3, hi3 = relative_difference_ci(a, pool)
    assert v3 == pytest.approx(relative_difference_ci(a, b)[0])
    assert hi3 < 0
    with pytest.raises(ValueError, match="same starts"):
        paired_test(a, [x[:-1] for x in b])


def test_paired_groups_separate_what_the_data_separates():
    rng = np.random.default_rng(6)
    # three levels, 20 % apart, two rows each 0.5 % apart, one broken row
    rows = _rows(rng, [0.0, 0.005, -0.2, -0.195, 0.2, 0.205])
    rows.append([np.full(8, np.nan)] * 6)
    gs = paired_groups(rows, "iqm")
    assert [g["group"] for g in gs] == [2, 2, 1, 1, 3, 3, 4]
    assert [g["rank"] for g in gs] == [3, 3, 1, 1, 5, 5, 7]
    assert [g["tie"] for g in gs][:6] == [True] * 6
    assert gs[2]["leader"] == gs[3]["leader"] in (2, 3) and gs[0]["leader"] in (0, 1)
    assert gs[4]["p"] > 0.05 or gs[5]["p"] > 0.05
    # identical rows: one group
    same = _rows(rng, [0.0])
    assert {g["group"] for g in paired_groups(same * 3)} == {1}


def _board_runs(rng):
    """Runs of a benchmark with set 2 (K = 8): a classical controller, a 10 % better
    one and an RL pool of two seeds 30 % better, sharing each start's effect."""
    scen = protocol.benchmark_scenarios(quick=True, held_out_set="2")
    runs = []
    for name, opts, held in scen:
        shared = rng.normal(0, 0.2, 8)
        level = rng.uniform(0.3, 1.0)
        for ctrl, kind, f in (("base", "classical", 1.0), ("better", "classical", 0.9),
                              ("rl", "rl", 0.7), ("rl_s1", "rl", 0.7)):
            for k in range(8):
                runs.append({"controller": ctrl, "kind": kind, "scenario": name,
                             "held_out": held, "obs": "full", "seed": k,
                             "si_bha": level * f * math.exp(shared[k] + rng.normal(0, 0.02)),
                             **{m: 1.0 for m in ("si_bit", "ssi", "stick_fraction",
                                                 "off_bottom_fraction", "rop_mm_s",
                                                 "energy_per_m_mj", "mse_mpa", "return")},
                             **{k: opts.get(k, math.nan) for k in SCENARIO_KEYS},
                             "wall_s": 0.0, "terminated": False,
                             "status": "ok", "error": "", "start_extra_s": 0.0,
                             "start_gap_m": 0.0})
    return scen, runs


def test_board_and_report_rank_set_2_by_groups_on_its_primary_statistic():
    from agents.bench import board as _board, report
    from agents.bench.runs import aggregate

    scen, runs = _board_runs(np.random.default_rng(7))
    b = _board.leaderboard(aggregate(runs), scen, runs,
                           group_of=lambda c: "rl" if c.startswith("rl") else None)
    assert b["held"] == [] and len(b["held2"]) == len(protocol.HELD_OUT_2)
    assert b["held2_stat"] == protocol.HELD_OUT_2_STATISTIC == "iqm"
    assert b["held2_agg"] == protocol.HELD_OUT_2_AGGREGATE == "geo"
    by = {d["controller"]: d for d in b["ranking"]}
    assert by["rl (2 seeds)"]["held2"]["by_start"][0].shape == (2, 8)
    assert by["rl (2 seeds)"]["held2_group"]["group"] == 1
    assert by["better"]["held2_group"]["group"] == 2
    assert by["base"]["held2_group"]["group"] == 3
    assert b["held2_groups"] == 3
    a = argparse.Namespace(env="DrillString-v0", episode_s=10.0, starts=8, start_extra_s=5.0,
                           start_gap_mm=1.0, scenarios=scen)
    md = report.markdown(b, a)
    assert "**3 distinguishable groups** among 5 rows" in md
    assert "Held-out set 2, best RL against best classical: `rl (2 seeds)`" in md
    assert ("(IQM, geometric over scenarios); relative difference −22 %" in md
            and "the interval excludes 0" in md)


def test_board_without_set_2_is_unchanged():
    from agents.bench import board as _board, report
    from agents.bench.runs import aggregate

    _, runs = _board_runs(np.random.default_rng(8))
    scen = protocol.benchmark_scenarios(quick=True, held_out_set="2")[:-1]  # incomplete
    runs = [r for r in runs if r["scenario"] in {n for n, *_ in scen}]
    b = _board.leaderboard(aggregate(runs), scen, runs)
    assert "held2" not in b and len(b["held"]) == len(protocol.HELD_OUT_2) - 1
    a = argparse.Namespace(env="DrillString-v0", episode_s=10.0, starts=8, start_extra_s=5.0,
                           start_gap_mm=1.0, scenarios=scen)
    assert "Held-out set 2" not in report.markdown(b, a)


def test_geometric_aggregation_weights_every_scenario_alike():
    """agg="geo": the paired relative difference is the geometric mean of the per-scenario
    ratios, so a scenario at 40 times the others' level (the box's bit-bounce corner)
    counts as one of S; the arithmetic mean lets it decide."""
    rng = np.random.default_rng(9)
    a, b = _rows(rng, [0.0, -0.1], n_scen=6, noise=0.0)
    b[0] = a[0] * 1.3  # one scenario where b is 30 % worse, at 40 x the level
    a[0], b[0] = 40 * a[0], 40 * b[0]
    ratios = [np.mean(y) / np.mean(x) for x, y in zip(a, b)]
    v, lo, hi = relative_difference_ci(a, b, "mean", "geo")
    assert v == pytest.approx(np.exp(np.mean(np.log(ratios))) - 1)
    assert v < 0 and hi < 0  # five of six scenarios 10 % better
    va = relative_difference_ci(a, b, "mean")[0]
    assert va > 0.2  # the arithmetic mean: the one loud scenario's +30 %
    from agents.bench.stats import bootstrap_ci, point

    assert point(a, "iqm", "geo") == pytest.approx(
        np.exp(np.mean([np.log(np.sort(x)[2:6].mean()) for x in a])))
    lo, hi = bootstrap_ci(a, "iqm", "geo")
    assert lo <= point(a, "iqm", "geo") <= hi

