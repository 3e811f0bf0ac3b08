"""Sweeps on a local process pool whose workers die with the sweep.

The workers are forked after the parent has loaded the compiled kernels, so they start warm.
Each one, before its first point, asks the kernel to kill it when its parent dies (Linux:
``prctl(PR_SET_PDEATHSIG, SIGKILL)`` through ctypes) and starts a watchdog thread that ends it
within :data:`WATCHDOG_S` seconds once its parent is gone (every platform, and the backstop
on Linux); it ignores SIGINT, which the parent handles, and dies of SIGTERM: a sweep stopped
by SIGKILL, SIGTERM or Ctrl-C leaves no worker running. At most :func:`window` points are
submitted at a time, so the futures held do not grow with the number of points.
"""

from __future__ import annotations

import itertools
import os
import signal
import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from contextlib import ExitStack, contextmanager

from .sweep_models import SweepSpec, run_point, warm

PR_SET_PDEATHSIG = 1  # linux/prctl.h
WATCHDOG_S = 1.0


def window(nworkers: int) -> int:
    """Points in flight at once: enough to keep every worker busy and to batch results."""
    return max(64, 4 * int(nworkers))


def die_with_parent(parent: int, use_prctl: bool = True) -> bool:
    """End this process when ``parent`` (its parent's pid) is gone. Returns whether the
    kernel's parent-death signal was set (Linux; ``use_prctl=False`` leaves it to the
    watchdog, for the test of the other platforms' path); the watchdog runs in any case."""
    armed = False
    if use_prctl and sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            armed = libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover - no prctl
            armed = False
    if os.getppid() != parent:  # the parent died before the signal was set
        os._exit(1)

    def watch():
        while True:
            time.sleep(WATCHDOG_S)
            if os.getppid() != parent:
                os._exit(1)

    threading.Thread(target=watch, name="fmu-drill-parent-watchdog", daemon=True).start()
    return armed


_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextmanager
def signals_blocked():
    """SIGINT and SIGTERM blocked in this thread while the block runs, and in the processes
    it forks until their initializer has set its handlers (:func:`worker_signals`): a signal
    sent meanwhile waits instead of running the command line's handler in a fresh fork."""
    if not hasattr(signal, "pthread_sigmask"):  # pragma: no cover - not POSIX
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def worker_signals() -> None:
    """A pool worker's signals: Ctrl-C is the parent's (it stops the pool), SIGTERM the
    default (not the command line's handler: die); then unblocked (:func:`signals_blocked`:
    one sent since the fork acts now)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _SIGNALS)


def _init_worker(parent: int, close_fds: tuple[int, ...]) -> None:
    worker_signals()
    for fd in close_fds:  # e.g. the sweep file's lock: held by the parent alone
        try:
            os.close(fd)
        except OSError:
            pass
    die_with_parent(parent)


def pool_results(spec: SweepSpec, points: Sequence[dict], todo: Iterable[int], ntodo: int,
                 nworkers: int, stack: ExitStack, close_fds: tuple[int, ...] = ()
                 ) -> tuple[Iterator[dict], int]:
    """(results in completion order, number of worker processes). One worker (or one point)
    runs in this process; else a forked pool is started here, before any thread of the
    progress bar exists, and stopped when ``stack`` closes: waited for after a normal end,
    killed after an error or an interruption."""
    if ntodo == 0:
        return iter(()), 0
    if nworkers == 1 or ntodo == 1:
        return (run_point(spec, i, points[i]) for i in todo), 1
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    warm(spec)  # the compiled kernels are inherited by the forked workers
    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    n = min(nworkers, ntodo)
    ex = stack.enter_context(ProcessPoolExecutor(
        max_workers=n, mp_context=ctx, initializer=_init_worker,
        initargs=(os.getpid(), tuple(close_fds))))
    pending: set = set()
    stack.push(lambda et, e, tb: _stop(ex, et is not None))
    return _stream(ex, spec, points, iter(todo), pending, window(n)), n


def _stream(ex, spec, points, todo: Iterator[int], pending: set, size: int
            ) -> Iterator[dict]:
    from concurrent.futures import FIRST_COMPLETED, wait

    def fill():
        for i in itertools.islice(todo, size - len(pending)):
            pending.add(ex.submit(run_point, spec, i, points[i]))

    with signals_blocked():  # the first submit forks the workers (the fork context)
        fill()
    while pending:
        done, _ = wait(pending, return_when=FIRST_COMPLETED)
        pending.difference_update(done)
        fill()
        yield from sorted((f.result() for f in done), key=lambda r: r["index"])


def _stop(ex, failed: bool) -> None:
    """After a failure or an interruption kill the workers instead of waiting for them (their
    points are lost, a resume reruns them). The executor then finds itself broken and fails
    the futures left; none is cancelled here, which would race with that (on Python 3.11
    its manager thread dies on a cancelled future)."""
    if failed:
        for p in list(getattr(ex, "_processes", {}).values()):  # the executor's workers
            try:
                p.kill()
            except (OSError, ValueError):  # pragma: no cover - already gone
                pass
