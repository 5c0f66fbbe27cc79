"""Stable-Baselines3 tooling: the VecEnv adapter, short training runs of PPO, SAC and
TD3 (``scripts/train.py``), loading a saved model (``scripts/evaluate.py``, the
registry hook) and determinism of the loaded policy."""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
yaml = pytest.importorskip("yaml")
import torch  # noqa: E402

from agents.rl.sb3 import DrillVecEnv, ObsNormalizer, SB3Policy, algo_of, vecnormalize_path
from drill_env.envs.vector import DrillStringVectorEnv  # noqa: E402

torch.set_num_threads(1)

from subproc_util import script_env  # tests/subproc_util.py

ROOT = Path(__file__).resolve().parents[2]
TRAIN = ROOT / "scripts" / "train.py"
EVALUATE = ROOT / "scripts" / "evaluate.py"
HYPER = ROOT / "agents" / "hyperparams"

# short episodes, cheap randomised equilibrium starts
VKW = dict(episode_s=1.0, start="equilibrium", settle_s=1.0,
           randomize={"wd_rpm": (100.0, 140.0), "ln_mm": (0.8, 1.6)})


def _load_script(path: Path, name: str):
    """The command-line module behind ``scripts/<stem>.py`` (``name`` is unused)."""
    return importlib.import_module(f"agents.cli.{path.stem}")


def _subprocess(script: Path, *args, timeout=300):
    env = script_env()
    return subprocess.run([sys.executable, str(script), *map(str, args)], cwd=ROOT, env=env,
                          capture_output=True, text=True, timeout=timeout)


# -- the VecEnv adapter ------------------------------------------------------------------
def test_vecenv_reset_and_step_shapes():
    v = DrillVecEnv(3, **VKW)
    v.seed(0)
    obs = v.reset()
    assert obs.shape == (3,) + v.observation_space.shape and obs.dtype == np.float32
    assert len(v.reset_infos) == 3 and "si_bha" in v.reset_infos[0]
    obs, rew, done, infos = v.step(np.zeros((3,) + v.action_space.shape, np.float32))
    assert obs.shape == (3, 18) and obs.dtype == np.float32
    assert rew.shape == (3,) and rew.dtype == np.float32
    assert done.shape == (3,) and done.dtype == np.bool_ and not done.any()
    assert isinstance(infos, list) and len(infos) == 3
    assert all(isinstance(i, dict) and "terminal_observation" not in i for i in infos)
    assert v.get_attr("control_dt") == [0.05] * 3
    assert v.env_is_wrapped(object) == [False] * 3
    v.close()


def test_vecenv_matches_native_env_bit_for_bit():
    """Same obs/rewards as the native env; on done: terminal_observation = the native
    final obs, TimeLimit.truncated, and the returned obs = the native autoreset's."""
    v, n = DrillVecEnv(3, **VKW), DrillStringVectorEnv(3, **VKW)
    v.seed(7)
    obs = v.reset()
    on, _ = n.reset(seed=7)
    assert np.array_equal(obs, on)
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(45):  # 20 steps per episode: two episode ends
        a = rng.uniform(-1, 1, (3, 4)).astype(np.float32)
        obs, rew, done, infos = v.step(a)
        on, rn, te, tr, _ = n.step(a)
        assert np.array_equal(rew, rn.astype(np.float32))
        assert np.array_equal(done, te | tr)
        if done.any():
            n_done += 1
            for i in np.flatnonzero(done):
                assert np.array_equal(infos[i]["terminal_observation"], on[i])
                assert infos[i]["TimeLimit.truncated"] is bool(tr[i] and not te[i])
            on, rn, te, tr, _ = n.step(a)  # the native NEXT_STEP autoreset step
            assert not (te | tr).any() and np.all(rn == 0)
        assert np.array_equal(obs, on)
    assert n_done == 2
    v.close()
    n.close()


def test_vecenv_seeding_reproducible_and_distinct():
    def roll(seed):
        v = DrillVecEnv(2, **VKW)
        v.seed(seed)
        out = [v.reset()]
        for _ in range(25):
            out.append(v.step(np.full((2, 4), 0.1, np.float32))[0])
        return np.stack(out)

    a, b, c = roll(3), roll(3), roll(4)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


def test_vecenv_under_sb3_wrappers_reports_episodes():
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    v = VecNormalize(VecMonitor(DrillVecEnv(2, **VKW)))
    v.seed(0)
    v.reset()
    eps, term = [], []
    for _ in range(21):
        _, _, done, infos = v.step(np.zeros((2, 4), np.float32))
        eps += [i["episode"] for i in infos if "episode" in i]
        term += [i["terminal_observation"] for i in infos if "terminal_observation" in i]
    assert len(eps) == 2 and all(e["l"] == 20 for e in eps)
    assert len(term) == 2 and all(t.shape == (18,) for t in term)


def test_vecenv_options_must_be_one_dict():
    v = DrillVecEnv(2, **VKW)
    v.set_options([{"wd_rpm": 100.0}, {"wd_rpm": 110.0}])
    with pytest.raises(ValueError, match="one options dict"):
        v.reset()
    v.set_options({"wd_rpm": 100.0})
    v.reset()


# -- training ----------------------------------------------------------------------------
#: per-algorithm overrides that make a run of a few thousand steps do real updates
SMALL = {
    "ppo": {"n_steps": 256, "batch_size": 128, "n_epochs": 2},
    "sac": {"learning_starts": 200, "buffer_size": 5000, "batch_size": 64,
            "policy_kwargs": {"net_arch": [64, 64]}},
    "td3": {"learning_starts": 200, "buffer_size": 5000, "batch_size": 64,
            "policy_kwargs": {"net_arch": [64, 64]}},
}
SMALL["recurrent_ppo"] = {"n_steps": 128, "batch_size": 128, "n_epochs": 2,
                          "policy_kwargs": {"net_arch": [32], "lstm_hidden_size": 32}}
STEPS = {"ppo": 2048, "sac": 1000, "td3": 1000, "recurrent_ppo": 1024}
HAVE_CONTRIB = importlib.util.find_spec("sb3_contrib") is not None
ALGOS = ["ppo", "sac", "td3",
         pytest.param("recurrent_ppo", marks=pytest.mark.skipif(
             not HAVE_CONTRIB, reason="sb3-contrib not installed"))]
OBS = {"ppo": "full", "sac": "full", "td3": "full", "recurrent_ppo": "surface"}


def _small_config(algo: str, tmp: Path) -> Path:
    doc = yaml.safe_load((HYPER / f"{algo}.yml").read_text())
    doc["DrillString-v0"].update(SMALL[algo])
    project = doc["project"]  # the keys only train.py reads (agents.rl.training.load_config)
    project["checkpoint_freq"] = 400
    project["eval"] = dict(project["eval"], scenarios=["critical", "wd_rpm=100,ln_mm=1.5"])
    p = tmp / f"{algo}.yml"
    p.write_text(yaml.safe_dump(doc))
    return p


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """One short training run per algorithm (in-process ``train.main``)."""
    train = _load_script(TRAIN, "sb3_train_script")
    out = {}
    for algo in ("ppo", "sac", "td3") + (("recurrent_ppo",) if HAVE_CONTRIB else ()):
        tmp = tmp_path_factory.mktemp(f"train_{algo}")
        cfg = _small_config(algo, tmp)
        # PPO with SB3's progress bar (tqdm + rich), the others without
        bar = [] if algo == "ppo" else ["--no-progress"]
        rc = train.main(["--algo", algo, "--config", str(cfg), "--timesteps", str(STEPS[algo]),
                         "--seed", "1", "--out", str(tmp / "run"), "--eval-freq", "600",
                         "--n-envs", "2", "--episode-s", "2", *bar])
        assert rc == 0
        out[algo] = tmp / "run"
    return out


@pytest.mark.parametrize("algo", ALGOS)
def test_training_run_saves_model_stats_curve(trained, algo):
    d = trained[algo]
    zp = d / f"{algo}.zip"
    for p in (zp, vecnormalize_path(zp), zp.with_suffix(".json"), d / "best.zip",
              d / "eval.csv", d / "learning_curve.png", d / "config.yml"):
        assert p.is_file(), p
    assert list((d / "checkpoints").glob(f"{algo}_*_steps.zip"))
    meta = json.loads(zp.with_suffix(".json").read_text())
    assert meta["algo"] == algo and meta["obs"] == OBS[algo]
    assert meta["action_set"] == "full"
    assert meta["env_steps"] >= STEPS[algo]
    assert algo_of(zp) == algo
    rows = list(csv.DictReader(open(d / "eval.csv")))
    assert int(rows[0]["env_steps"]) == 0 and int(rows[-1]["env_steps"]) >= STEPS[algo]
    assert len(rows) >= 3
    if importlib.util.find_spec("tensorboard") is not None:
        assert list((d / "tb").rglob("events.out.tfevents.*"))
    for r in rows:
        assert 0.0 <= float(r["mean_si"]) < 5.0
        assert {"si_critical", "si_wd100_ln1.5"} <= set(r)


@pytest.mark.parametrize("algo", ALGOS)
def test_evaluate_script_loads_and_runs(trained, algo):
    zp = trained[algo] / f"{algo}.zip"
    proc = _subprocess(EVALUATE, zp, "--allow-untrusted", zp, "--scenario", "critical",
                       "--scenario", "wd_rpm=100,ln_mm=3", "--episode-s", "1")
    assert proc.returncode == 0, proc.stderr
    assert "pickle" in proc.stdout and "trusted source" in proc.stdout
    assert "si_bha" in proc.stdout and "wd100_ln3" in proc.stdout
    assert "mean SI (BHA) over the held-out scenarios" in proc.stdout


def test_evaluate_held_out_runs_the_preregistered_set(trained):
    from agents.bench import protocol

    proc = _subprocess(EVALUATE, "--allow-untrusted", trained["ppo"] / "ppo.zip",
                       "--scenario", "critical", "--held-out", "--episode-s", "0.5")
    assert proc.returncode == 0, proc.stderr
    for h in protocol.HELD_OUT:
        assert protocol.scenario_name(h) in proc.stdout
    assert "mean SI (BHA) over the held-out scenarios" in proc.stdout
    assert not any(protocol.scenario_name(h) in proc.stdout for h in protocol.HELD_OUT_2)


def test_evaluate_held_out_set_2_runs_the_second_set(trained):
    """``--held-out-set 2`` runs the twelve scenarios of HELD_OUT_2 (and not set 1's)."""
    from agents.bench import protocol

    proc = _subprocess(EVALUATE, "--allow-untrusted", trained["ppo"] / "ppo.zip",
                       "--scenario", "critical", "--held-out-set", "2", "--episode-s", "0.2",
                       timeout=600)
    assert proc.returncode == 0, proc.stderr
    for h in protocol.HELD_OUT_2:
        assert protocol.scenario_name(h) in proc.stdout
    assert not any(protocol.scenario_name(h) in proc.stdout for h in protocol.HELD_OUT)


def test_evaluate_refuses_missing_stats_and_warns_in_help(trained, tmp_path):
    zp = tmp_path / "lonely.zip"
    shutil.copy(trained["ppo"] / "ppo.zip", zp)
    proc = _subprocess(EVALUATE, zp, "--episode-s", "1")
    assert proc.returncode == 2 and "VecNormalize statistics" in proc.stderr
    proc = _subprocess(EVALUATE, "--help")
    assert proc.returncode == 0 and "pickle" in proc.stdout


def _policy_env(episode_s=1.0, obs="full"):
    import gymnasium as gym

    env = gym.make("DrillString-v0", obs=obs, action_set="full", episode_s=episode_s,
                   max_episode_steps=int(round(episode_s / 0.05)))
    env.reset(seed=0)
    return env


@pytest.mark.parametrize("algo", ALGOS)
def test_loaded_policy_is_deterministic(trained, algo):
    from agents.controllers.runner import run_episode

    zp = trained[algo] / f"{algo}.zip"
    env = _policy_env(obs=OBS[algo])
    m = env.observation_space.shape[0]
    p1 = SB3Policy.from_file(zp, env)
    p2 = SB3Policy.from_file(zp, env)
    assert p1.kind == "rl" and p1.name == algo and p1.deterministic
    assert p1.model._n_updates > 0  # the short run did train
    assert p1.recurrent == (algo == "recurrent_ppo")
    obs = np.random.default_rng(0).uniform(-2, 2, (30, m)).astype(np.float32)

    def acts(p):
        p.reset(seed=0)
        return np.stack([p.act(o, {}) for o in obs])

    a1, a2, a3 = acts(p1), acts(p2), acts(p1)
    assert a1.dtype == np.float32 and a1.shape == (30, 4)
    assert np.array_equal(a1, a2) and np.array_equal(a1, a3)
    assert np.all(np.abs(a1) <= 1.0)
    r1 = run_episode(env, p1, seed=3, record=True)
    r2 = run_episode(env, p2, seed=3, record=True)
    assert r1.metrics["si_bha"] == r2.metrics["si_bha"]
    assert np.array_equal(r1.traces["w"], r2.traces["w"])


def test_policy_uses_saved_normalisation(trained):
    zp = trained["ppo"] / "ppo.zip"
    env = _policy_env()
    pol = SB3Policy.from_file(zp, env)
    norm = ObsNormalizer.load(vecnormalize_path(zp))
    assert norm.norm_obs and norm.mean.shape == (18,)
    obs = np.full(18, 0.5, np.float32)
    z = np.clip((obs - norm.mean) / np.sqrt(norm.var + norm.epsilon), -norm.clip_obs,
                norm.clip_obs)
    a_expected, _ = pol.model.predict(z.astype(np.float32), deterministic=True)
    assert np.allclose(pol.act(obs, {}), np.clip(a_expected, -1, 1))
    with pytest.raises(FileNotFoundError):
        SB3Policy.from_file(zp, env, vecnormalize=zp.with_name("missing.pkl"))
    surf = _policy_env(obs="surface")  # 12 entries, the model observes 18
    with pytest.raises(ValueError, match="observes"):
        SB3Policy.from_file(zp, surf)


def test_registry_hook_runs_a_trained_policy(trained, tmp_path, monkeypatch):
    """A trained run copied into a policy folder: discover_policies registers it and
    the benchmark's make_env/make/run_episode path runs it (kind rl)."""
    from agents.controllers import registry
    from agents.controllers.runner import run_episode

    pol_dir = tmp_path / "policies"
    pol_dir.mkdir()
    src = trained["sac"] / "sac.zip"
    for s, dst in ((src, "sac_test_policy.zip"),
                   (vecnormalize_path(src), "sac_test_policy.vecnormalize.pkl"),
                   (src.with_suffix(".json"), "sac_test_policy.json")):
        shutil.copy(s, pol_dir / dst)
    registry.update_manifest(pol_dir, sorted(pol_dir.iterdir()))  # what ship_policy does
    monkeypatch.setenv(registry.TRUST_DIR_ENV, str(pol_dir))  # outside the repository
    try:
        entries = registry.discover_policies(pol_dir)
        assert [e.name for e in entries] == ["sac_test_policy"]
        e = registry.get("sac_test_policy")
        assert e.kind == "rl" and e.target == "agents.rl.sb3:SB3Policy"
        env = registry.make_env(e, episode_s=1.0)
        env.reset(seed=0)
        ctrl = registry.make(e, env)
        assert isinstance(ctrl, SB3Policy) and ctrl.name == "sac_test_policy"
        res = run_episode(env, ctrl, seed=0)
        assert res.steps == 20 and np.isfinite(res.metrics["si_bha"])
    finally:
        registry.REGISTRY.pop("sac_test_policy", None)


def test_training_is_deterministic_given_the_seed(tmp_path):
    """Two PPO runs with the same seed give the same parameters and eval curve, the
    second with every numba thread stepping the rows (the first: one)."""
    import numba

    train = _load_script(TRAIN, "sb3_train_script_det")
    cfg = _small_config("ppo", tmp_path)
    params, curves = [], []
    for k, threads in enumerate((1, numba.config.NUMBA_NUM_THREADS)):
        out = tmp_path / f"run{k}"
        assert train.main(["--algo", "ppo", "--config", str(cfg), "--timesteps", "512",
                           "--seed", "5", "--out", str(out), "--eval-freq", "512",
                           "--n-envs", "2", "--episode-s", "1", "--no-progress",
                           "--numba-threads", str(threads)]) == 0
        assert numba.get_num_threads() == threads
        pol = SB3Policy.from_file(out / "ppo.zip", _policy_env())
        params.append([p.detach().clone() for p in pol.model.policy.parameters()])
        curves.append([r["mean_si"] for r in csv.DictReader(open(out / "eval.csv"))])
    assert all(torch.equal(a, b) for a, b in zip(*params))
    assert curves[0] == curves[1]


def test_train_rejects_bad_config(tmp_path, capsys):
    train = _load_script(TRAIN, "sb3_train_script_bad")
    p = tmp_path / "bad.yml"
    p.write_text(yaml.safe_dump({"DrillString-v0": {"policy": "MlpPolicy",
                                                    "eval": {"scenarios": ["nowhere"]}}}))
    with pytest.raises(SystemExit) as ei:
        train.main(["--algo", "ppo", "--config", str(p)])
    assert ei.value.code == 2
    assert "nowhere" in capsys.readouterr().err
    with pytest.raises(SystemExit) as ei:
        train.main(["--algo", "ppo", "--config", str(_small_config("ppo", tmp_path)),
                    "--numba-threads", "100000"])
    assert ei.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert "--numba-threads must be <= NUMBA_NUM_THREADS" in err


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_configs_parse(algo):
    train = _load_script(TRAIN, f"sb3_train_cfg_{algo}")
    cfg = train.load_config(HYPER / f"{algo}.yml")
    kw = train.env_kwargs(cfg)
    assert kw["start"] == "equilibrium" and set(kw["randomize"]) <= {
        "wd_rpm", "vd_mm_s", "eps_mpa", "sigma_mpa", "kc_mn_m", "ln_mm", "lp_m"}
    scen = train.eval_scenarios(cfg["eval"]["scenarios"])
    assert len(scen) >= 2
    ak = train.algo_kwargs(cfg, algo, 4)
    assert not set(ak) & set(train.META_KEYS)


@pytest.mark.parametrize("path", sorted(HYPER.glob("*.yml")), ids=lambda p: p.stem)
def test_every_config_parses_and_its_residual_base_exists(path):
    from agents.rl.residual import residual_spec
    from agents.rl.training import META_KEYS, algo_kwargs, env_kwargs, eval_scenarios, load_config

    cfg = load_config(path)
    kw = env_kwargs(cfg)
    assert kw.get("obs", "full") in ("full", "surface")
    assert len(eval_scenarios(cfg["eval"]["scenarios"])) >= 2
    assert not set(algo_kwargs(cfg, "ppo", 4)) & set(META_KEYS)
    res = residual_spec(cfg.get("residual"))
    if "residual" in path.stem:
        from agents.controllers import registry

        e = registry.get(res["base"])  # a registered classical, a rig's (not an oracle's
        assert e.kind == "classical" and 0 < res["scale"] <= 1  # per-scenario search)
        assert not e.oracle or {"k_pct", "c_pct"} <= set(res["base_kw"].get("absorber_kw", {}))
        assert kw["start"] == "steady"
        if kw.get("sensing") == "field":
            assert "field" in registry.load_class(e).obs_modes
    else:
        assert res is None


def test_benchmark_held_out_lies_in_the_rock_box_and_is_refused_for_selection():
    """protocol.HELD_OUT: the rock config's box holds every point (so they test
    interpolation over the trained envelope) and no eval block may select on them."""
    from agents.bench import protocol
    from agents.rl.training import env_kwargs, eval_scenarios, load_config

    box = env_kwargs(load_config(HYPER / "ppo_residual_rock.yml"))["randomize"]
    assert len(protocol.HELD_OUT) == 4
    for h in protocol.HELD_OUT:
        assert set(h) == set(box)
        assert all(box[k][0] < v < box[k][1] for k, v in h.items())
        spec = ",".join(f"{k}={v:g}" for k, v in h.items())
        with pytest.raises(ValueError, match="held-out"):
            eval_scenarios(["critical", spec])
    for path in sorted(HYPER.glob("*.yml")):  # every shipped config selects elsewhere
        names = [n for n, _ in eval_scenarios(load_config(path)["eval"]["scenarios"])]
        assert not set(names) & {protocol.scenario_name(h) for h in protocol.HELD_OUT}


def test_reward_floor_clips_training_rewards_but_not_the_monitor():
    from stable_baselines3.common.vec_env import VecMonitor

    from agents.rl.residual import training_vec_env
    from agents.rl.training import RewardFloor, resolve_config, reward_floor

    assert reward_floor(None) is None and reward_floor("-4") == -4.0
    for bad in (0, 1.0, float("nan"), -math.inf, "x"):
        with pytest.raises(ValueError, match="reward_floor"):
            reward_floor(bad)
    with pytest.raises(ValueError, match="reward_floor"):
        resolve_config({"policy": "MlpPolicy", "reward_floor": 2.0})
    kw = {"episode_s": 1.0, "start": "steady", "wd_rpm": 60.0, "vd_mm_s": 9.0}
    raw, floored = (VecMonitor(training_vec_env(2, kw)) for _ in range(2))
    floored = RewardFloor(floored, -0.05)
    raw.seed(3), floored.seed(3)
    raw.reset(), floored.reset()
    act = np.zeros((2, 4), dtype=np.float32)
    seen = []
    for _ in range(20):
        _, r, _, info = raw.step(act)
        _, rf, _, info_f = floored.step(act)
        np.testing.assert_array_equal(rf, np.maximum(r, -0.05))
        seen.append(r.min())
        for a, b in zip(info, info_f):  # the monitor logs the env's own return
            if "episode" in a:
                assert a["episode"]["r"] == b["episode"]["r"]
    assert min(seen) < -0.05  # the floor was active in this run


def test_ship_policy_copies_best_with_its_provenance(trained, tmp_path, capsys, monkeypatch):
    """scripts/ship_policy.py: best.* of a run into a policy folder, the sidecar names
    the exact train.py command, config and seed, and the registry runs it."""
    from agents.controllers import registry
    from agents.controllers.runner import run_episode

    ship = _load_script(ROOT / "scripts" / "ship_policy.py", "ship_policy_script")
    run, dest = trained["ppo"], tmp_path / "policies"
    assert ship.main([str(run), "ppo_ship_test", "--dest", str(dest),
                      "--description", "a test policy"]) == 0
    assert (dest / "ppo_ship_test.zip").read_bytes() == (run / "best.zip").read_bytes()
    meta = json.loads((dest / "ppo_ship_test.json").read_text())
    best = json.loads((run / "best.json").read_text())
    assert meta["description"] == "a test policy" and meta["seed"] == 1
    assert meta["env_steps"] == best["env_steps"] and meta["config"].endswith("ppo.yml")
    assert meta["command"].startswith("python scripts/train.py --algo ppo --config ")
    assert meta["train_wall_s"] >= 0 and meta["env_steps_per_s"] >= 0
    listed, _ = registry.read_manifest(dest)  # the hashes that make the benchmark trust it
    assert sorted(listed) == [f"ppo_ship_test.{x}" for x in ("json", "vecnormalize.pkl", "zip")]
    assert all(h == registry.sha256_file(dest / n) for n, h in listed.items())
    for argv, msg in (([str(run), "ppo_ship_test", "--dest", str(dest)], "--force"),
                      ([str(run), "not-a-name", "--dest", str(dest)], "identifier"),
                      ([str(tmp_path), "x", "--dest", str(dest)], "missing")):
        with pytest.raises(SystemExit) as exc:
            ship.main(argv)
        assert exc.value.code == 2 and msg in capsys.readouterr().err
    monkeypatch.setenv(registry.TRUST_DIR_ENV, str(dest))  # outside the repository
    try:
        [e] = registry.discover_policies(dest)
        env = registry.make_env(e, episode_s=1.0)
        env.reset(seed=0)
        res = run_episode(env, registry.make(e, env), seed=0)
        assert res.steps == 20 and np.isfinite(res.metrics["si_bha"])
    finally:
        registry.REGISTRY.pop("ppo_ship_test", None)


def test_training_seeds_draw_independent_row_streams():
    """SB3's ``seed(s)`` seeds row i with s + i: training seeds 0 and 1 would share
    n - 1 rows' randomised scenarios.  The training rows' seeds
    (``training_row_seeds``) share none, and train() uses them (its sidecar records
    them)."""
    from agents.rl.training import training_row_seeds

    box = {"randomize": {"wd_rpm": (80.0, 160.0), "vd_mm_s": (4.0, 9.0)}}

    def first_scenarios(seed, independent):
        v = DrillVecEnv(4, start="equilibrium", settle_s=0.0, **box)
        v.seed(seed)  # what SB3's model constructor does
        if independent:
            v.seed_rows(training_row_seeds(seed, 4))
        v.reset()
        vals = [tuple(sorted(ep.values.items())) for ep in v.venv.core.episodes]
        v.close()
        return vals

    sb3_0, sb3_1 = first_scenarios(0, False), first_scenarios(1, False)
    assert sb3_0[1:] == sb3_1[:-1]  # the overlap this removes
    ind_0, ind_1 = first_scenarios(0, True), first_scenarios(1, True)
    assert not set(ind_0) & set(ind_1)
    assert ind_0 == first_scenarios(0, True)  # deterministic
    assert training_row_seeds(3, 8) == training_row_seeds(3, 8)
    assert len(set(training_row_seeds(0, 64) + training_row_seeds(1, 64))) == 128
    with pytest.raises(ValueError, match="seed"):
        training_row_seeds(-1, 2)
    with pytest.raises(ValueError, match="seed_rows"):
        DrillVecEnv(2, **VKW).seed_rows([1])


def test_training_sidecar_records_the_row_seeds(trained):
    from agents.rl.training import training_row_seeds

    meta = json.loads((trained["ppo"] / "ppo.json").read_text())
    assert meta["seed"] == 1 and meta["row_seeds"] == training_row_seeds(1, 2)


def test_an_interrupted_training_keeps_its_eval_rows(tmp_path):
    """``train.py`` writes ``eval.csv`` as the evaluations come: interrupted (Ctrl-C) after
    the first evaluation (the untrained policy's, at the start), the file holds its row."""
    from interrupt_util import interrupt_after_first_row

    cfg = _small_config("ppo", tmp_path)
    out = tmp_path / "run"
    rc, so, se = interrupt_after_first_row(
        "train.py", ["--algo", "ppo", "--config", cfg, "--timesteps", "200000", "--seed", "1",
                     "--out", out, "--eval-freq", "100000", "--n-envs", "2",
                     "--episode-s", "1", "--no-progress"], out / "eval.csv")
    rows = list(csv.DictReader((out / "eval.csv").open()))
    assert rows and int(rows[0]["env_steps"]) == 0, (so[-500:], se[-500:])
    assert math.isfinite(float(rows[0]["mean_si"]))
    assert rc == 130, se[-500:]  # interrupted, not finished
