"""Run a script in a subprocess and press Ctrl-C once its CSV output holds a row: what an
interrupted long run keeps (the tests of ``evaluate --csv`` and ``train.py``'s eval.csv)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def interrupt_after_first_row(script: str, args, csv_path: Path, timeout: float = 300.0):
    """Run ``python scripts/<script> *args`` from the repository root, send SIGINT as soon
    as ``csv_path`` holds a header and one row (or let it finish), and return
    ``(returncode, stdout, stderr)``."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    p = subprocess.Popen([sys.executable, str(ROOT / "scripts" / script), *map(str, args)],
                         cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    try:
        deadline = time.time() + timeout
        while time.time() < deadline and p.poll() is None:
            if csv_path.is_file() and len(csv_path.read_text().splitlines()) >= 2:
                p.send_signal(signal.SIGINT)
                break
            time.sleep(0.05)
        so, se = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    return p.returncode, so, se
