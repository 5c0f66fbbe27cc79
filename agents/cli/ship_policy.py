#!/usr/bin/env python3
"""Ship a training run's best policy into ``agents/policies`` (or ``--dest``).

Copies ``RUN/best.zip`` and ``RUN/best.vecnormalize.pkl`` to ``DEST/NAME.zip`` and
``DEST/NAME.vecnormalize.pkl`` and writes the registry sidecar ``DEST/NAME.json``: the
run's ``best.json`` (observation mode, action set, loader, residual base, eval SI and
env steps of the best checkpoint) plus where it came from -- the config file, the seed,
the exact ``scripts/train.py`` command (the first line of ``RUN/config.yml``), the
training wall time and env-steps/s up to the best checkpoint (``RUN/eval.csv``).  Then
it records the SHA-256 of the three files in ``DEST/MANIFEST``
(:func:`agents.controllers.registry.update_manifest`; the format is in :mod:`agents.controllers.registry`), which
is what makes the benchmark trust them: it discovers the policy as ``NAME`` (``kind =
rl``) only while the files match the manifest.  Commit the files with the manifest.

``--rehash NAME`` (repeatable, no RUN) records the hashes of policies already in DEST
(e.g. after editing a sidecar by hand): it blesses the files as they are, so review them
first.  The manifest lines of the two shipped policies were written with
``python scripts/ship_policy.py --rehash ppo_residual_rock --rehash
recurrent_ppo_residual_rock``.

The files are copied and hashed, never unpickled: shipping a policy does not load it.

Example::

    python scripts/ship_policy.py runs/ppo_residual_rock_floor_2m ppo_residual_rock \\
        --description "Residual PPO over the whole box, full observations"

Exit status 2 with a one-line message on a bad argument (a run without ``best.*``, an
existing policy without ``--force``, a name that is not an identifier, a file missing
for ``--rehash``).
"""

from __future__ import annotations

import argparse
import os
import csv
import json
import shlex
import shutil
import sys
from pathlib import Path

from agents.cli import common as _cli
from agents.controllers.registry import POLICY_DIR, policy_dir, update_manifest

ROOT = Path(__file__).resolve().parents[2]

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
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 prog="ship_policy.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("run", type=Path, nargs="?", metavar="RUN",
                    help="a scripts/train.py output folder (no default: required unless --rehash)")
    ap.add_argument("name", nargs="?", metavar="NAME",
                    help="the policy's registry name (no default: required unless --rehash)")
    ap.add_argument("--description", default=None, help="one line for the registry (default: none)")
    ap.add_argument("--dest", type=Path, default=None, metavar="DIR",
                    help=f"destination folder (default {POLICY_DIR.relative_to(ROOT)}, or "
                         "$DRILL_ENV_POLICY_DIR)")
    ap.add_argument("--force", action="store_true", help="replace an existing NAME")
    ap.add_argument("--rehash", action="append", default=[], metavar="NAME",
                    help="no RUN: record in DEST/MANIFEST the SHA-256 of the files of the "
                         "policy NAME already in DEST (repeatable; review them first; "
                         "default: none)")
    return ap


def _fail(msg: str):
    """A user error: one line on stderr, exit status 2."""
    print(f"ship_policy.py: error: {msg}", file=sys.stderr)
    raise SystemExit(2)


def policy_files(dest: Path, name: str) -> list[Path]:
    """The files of the shipped policy ``name`` in ``dest`` that the manifest lists:
    the zip, its statistics and its sidecar (those that exist; the zip must)."""
    files = [dest / f"{name}.zip", dest / f"{name}.vecnormalize.pkl", dest / f"{name}.json"]
    if not files[0].is_file():
        _fail(f"no policy {files[0]}")
    return [f for f in files if f.is_file()]


def record(dest: Path, name: str) -> None:
    manifest = update_manifest(dest, policy_files(dest, name))
    print(f"recorded the SHA-256 of {name}.{{zip,vecnormalize.pkl,json}} in {manifest}")


def main(argv=None) -> int:
    ap = build_parser()
    a = ap.parse_args(argv)
    dest = a.dest if a.dest is not None else policy_dir()
    if a.rehash:
        if a.run is not None or a.description or a.force:
            _fail("--rehash takes only NAMEs (and --dest), no RUN")
        for name in a.rehash:
            if not name.isidentifier():
                _fail(f"NAME must be an identifier, got {name!r}")
            policy_files(dest, name)
        for name in a.rehash:
            record(dest, name)
        return 0
    if a.run is None or a.name is None:
        _fail("give RUN and NAME (or --rehash NAME)")
    if not a.name.isidentifier():
        _fail(f"NAME must be an identifier, got {a.name!r}")
    missing = [f for f in FILES if not (a.run / f).is_file()]
    if missing:
        _fail(f"{a.run}: missing {', '.join(missing)} (not a finished train.py run?)")
    _cli.check_outputs(ap, ("--dest", dest, "dir"))
    if (dest / f"{a.name}.zip").exists() and not a.force:
        _fail(f"{dest / a.name}.zip exists (use --force to replace it)")
    try:
        best = json.loads((a.run / "best.json").read_text())
        meta = dict(best, **provenance(a.run, best))
    except (ValueError, KeyError, IndexError, TypeError) as exc:
        _fail(f"{a.run}: {exc}")
    if a.description:
        meta["description"] = a.description
    with _cli.writing("--dest", dest):
        dest.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(a.run / "best.zip", dest / f"{a.name}.zip")
        shutil.copyfile(a.run / "best.vecnormalize.pkl", dest / f"{a.name}.vecnormalize.pkl")
        (dest / f"{a.name}.json").write_text(json.dumps(meta, indent=2) + "\n")
    print(f"shipped {a.run}/best.* as {dest / a.name}.{{zip,vecnormalize.pkl,json}}: "
          f"eval mean SI {meta['eval_mean_si']:.4f} at {meta['env_steps']} env steps, "
          f"{meta['train_wall_s']:.0f} s of training ({meta['env_steps_per_s']:.0f} env "
          "steps/s)")
    record(dest, a.name)
    return 0


def entry() -> int:
    """The command line (``drill-env-ship-policy``, ``python scripts/ship_policy.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
