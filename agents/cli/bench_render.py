"""Frames per second of ``render_mode="rgb_array"`` (numbers printed, not a test).

For each env id: reset, then ``--frames`` times one step and one ``render()``; only
the ``render()`` calls are timed and the first frame (figure construction) is left
out.  Then, if moviepy is importable, the wall time of a 40-step
:class:`gymnasium.wrappers.RecordVideo` run (steps + frames + encoding) of
``DrillString-v0``.

    NUMBA_NUM_THREADS=1 python scripts/bench_render.py
    python scripts/bench_render.py --ids DrillString-v0 DrillString-Absorber-v0 --frames 60

Ids that do not render (none today: every id renders)
are reported and skipped.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
import warnings

import numpy as np

from agents.cli import common as _cli


def bench_id(env_id: str, frames: int, seed: int = 0) -> dict | None:
    import gymnasium as gym

    import drill_env  # noqa: F401  (registers the ids)

    spec = gym.spec(env_id)
    modes = gym.make(env_id).metadata.get("render_modes", []) if spec else []
    if "rgb_array" not in modes:
        print(f"{env_id:28s} does not render (render_modes={modes}); skipped")
        return None
    env = gym.make(env_id, render_mode="rgb_array")
    env.reset(seed=seed)
    env.action_space.seed(seed)
    t0 = time.perf_counter()
    first = env.render()
    t_first = time.perf_counter() - t0
    times = []
    for _ in range(frames):
        env.step(env.action_space.sample())
        t0 = time.perf_counter()
        frame = env.render()
        times.append(time.perf_counter() - t0)
        assert frame.shape == first.shape and frame.dtype == np.uint8
    env.close()
    med = statistics.median(times)
    fps = len(times) / sum(times)
    print(f"{env_id:28s} {frame.shape[1]}x{frame.shape[0]}  first {t_first * 1e3:6.0f} ms  "
          f"then {fps:6.1f} frames/s (mean), median {med * 1e3:5.1f} ms/frame, "
          f"worst {max(times) * 1e3:5.1f} ms  over {len(times)} frames")
    return {"id": env_id, "fps": fps, "median_s": med, "first_s": t_first}


def bench_record_video(steps: int = 40, seed: int = 0) -> float | None:
    try:
        import moviepy  # noqa: F401
    except ImportError:
        print(f"RecordVideo: moviepy is not installed (pip install moviepy); "
              f"{steps}-step RecordVideo run not timed")
        return None
    import gymnasium as gym
    from gymnasium.wrappers import RecordVideo

    import drill_env  # noqa: F401

    folder = tempfile.mkdtemp(prefix="bench_render_")
    try:
        t0 = time.perf_counter()
        env = gym.make("DrillString-v0", render_mode="rgb_array")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            env = RecordVideo(env, folder, episode_trigger=lambda e: True,
                              disable_logger=True)
            env.reset(seed=seed)
            env.action_space.seed(seed)
            for _ in range(steps):
                env.step(env.action_space.sample())
            env.close()
        dt = time.perf_counter() - t0
        files = [f for f in os.listdir(folder) if f.endswith(".mp4")]
        print(f"RecordVideo DrillString-v0: {steps} steps in {dt:.1f} s wall "
              f"(env steps + frames + mp4 encoding; files: {files})")
        return dt
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(formatter_class=_cli.HelpFormatter,
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--ids", nargs="+", metavar="ID",
                    default=["DrillString-v0", "DrillString-Absorber-v0", "DrillString-RGD-v0"],
                    help="env ids to time")
    ap.add_argument("--frames", type=int, default=40, help="timed frames per id")
    ap.add_argument("--video-steps", type=int, default=40, metavar="N",
                    help="env steps of the timed RecordVideo run of DrillString-v0")
    ap.add_argument("--no-video", action="store_true",
                    help="skip the RecordVideo run (it needs moviepy)")
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    print(f"NUMBA_NUM_THREADS={os.environ.get('NUMBA_NUM_THREADS', '(unset)')}  "
          f"load average {os.getloadavg()[0]:.1f}")
    for env_id in args.ids:
        bench_id(env_id, args.frames)
    if not args.no_video:
        bench_record_video(args.video_steps)
    return 0


def entry() -> int:
    """The command line (``drill-env-bench-render``, ``python scripts/bench_render.py``): its exit status."""
    return _cli.run(main)


if __name__ == "__main__":
    sys.exit(entry())
