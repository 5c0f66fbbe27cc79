"""Run a script in a subprocess and press Ctrl-C once its CSV output holds a row: what an
interrupted long run keeps (the tests of ``evaluate --csv`` and ``train.py``'s eval.csv)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

from subproc_util import ROOT, script_env


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def interrupt_after_first_row(script: str, args, csv_path: Path, timeout: float = 900.0):
    """Run ``python scripts/<script> *args`` from the repository root, send SIGINT as soon
    as ``csv_path`` holds a header and one row (or let it finish), and return
    ``(returncode, stdout, stderr)``.

    ``timeout`` bounds the wait for the first row; it is generous because a loaded
    machine (CI beside a training) takes minutes to import torch and compile the kernels
    before the first row.  Past it the run is interrupted anyway, so the caller's checks
    on the CSV fail with the run's output instead of a hang."""
    env = script_env()
    # SIGINT back to its default in the child: a shell's background job (``nohup ... &``,
    # a CI runner) ignores it, the ignore is inherited, and Python then never raises
    # KeyboardInterrupt -- the Ctrl-C under test would be lost
    p = subprocess.Popen([sys.executable, str(ROOT / "scripts" / script), *map(str, args)],
                         cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True, preexec_fn=_default_sigint)
    try:
        deadline = time.time() + timeout
        while time.time() < deadline and p.poll() is None:
            if csv_path.is_file() and len(csv_path.read_text().splitlines()) >= 2:
                p.send_signal(signal.SIGINT)
                break
            time.sleep(0.05)
        else:
            if p.poll() is None:  # no row in time: interrupt, and let the checks fail
                p.send_signal(signal.SIGINT)
        so, se = p.communicate(timeout=300)
    finally:
        if p.poll() is None:
            p.kill()
    return p.returncode, so, se
