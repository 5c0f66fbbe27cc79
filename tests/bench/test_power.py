"""agents.bench.power: the power of a set's paired comparison, the starts it needs and the
SDs it is planned from, checked against closed forms and Monte Carlo simulations of the
model they assume; scripts/power.py on a synthetic runs.csv."""

from __future__ import annotations

import csv
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.bench import power as pw
from agents.bench.stats import iqm

ROOT = Path(__file__).resolve().parents[2]


def test_power_is_the_closed_form_and_alpha_at_no_difference():
    # S = 12, K = 8, sigma 0.2: se = 0.2 / sqrt(96); a 5 % decrease
    d, se = -math.log(0.95), 0.2 / math.sqrt(96)
    from statistics import NormalDist

    nd = NormalDist()
    want = nd.cdf(d / se - 1.959964) + nd.cdf(-d / se - 1.959964)
    assert pw.power(-0.05, 0.2, 12, 8) == pytest.approx(want, abs=1e-6)
    assert pw.power(0.0, 0.2, 12, 8) == pytest.approx(0.05, abs=1e-12)
    # a log-symmetric increase has the same power
    assert pw.power(1 / 0.95 - 1, 0.2, 12, 8) == pytest.approx(pw.power(-0.05, 0.2, 12, 8),
                                                               abs=1e-12)
    # the shifted t is below the normal at few degrees of freedom and tends to it
    assert pw.power(-0.05, 0.2, 12, 8, df=12) < want
    assert pw.power(-0.05, 0.2, 12, 8, df=10 ** 6) == pytest.approx(want, abs=1e-4)
    with pytest.raises(ValueError, match="sigma"):
        pw.power(-0.05, -1.0, 12, 8)


def test_power_matches_a_simulated_paired_test():
    """The model itself: S x K paired log-ratios with SD sigma and mean log(1 + delta),
    a two-sided t-test of their mean; the rejection rate is the shifted-t power."""
    rng = np.random.default_rng(1)
    S, K, sigma, delta = 12, 4, 0.15, -0.06
    n_sim = 4000
    d = rng.normal(math.log1p(delta), sigma, size=(n_sim, S * K))
    from scipy.stats import t

    tstat = d.mean(axis=1) / (d.std(axis=1, ddof=1) / math.sqrt(S * K))
    rate = float(np.mean(np.abs(tstat) > t.ppf(0.975, S * K - 1)))
    want = pw.power(delta, sigma, S, K, df=S * K - 1)
    assert abs(rate - want) < 3 * math.sqrt(want * (1 - want) / n_sim) + 0.01, (rate, want)


def test_required_starts_is_the_smallest_k_reaching_the_target():
    for sigma, delta, stat in ((0.2, -0.05, None), (0.1, -0.1, "mean"), (0.25, -0.05, "iqm"),
                               (0.05, -0.2, "iqm")):
        k = pw.required_starts(delta, sigma, 12, stat=stat)

        def p(k):
            return pw.power(delta, sigma, 12, k, df=None if stat is None
                            else pw.set_df(12, k, stat))
        assert p(k) >= 0.8
        assert k == pw.MIN_STARTS or p(k - 1) < 0.8
    # halving the SD (or doubling the scenarios) needs about a quarter (a half) of the K
    assert pw.required_starts(-0.05, 0.4, 12) == pytest.approx(
        4 * pw.required_starts(-0.05, 0.2, 12), rel=0.05)
    assert pw.required_starts(-0.05, 0.4, 24) == pytest.approx(
        pw.required_starts(-0.05, 0.4, 12) / 2, rel=0.05)
    with pytest.raises(ValueError, match="starts needed"):
        pw.required_starts(0.0, 0.2, 12, k_max=50)


def test_detectable_inverts_the_power():
    dd = pw.detectable(0.2, 12, 8)
    assert pw.power(-dd, 0.2, 12, 8) == pytest.approx(0.8, abs=0.01)


def test_trimmed_sd_is_the_trimmed_means_standard_error():
    """Tukey--McLaughlin: trimmed_sd / sqrt(n) is the SD of the IQM over repeated samples
    (normal and heavy-tailed data); with g = 0 it is the sample SD."""
    rng = np.random.default_rng(2)
    for n, draw in ((20, lambda s: rng.normal(size=s)), (16, lambda s: rng.standard_t(3, s))):
        x = draw((20000, n))
        mc = np.std([iqm(r) for r in x])
        est = np.mean([pw.trimmed_sd(r) for r in x[:2000]]) / math.sqrt(n)
        assert est == pytest.approx(mc, rel=0.12), (n, est, mc)
    y = rng.normal(size=3)
    assert pw.trimmed_sd(y) == pytest.approx(np.std(y, ddof=1))
    assert math.isnan(pw.trimmed_sd([1.0]))


def test_trim_failure_is_the_binomial_tail():
    # K = 8 keeps 4: fails when 3 or more of 8 starts are in the tail
    p = 1 / 12
    want = 1 - sum(math.comb(8, j) * p ** j * (1 - p) ** (8 - j) for j in range(3))
    assert pw.trim_failure(8, p) == pytest.approx(want)


def test_pools_group_the_seed_names():
    assert pw.pools(["a", "ppo", "ppo_s1", "ppo_s2", "x_s1"]) == {
        "a": ["a"], "ppo": ["ppo", "ppo_s1", "ppo_s2"], "x_s1": ["x_s1"]}


def _synthetic_runs(sigma: float, n_scen: int = 6, K: int = 10, seed: int = 3):
    """Runs whose paired log-ratio b/a has SD sigma within each scenario, a start
    effect shared by every controller and a seed pool for b."""
    rng = np.random.default_rng(seed)
    runs = []
    for s in range(n_scen):
        level = rng.uniform(0.3, 1.0)
        shared = rng.normal(0, 0.3, K)  # the start's effect on every controller
        noise = rng.normal(0, sigma, K)
        for k in range(K):
            a = level * math.exp(shared[k])
            runs.append({"controller": "cl", "kind": "classical", "scenario": f"s{s}",
                         "held_out": s % 2 == 1, "si_bha": a, "seed": k, "status": "ok"})
            for m, name in enumerate(("rl", "rl_s1")):
                # both seeds at start k: their mean is 0.8 a exp(noise_k)
                f = (1 + 0.1 * (1 if m else -1))
                runs.append({"controller": name, "kind": "rl", "scenario": f"s{s}",
                             "held_out": s % 2 == 1, "si_bha": 0.8 * a * math.exp(noise[k]) * f,
                             "seed": k, "status": "ok"})
    return runs


def test_pair_table_recovers_the_paired_sd_despite_a_shared_start_effect():
    sigma = 0.1
    runs = _synthetic_runs(sigma, n_scen=8, K=40)
    (row,) = pw.pair_table(runs, [("cl", "rl")], "all", n_scenarios=12, starts=8)
    assert row["b_seeds"] == 2 and row["scenarios"] == 8
    assert row["sigma_mean"] == pytest.approx(sigma, rel=0.15)  # not the 0.3 start effect
    assert row["rel_diff"] == pytest.approx(-0.2, abs=0.03)
    assert row["sigma_mean_ucl"] > row["sigma_mean"]
    assert row["K_mean_0.05"] == pw.required_starts(-0.05, row["sigma_mean_ucl"], 12,
                                                    stat="mean")
    with pytest.raises(ValueError, match="not in the runs"):
        pw.pair_table(runs, [("cl", "nope")])


def test_script_prints_the_k_table_and_refuses_bad_input(tmp_path):
    runs = _synthetic_runs(0.1)
    path = tmp_path / "runs.csv"
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(runs[0]))
        w.writeheader()
        w.writerows(runs)
    script = str(ROOT / "scripts" / "power.py")
    proc = subprocess.run([sys.executable, script, str(path), "--pair", "cl:rl", "--starts",
                           "8"], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    assert "| `rl` vs `cl` | 2/1 | 6 × 10 |" in proc.stdout
    assert "resolves at K=8" in proc.stdout
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    for args, msg in (([str(bad)], "not a benchmark runs.csv"),
                      ([str(tmp_path / "none.csv")], "no file"),
                      ([str(path), "--pair", "cl"], "is not A:B"),
                      ([str(path), "--delta", "0"], "argument --delta: must be"),
                      ([str(path), "--delta", "1.5"], "must be in (0, 1)")):
        proc = subprocess.run([sys.executable, script, *args], capture_output=True,
                              text=True, cwd=ROOT)
        assert proc.returncode == 2 and msg in proc.stderr, (args, proc.stderr)
        assert "Traceback" not in proc.stderr
