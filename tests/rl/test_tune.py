"""Ray Tune search of the SB3 hyperparameters (agents/rl/tuning.py, scripts/tune.py): a
two-trial ASHA search on a local 2-CPU Ray instance, the best config written back as
RL-Zoo YAML, and that YAML retrained by scripts/train.py reproducing the trial."""

from __future__ import annotations

import csv
import importlib.util
import sys
from pathlib import Path

import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")

from agents.rl import training, tuning  # noqa: E402
from agents.sweep import init_ray  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
HYPER = ROOT / "agents" / "hyperparams"
TIMESTEPS, EVAL_FREQ = 256, 128
#: a PPO that updates within a few hundred env steps; the eval scenarios of test_sb3
#: (their steady starts are cached by then)
SMALL = {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 2,
         "policy_kwargs": "dict(net_arch=[32, 32], activation_fn=nn.Tanh, log_std_init=-1.0)"}
SPACE = {"learning_rate": {"grid": [3e-4, 3e-3]}}


def _load(name: str):
    mod = importlib.import_module(f"agents.cli.{name}")
    return mod


def _small_config(tmp: Path) -> Path:
    doc = yaml.safe_load((HYPER / "ppo.yml").read_text())
    doc["DrillString-v0"].update(SMALL)
    doc["project"]["checkpoint_freq"] = 0  # the keys only train.py reads
    doc["project"]["eval"]["scenarios"] = ["critical", "wd_rpm=100,ln_mm=1.5"]
    p = tmp / "ppo_small.yml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.fixture(scope="module")
def searched(tmp_path_factory):
    """``scripts/tune.py`` (in-process) with two trials on a local 2-CPU Ray."""
    ray = pytest.importorskip("ray")
    tmp = tmp_path_factory.mktemp("tune")
    cfg = _small_config(tmp)
    space = tmp / "space.yml"
    space.write_text(yaml.safe_dump(SPACE))
    if ray.is_initialized():
        ray.shutdown()
    init_ray(num_cpus=2, log_to_driver=False)
    try:
        rc = _load("tune").main(["--algo", "ppo", "--config", str(cfg), "--space", str(space),
                                 "--samples", "1", "--timesteps", str(TIMESTEPS),
                                 "--eval-freq", str(EVAL_FREQ), "--episode-s", "1",
                                 "--seed", "2", "--out", str(tmp / "out"), "--quiet"])
    finally:
        ray.shutdown()
    assert rc == 0
    return tmp


def test_two_trials_report_eval_si_and_write_the_best_yaml(searched):
    trials = list(csv.DictReader(open(searched / "out" / "trials.csv")))
    assert sorted(float(t["learning_rate"]) for t in trials) == [3e-4, 3e-3]
    for t in trials:
        assert t["status"] == "ok" and int(t["env_steps"]) == TIMESTEPS
        curve = [float(v) for v in t["curve"].split(";")]
        assert len(curve) == TIMESTEPS // EVAL_FREQ + 1  # at 0, 128, 256 env steps
        assert curve[-1] == float(t["eval_si"]) and 0 < curve[-1] < 5
    best = min(trials, key=lambda t: float(t["eval_si"]))
    text = (searched / "out" / "best.yml").read_text()
    assert text.startswith("# PPO on DrillString-v0") and "scripts/train.py" in text
    cfg = training.load_config(searched / "out" / "best.yml")
    assert cfg["learning_rate"] == f"lin_{float(best['learning_rate'])!r}"  # still linear
    assert cfg["n_timesteps"] == TIMESTEPS and cfg["eval"]["freq"] == EVAL_FREQ
    assert cfg["n_envs"] == 2 and cfg["env_kwargs"]["episode_s"] == 1.0


def test_best_yaml_retrains_the_trial_bit_for_bit(searched, tmp_path):
    """The local run (scripts/train.py, this process) of the written config equals the
    Ray trial's evaluations exactly."""
    import torch

    threads = torch.get_num_threads()
    try:
        rc = _load("train").main(["--algo", "ppo", "--config",
                                  str(searched / "out" / "best.yml"), "--seed", "2",
                                  "--timesteps", str(TIMESTEPS), "--out", str(tmp_path),
                                  "--no-progress"])
    finally:
        torch.set_num_threads(threads)
    assert rc == 0
    local = [r["mean_si"] for r in csv.DictReader(open(tmp_path / "eval.csv"))]
    trials = list(csv.DictReader(open(searched / "out" / "trials.csv")))
    best = min(trials, key=lambda t: float(t["eval_si"]))
    assert [repr(float(v)) for v in local] == best["curve"].split(";")


@pytest.mark.parametrize("space, message", [
    ({"learning_rat": {"uniform": [1e-4, 1e-3]}}, "not a hyperparameter of ppo"),
    ({"learning_rate": {"normal": [1e-4, 1e-3]}}, "unknown distribution 'normal'"),
    ({"learning_rate": {"loguniform": [0.0, 1e-3]}}, "low > 0"),
    ({"net_arch.pi": {"choice": [[64]]}}, "only policy_kwargs.NAME may be dotted"),
    ({}, "non-empty mapping"),
])
def test_bad_space_is_a_clear_error(space, message):
    with pytest.raises(tuning.SpaceError, match=message):
        tuning.check_space(space, "ppo")


def test_apply_config_keeps_schedules_and_nests_policy_kwargs():
    base = {"learning_rate": "lin_3e-4", "clip_range": 0.2, "policy_kwargs": {"net_arch": [8]}}
    cfg = tuning.apply_config(base, {"learning_rate": 1e-3, "clip_range": 0.1,
                                     "policy_kwargs.log_std_init": -2.0})
    assert cfg == {"learning_rate": "lin_0.001", "clip_range": 0.1,
                   "policy_kwargs": {"net_arch": [8], "log_std_init": -2.0}}
    assert base["policy_kwargs"] == {"net_arch": [8]}  # a copy


def test_cli_errors_exit_2(tmp_path, capsys, monkeypatch):
    cfg = _small_config(tmp_path)
    space = tmp_path / "bad_space.yml"
    space.write_text("gama: {uniform: [0.9, 0.99]}\n")
    tune = _load("tune")
    if importlib.util.find_spec("ray") is not None:
        with pytest.raises(SystemExit) as ei:
            tune.main(["--algo", "ppo", "--config", str(cfg), "--space", str(space)])
        assert ei.value.code == 2 and "'gama' is not a hyperparameter" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    with pytest.raises(SystemExit) as ei:
        tune.main(["--algo", "ppo", "--config", str(cfg)])
    assert ei.value.code == 2 and "pip install -e .[ray]" in capsys.readouterr().err
