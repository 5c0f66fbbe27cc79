#!/usr/bin/env python3
"""Ship a training run's best policy into ``agents/policies`` (or ``--dest``).

Copies ``RUN/best.zip`` and ``RUN/best.vecnormalize.pkl`` to ``DEST/NAME.zip`` and
``DEST/NAME.vecnormalize.pkl`` and writes the registry sidecar ``DEST/NAME.json``: the
run's ``best.json`` (observation mode, action set, loader, residual base, eval SI and
env steps of the best checkpoint) plus where it came from -- the config file, the seed,
the exact ``scripts/train.py`` command (the first line of ``RUN/config.yml``), the
training wall time and env-steps/s up to the best checkpoint (``RUN/eval.csv``).  The
benchmark then discovers the policy as ``NAME`` (``kind = rl``).

The files are copied, never unpickled: shipping a policy does not load it.

Example::

    python scripts/ship_policy.py runs/ppo_residual_rock_floor_2m ppo_residual_rock \\
        --description "Residual PPO over the whole box, full observations"

Exit status 2 on a bad argument (a run without ``best.*``, an existing policy without
``--force``, a name that is not an identifier).
"""

from __future__ import annotations

import argparse
import csv
import json
import shlex
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.registry import POLICY_DIR  # noqa: E402

FILES = ("best.zip", "best.vecnormalize.pkl", "best.json", "config.yml", "eval.csv")


def provenance(run: Path, best: dict) -> dict:
    """Where ``run``'s best checkpoint came from: ``command``, ``config``, ``seed``,
    ``train_wall_s`` and ``env_steps_per_s`` (training only, up to the best checkpoint)."""
    line = (run / "config.yml").read_text().splitlines()[0]
    argv = shlex.split(line.lstrip("# "))
    opt = {k: v for k, v in zip(argv, argv[1:]) if k.startswith("--")}
    rows = list(csv.DictReader((run / "eval.csv").open()))
    at = [r for r in rows if int(r["env_steps"]) == int(best["env_steps"])]
    if not at:
        raise ValueError(f"{run}/eval.csv has no row at the best checkpoint "
                         f"({best['env_steps']} env steps)")
    train_wall = float(at[0]["train_wall_s"])
    return {"config": opt.get("--config"), "seed": int(opt.get("--seed", 0)),
            "command": shlex.join(argv) + "; best.* of that run",
            "train_wall_s": round(train_wall, 1),
            "env_steps_per_s": round(int(best["env_steps"]) / max(train_wall, 1e-9), 1)}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="ship_policy.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, metavar="RUN", help="a scripts/train.py output folder")
    ap.add_argument("name", metavar="NAME", help="the policy's registry name")
    ap.add_argument("--description", default=None, help="one line for the registry")
    ap.add_argument("--dest", type=Path, default=POLICY_DIR, metavar="DIR",
                    help=f"destination folder (default {POLICY_DIR.relative_to(ROOT)})")
    ap.add_argument("--force", action="store_true", help="replace an existing NAME")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    if not a.name.isidentifier():
        ap.error(f"NAME must be an identifier, got {a.name!r}")
    missing = [f for f in FILES if not (a.run / f).is_file()]
    if missing:
        ap.error(f"{a.run}: missing {', '.join(missing)} (not a finished train.py run?)")
    if (a.dest / f"{a.name}.zip").exists() and not a.force:
        ap.error(f"{a.dest / a.name}.zip exists (use --force to replace it)")
    best = json.loads((a.run / "best.json").read_text())
    try:
        meta = dict(best, **provenance(a.run, best))
    except (ValueError, KeyError, IndexError) as exc:
        ap.error(str(exc))
    if a.description:
        meta["description"] = a.description
    a.dest.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(a.run / "best.zip", a.dest / f"{a.name}.zip")
    shutil.copyfile(a.run / "best.vecnormalize.pkl", a.dest / f"{a.name}.vecnormalize.pkl")
    (a.dest / f"{a.name}.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"shipped {a.run}/best.* as {a.dest / a.name}.{{zip,vecnormalize.pkl,json}}: "
          f"eval mean SI {meta['eval_mean_si']:.4f} at {meta['env_steps']} env steps, "
          f"{meta['train_wall_s']:.0f} s of training ({meta['env_steps_per_s']:.0f} env "
          "steps/s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
