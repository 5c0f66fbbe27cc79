"""``scripts/curves.py``: learning curves across seeds (IQM over runs x eval scenarios,
stratified bootstrap intervals) from training runs' ``eval.csv``."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from agents.bench.stats import iqm
from agents.cli import curves


def _run(d, rows):
    d.mkdir(parents=True)
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["env_steps", "wall_s", "mean_si", "si_a", "si_b"])
        w.writeheader()
        for steps, a, b in rows:
            w.writerow({"env_steps": steps, "wall_s": 1.0, "mean_si": (a + b) / 2,
                        "si_a": a, "si_b": b})
    return d


def test_curve_is_the_stratified_iqm_over_seeds_at_common_steps(tmp_path):
    rng = np.random.default_rng(0)
    vals = rng.uniform(0.2, 1.0, (5, 2, 2))  # run, eval, scenario
    dirs = [_run(tmp_path / f"s{k}", [(0, *vals[k, 0]), (100, *vals[k, 1])]
                 + ([(200, 0.1, 0.1)] if k else [])) for k in range(5)]
    rc = curves.main(["--runs", "g=" + ",".join(map(str, dirs)), "--out", str(tmp_path / "o")])
    assert rc == 0
    rows = list(csv.DictReader(open(tmp_path / "o" / "curves.csv")))
    assert [int(r["env_steps"]) for r in rows] == [0, 100]  # 200: not reached by run 0
    for j, r in enumerate(rows):
        want = np.mean([iqm(vals[:, j, s]) for s in range(2)])  # per scenario, then mean
        assert float(r["iqm"]) == pytest.approx(want, rel=1e-12)
        assert float(r["mean"]) == pytest.approx(vals[:, j].mean(), rel=1e-12)
        assert float(r["lo"]) <= float(r["iqm"]) <= float(r["hi"])
        assert float(r["lo"]) < float(r["hi"])
    assert (tmp_path / "o" / "curves.png").read_bytes()[:4] == b"\x89PNG"


def test_identical_seeds_give_a_point_interval(tmp_path):
    dirs = [_run(tmp_path / f"s{k}", [(0, 0.5, 0.7)]) for k in range(3)]
    curves.main(["--runs", "g=" + ",".join(map(str, dirs)), "--out", str(tmp_path / "o")])
    r, = csv.DictReader(open(tmp_path / "o" / "curves.csv"))
    assert float(r["lo"]) == float(r["iqm"]) == float(r["hi"]) == pytest.approx(0.6)


def test_a_folder_without_eval_csv_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert curves.entry.__doc__
    with pytest.raises(SystemExit) as e:
        curves.main(["--runs", f"g={tmp_path / 'empty'}", "--out", str(tmp_path / "o")])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "no eval.csv" in err
