"""Speed of this checkout against another commit, measured in one run.

A shared 2-core machine changes speed by up to 2x from one minute to the next, so two
figures measured an hour apart are not a ratio.  This script exports ``--ref``'s
``drill_env`` (``git archive``) into a temporary folder and runs the same workloads on
both trees in alternation, each round in a fresh process per tree (the order swapped
every round), after a warm-up that excludes numba's compilation:

* ``paper 100/100`` and ``soft 0.4/50`` -- the simulator on the paper's 150 s scenario
  from the hanging start, sampled at 100 Hz (the cases of ``bench_sim.py``);
* ``env random`` -- one ``DrillString-v0`` with uniform random actions (seeded), 400
  steps from a steady start;
* ``env held`` -- the same with the action held at the smooth operating point of
  ``bench_env.py`` (its ``HELD_OPTS``, ``HELD_INPUTS``: K 0.4 %, C 100 %);
* ``vector N=64 random`` -- the native vector env, 20 steps of 64 rigs.

It prints each side's best time over the rounds, the ratio of the bests and the median
of the per-round ratios, and each workload's integrator attempts (accepted + rejected)
on both trees: equal attempts say that the trajectories took the same steps (a change
meant to be bit for bit must leave them equal).

    python scripts/bench_compare.py --ref 1eaeef5          # a commit, a tag, a branch
    python scripts/bench_compare.py                         # the working tree against HEAD
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tarfile
import tempfile
from pathlib import Path

from agents.cli import common as _cli

ROOT = Path(__file__).resolve().parents[2]
ROUNDS_MAX = 50

#: the workloads, run in the child process (only the API both trees share)
WORKLOAD = r'''
import json, sys, time
import numpy as np
import gymnasium as gym
import drill_env
from drill_env import Scenario, Simulator

out = {"drill_env": drill_env.__file__}
def sim_case(k, c):
    sc = Scenario.paper(kmr_pct=k, cmr_pct=c)
    warm = Simulator(sc); warm.reset_hanging(); warm.run(0.2, sample_dt=0.01)
    s = Simulator(sc); s.reset_hanging()
    t0 = time.perf_counter(); s.run(150.0, sample_dt=0.01); wall = time.perf_counter() - t0
    return wall, float(sum(s.steps))
def kernel_attempts(env):
    u = env.unwrapped
    b = u.core.batch if hasattr(u, "core") else env.core.batch
    return float(b.HST[:, 1].sum() + b.HST[:, 2].sum())
def env_case(actions, **kw):
    env = gym.make("DrillString-v0", **kw)
    env.reset(seed=0)
    for a in actions[:10]:
        env.step(a)
    env.reset(seed=1)
    k0, k = kernel_attempts(env), 0.0
    t0 = time.perf_counter()
    for a in actions:
        _, _, te, tr, _ = env.step(a)
        if te or tr:  # the counters restart with the episode
            k += kernel_attempts(env) - k0
            env.reset()
            k0 = kernel_attempts(env)
    wall = time.perf_counter() - t0
    return wall, k + kernel_attempts(env) - k0
out["paper 100/100"] = sim_case(100.0, 100.0)
out["soft 0.4/50"] = sim_case(0.4, 50.0)
rng = np.random.default_rng(0)
shape = gym.make("DrillString-v0").action_space.shape
out["env random"] = env_case(rng.uniform(-1, 1, (400,) + shape).astype(np.float32))
held_opts, held_inputs = json.loads(sys.argv[1])  # bench_env's smooth operating point
a = gym.make("DrillString-v0", **held_opts).unwrapped.physical_to_action(**held_inputs)
out["env held"] = env_case(np.tile(a, (400, 1)).astype(np.float32), **held_opts)
envs = gym.make_vec("DrillString-v0", num_envs=64, vectorization_mode="vector_entry_point")
acts = rng.uniform(-1, 1, (30, 64) + shape).astype(np.float32)
envs.reset(seed=0)
for x in acts[:10]:
    envs.step(x)
envs.reset(seed=1)
k0 = kernel_attempts(envs)  # (rows that restart an episode restart their counters)
t0 = time.perf_counter()
for x in acts[10:]:
    envs.step(x)
out["vector N=64 random"] = (time.perf_counter() - t0, kernel_attempts(envs) - k0)
print("RESULT " + json.dumps(out))
'''
#: workload -> (what the time is per, its count): the figure printed is a rate
RATES = {"paper 100/100": ("x real time", 150.0), "soft 0.4/50": ("x real time", 150.0),
         "env random": ("env steps/s", 400.0), "env held": ("env steps/s", 400.0),
         "vector N=64 random": ("env steps/s", 20.0 * 64)}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.RawDescriptionHelpFormatter,
                                 description=__doc__.splitlines()[0],
                                 epilog="\n".join(__doc__.splitlines()[2:]))
    ap.add_argument("--ref", default="HEAD",
                    help="the commit to compare against (anything `git rev-parse` takes; "
                         "default HEAD: the working tree against its last commit)")
    ap.add_argument("--rounds", type=int, default=5,
                    help=f"rounds per tree, in [1, {ROUNDS_MAX}] (default 5)")
    ap.add_argument("--json", type=Path, default=None,
                    help="also write the figures to this JSON file (default: none)")
    return ap


def _git(*args) -> str:
    try:
        return subprocess.run(["git", "-C", str(ROOT), *args], check=True, text=True,
                              capture_output=True).stdout.strip()
    except FileNotFoundError:
        raise ValueError("git is not installed: bench_compare needs a git checkout") from None
    except subprocess.CalledProcessError as exc:
        msg = (exc.stderr or "").strip().splitlines()
        raise ValueError(f"git {' '.join(args)}: {msg[-1] if msg else 'failed'}") from None


def export(ref: str, dest: Path) -> str:
    """``ref``'s ``drill_env`` into ``dest``; returns the full commit hash."""
    try:
        commit = _git("rev-parse", "--verify", "--quiet", f"{ref}^{{commit}}") if ref else ""
    except ValueError:
        commit = ""
    if not commit:
        raise ValueError(f"--ref {ref!r} is not a commit of {ROOT}")
    tar = dest / "ref.tar"
    _git("archive", "--format=tar", "-o", str(tar), commit, "drill_env")
    with tarfile.open(tar) as t:
        t.extractall(dest, filter="data")
    tar.unlink()
    return commit


def child_env(tree: Path, cache: Path) -> dict:
    """The environment of a workload process: ``tree`` first on the import path (ahead
    of an editable install of this checkout), its own steady-start cache, one thread."""
    return dict(os.environ, PYTHONPATH=str(tree), DRILL_ENV_CACHE=str(cache),
                OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")


def run_side(tree: Path, cache: Path) -> dict:
    """One round of the workloads on the ``drill_env`` in ``tree``, in a new process
    (started in ``cache``, so that the current folder adds no ``drill_env``)."""
    from agents.cli.bench_env import HELD_INPUTS, HELD_OPTS

    held = json.dumps([HELD_OPTS, HELD_INPUTS])
    proc = subprocess.run([sys.executable, "-c", WORKLOAD, held], cwd=str(cache),
                          env=child_env(tree, cache), text=True, capture_output=True)
    lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    if proc.returncode != 0 or not lines:
        tail = (proc.stderr or proc.stdout).strip().splitlines()[-5:]
        raise RuntimeError(f"the workload failed on {tree}:\n" + "\n".join(tail))
    out = json.loads(lines[-1][len("RESULT "):])
    where = Path(out.pop("drill_env")).resolve()
    if tree.resolve() not in where.parents:
        raise RuntimeError(f"the workload imported {where}, not the tree {tree}")
    return out


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    a.rounds = _cli.check_count(ap, "--rounds", a.rounds, 1, ROUNDS_MAX)
    _cli.check_outputs(ap, ("--json", a.json, "file"))
    with tempfile.TemporaryDirectory(prefix="bench_compare_") as tmp:
        tmp = Path(tmp)
        (tmp / "ref").mkdir()
        (tmp / "cache").mkdir()
        commit = export(a.ref, tmp / "ref")
        sides = {"ref": tmp / "ref", "this": ROOT}
        runs = {"ref": [], "this": []}
        print(f"ref {a.ref} = {commit[:12]}  vs  this checkout ({ROOT}); {a.rounds} round(s), "
              "alternating", flush=True)
        for r in range(a.rounds):
            order = ("ref", "this") if r % 2 == 0 else ("this", "ref")
            for side in order:
                runs[side].append(run_side(sides[side], tmp / "cache"))
            print(f"  round {r + 1}/{a.rounds} done", flush=True)
    rows = {}
    for name, (unit, count) in RATES.items():
        t_ref = [x[name][0] for x in runs["ref"]]
        t_new = [x[name][0] for x in runs["this"]]
        rows[name] = {
            "unit": unit, "ref_best": count / min(t_ref), "this_best": count / min(t_new),
            "ratio_best": min(t_ref) / min(t_new),
            "ratio_median": statistics.median(o / n for o, n in zip(t_ref, t_new)),
            "attempts_ref": runs["ref"][0][name][1], "attempts_this": runs["this"][0][name][1]}
    print(f"\n{'workload':<20} {'unit':<12} {'ref':>9} {'this':>9} {'ratio':>6} "
          f"{'median':>6}  integrator attempts (ref / this)")
    for name, w in rows.items():
        same = "same" if w["attempts_ref"] == w["attempts_this"] else "DIFFER"
        print(f"{name:<20} {w['unit']:<12} {w['ref_best']:9,.0f} {w['this_best']:9,.0f} "
              f"{w['ratio_best']:6.2f} {w['ratio_median']:6.2f}  {w['attempts_ref']:,.0f} / "
              f"{w['attempts_this']:,.0f} ({same})")
    if a.json:
        _cli.write_text("--json", a.json, json.dumps(
            {"ref": a.ref, "commit": commit, "rounds": a.rounds, "workloads": rows}, indent=1))
    return 0


def entry() -> int:
    """The command line (``drill-env-bench-compare``, ``python scripts/bench_compare.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
