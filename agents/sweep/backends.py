"""Where a sweep's points run (see :mod:`agents.sweep`, "Backends"):
:class:`LocalBackend`, a process pool whose workers die with the sweep's process, and
:class:`RayBackend`, one Ray task per point; their command-line options; and the signal
handling that stops a sweep cleanly.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time
from typing import Iterator

from agents.sweep.kinds import SweepError, _run_task

RAY_HINT = "the ray backend needs Ray: pip install -e .[ray]"
#: one BLAS/OpenMP thread per point: the pool or the cluster already uses every core
THREAD_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
MAX_WORKERS = 256  #: local worker processes of one sweep


# -- backends ------------------------------------------------------------------------------
class LocalBackend:
    """A process pool (``spawn``) of ``workers`` processes; ``workers=1`` runs the
    points in this process.

    Parameters
    ----------
    workers : int, optional
        Default ``os.cpu_count()``.
    """

    name = "local"

    def __init__(self, workers: int | None = None):
        self.workers = int(workers or os.cpu_count() or 1)
        if self.workers < 1:
            raise SweepError(f"workers must be >= 1, got {self.workers}")
        self._pool = None

    def start(self) -> None:
        if self.workers > 1 and self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            for var, val in THREAD_ENV.items():  # inherited by the spawned workers
                os.environ.setdefault(var, val)
            self._pool = ProcessPoolExecutor(self.workers,
                                             mp_context=mp.get_context("spawn"),
                                             initializer=_worker_init,
                                             initargs=(os.getpid(),))

    def imap(self, tasks: list[tuple]) -> Iterator[tuple]:
        """The results of ``tasks`` (see :func:`_run_task`) as they finish."""
        self.start()
        if self._pool is None:
            yield from map(_run_task, tasks)
            return
        from concurrent.futures import as_completed
        from concurrent.futures.process import BrokenProcessPool

        futures = [self._pool.submit(_run_task, t) for t in tasks]
        try:
            for fut in as_completed(futures):
                try:
                    yield fut.result()
                except BrokenProcessPool:
                    raise SweepError("a worker process died (out of memory? killed?); the "
                                     "finished points are in the table: run the sweep "
                                     "again to resume") from None
        finally:
            for fut in futures:
                fut.cancel()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def terminate(self) -> None:
        """Stop now: kill the workers (their running points are lost; the finished
        ones are in the table) and drop the pool."""
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:
            try:
                p.kill()
            except (OSError, ValueError, AttributeError):
                pass
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            try:
                p.join(5)
            except (OSError, ValueError, AssertionError, AttributeError):
                pass


#: Linux prctl(2) option: the signal a process gets when its parent dies
PR_SET_PDEATHSIG = 1


def _worker_init(parent: int) -> None:
    """The initializer of each local pool worker: die with the sweep's process.

    On Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)`` (ctypes): the kernel kills the
    worker as soon as its parent dies (even by SIGKILL).  Everywhere a daemon thread
    also checks every second that the parent is still the sweep's process (the
    parent pid changes when it dies) and ends the worker otherwise.  (Linux sends
    the death signal when the *thread* that started the worker ends: the pool
    starts its workers from the thread submitting the points, the main thread in
    ``scripts/sweep.py``.)"""
    if sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:  # the parent died before the prctl
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), name="sweep-parent-watch",
                     daemon=True).start()


def _watch_parent(parent: int, every_s: float = 1.0) -> None:
    while True:
        time.sleep(every_s)
        if os.getppid() != parent:
            os._exit(1)


class SweepInterrupted(SweepError):
    """The sweep's process got SIGTERM or SIGHUP (see :func:`stop_on_signals`)."""

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"stopped by {signal.Signals(signum).name}; the finished points "
                         "are in the table: run the sweep again to resume")


def stop_on_signals(signals=("SIGTERM", "SIGHUP")) -> dict:
    """Make SIGTERM and SIGHUP raise :class:`SweepInterrupted` in the main thread, so
    that :func:`run_sweep` tears its pool down (workers killed) and the table is
    closed before the process exits (``scripts/sweep.py`` does this).  Returns the
    previous handlers (``{signal: handler}``, for :func:`signal.signal`)."""
    def handler(signum, frame):
        raise SweepInterrupted(signum)

    old = {}
    for name in signals:
        sig = getattr(signal, name, None)
        if sig is not None:
            old[sig] = signal.signal(sig, handler)
    return old


def import_ray():
    """``import ray``, or :class:`SweepError` naming the extra to install."""
    try:
        import ray
    except ImportError:
        raise SweepError(RAY_HINT) from None
    return ray


def init_ray(address: str | None = None, num_cpus: int | None = None, **kwargs):
    """``ray.init`` without the dashboard: join the cluster at ``address`` (or at
    ``RAY_ADDRESS``), else start a local instance of ``num_cpus`` CPUs (default: all).

    A local instance runs its workers at the driver's priority.  Ray's default
    ``worker_niceness`` of 15 leaves them what the other processes of the machine do
    not take: beside one busy process on 2 cores, a worker's ``import drill_env`` took
    49 s instead of 1.8 s.  ``kwargs`` go to ``ray.init``.  Returns the ``ray`` module.
    """
    ray = import_ray()
    if address is None and not os.environ.get("RAY_ADDRESS"):
        kwargs["num_cpus"] = num_cpus
        kwargs.setdefault("_system_config", {"worker_niceness": 0})
    ray.init(address=address, include_dashboard=False, **kwargs)
    return ray


class RayBackend:
    """One Ray task per point (``num_cpus=1``, one BLAS thread).

    Parameters
    ----------
    address : str, optional
        The cluster (``ray.init(address=...)``: ``"auto"``, ``"ray://host:10001"``,
        ``"host:6379"``).  Default: the Ray instance this process has already
        initialised, else a new local one.  The workers import ``drill_env`` and
        ``agents``: install the same checkout on every node (``pip install -e .``).
    """

    name = "ray"

    def __init__(self, address: str | None = None):
        self.ray = import_ray()
        self.address = address
        self._owned = False
        self._fn = None

    @property
    def workers(self) -> int:
        return int(self.ray.cluster_resources().get("CPU", 1)) if self._fn else 0

    def start(self) -> None:
        if self._fn is not None:
            return
        ray = self.ray
        if not ray.is_initialized():
            init_ray(self.address, log_to_driver=False, configure_logging=False)
            self._owned = True
        self._fn = ray.remote(num_cpus=1, max_retries=1,
                              runtime_env={"env_vars": dict(THREAD_ENV)})(_run_task)

    def imap(self, tasks: list[tuple]) -> Iterator[tuple]:
        self.start()
        pending = [self._fn.remote(t) for t in tasks]
        try:
            while pending:
                done, pending = self.ray.wait(pending, num_returns=1)
                yield self.ray.get(done[0])
        finally:
            for ref in pending:
                self.ray.cancel(ref)

    def close(self) -> None:
        if self._owned:
            self.ray.shutdown()
            self._owned = False
        self._fn = None

    def terminate(self) -> None:
        """Stop now (the pending tasks are cancelled by :meth:`imap`)."""
        self.close()


def make_backend(backend: str = "local", workers: int | None = None,
                 address: str | None = None):
    """``"local"`` -> :class:`LocalBackend`, ``"ray"`` -> :class:`RayBackend`."""
    if backend == "local":
        if address is not None:
            raise SweepError("--address goes with the ray backend")
        return LocalBackend(workers)
    if backend == "ray":
        if workers is not None:
            raise SweepError("the ray backend uses the cluster's CPUs; --workers is for "
                             "the local backend")
        return RayBackend(address)
    raise SweepError(f"unknown backend {backend!r}; known: local, ray")


def add_backend_args(ap, workers: bool = True) -> None:
    """The command-line options of the backends: ``--workers N`` (local, optional),
    ``--backend local|ray``, ``--address ADDR`` and ``--restart``; see
    :func:`backend_from_args`."""
    if workers:
        from agents.cli.args import positive_int

        ap.add_argument("--workers", type=positive_int, metavar="N",
                        help="local backend: worker processes (default: the cores; 1 runs "
                             "in this process)")
    ap.add_argument("--backend", choices=("local", "ray"), default="local",
                    help="local: a process pool on this machine (default); ray: one Ray "
                         "task per point (pip install -e .[ray])")
    ap.add_argument("--address", metavar="ADDR",
                    help="ray backend: the cluster (e.g. auto, ray://HOST:10001); default a "
                         "local Ray instance")
    ap.add_argument("--restart", action="store_true",
                    help="run every point again instead of resuming from the table")


def backend_from_args(ap, a):
    """The backend of the :func:`add_backend_args` options (an argparse error, exit
    status 2, for a bad combination or a missing Ray); at most ``MAX_WORKERS`` local
    workers."""
    w = getattr(a, "workers", None)
    if w is not None and w > MAX_WORKERS:
        ap.error(f"--workers must be in [1, {MAX_WORKERS}], got {w}")
    try:
        return make_backend(a.backend, getattr(a, "workers", None), a.address)
    except SweepError as exc:
        ap.error(str(exc))

