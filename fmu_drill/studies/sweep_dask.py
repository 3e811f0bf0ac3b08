"""Sweeps on a dask.distributed cluster: connecting, checking that the workers run this source,
tuning their allocator and profiler, streaming the results back (docs/studies.md)."""

from __future__ import annotations

import functools
import hashlib
import itertools
from collections.abc import Iterable, Iterator
from contextlib import ExitStack
from pathlib import Path

import numpy as np

from ..errors import ParameterError
from .sweep_models import SweepSpec, run_point, warm


def connect(address: str, timeout: float = 3.0):
    """A dask.distributed Client on ``address``; unreachable, or not a dask scheduler (an HTTP
    server, the dashboard's port) -> ParameterError (one line) within about ``timeout``."""
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError("--scheduler", address, "usable after installing dask "
                             "(pip install 'fmu-drill[dask]')") from None
    probe_scheduler(address, timeout)
    try:
        return Client(address, timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParameterError("--scheduler", address, f"a reachable dask scheduler (tcp://HOST:"
                             f"PORT); connecting failed within {timeout:g} s: {msg}") from None


def probe_scheduler(address: str, timeout: float = 3.0) -> dict:
    """Ask ``address`` who it is (dask's ``identity`` call, the first thing a Client does),
    each step under ``timeout``, in a thread of its own (so it works beside a running event
    loop and never hangs the caller): the reply of a scheduler, else ParameterError. A
    server that answers but does not speak dask's protocol (an HTTP server waits for a
    request line and never replies) would otherwise hold a Client's connection for good."""
    import asyncio
    import threading

    box: dict = {}

    async def ask():
        from distributed.comm import connect as dconnect

        comm = await asyncio.wait_for(dconnect(address, timeout=timeout), timeout + 1.0)
        try:
            await asyncio.wait_for(comm.write({"op": "identity"}), timeout)
            return await asyncio.wait_for(comm.read(), timeout)
        finally:
            comm.abort()

    def run():
        try:
            box["reply"] = asyncio.run(ask())
        except BaseException as exc:  # noqa: BLE001 - reported below, one line
            box["error"] = exc

    t = threading.Thread(target=run, name="fmu-drill-scheduler-probe", daemon=True)
    t.start()
    t.join(2 * timeout + 2.0)
    reply, exc = box.get("reply"), box.get("error")
    if isinstance(reply, dict) and reply.get("type") == "Scheduler":
        return reply
    if t.is_alive() or isinstance(exc, (asyncio.TimeoutError, TimeoutError)):
        why = f"no dask answer within {timeout:g} s"
    elif exc is not None:
        text = " ".join(str(exc).split()) or type(exc).__name__
        why = f"{type(exc).__name__}: {text}"[:160]
    else:
        kind = reply.get("type") if isinstance(reply, dict) else type(reply).__name__
        why = f"it answers as {kind}, not as a scheduler"
    raise ParameterError("--scheduler", address, "a reachable dask scheduler (tcp://HOST:PORT; "
                         f"not the dashboard's http port): {why}")


def check_workers(client, address=None) -> None:
    """Every dask worker runs this very fmu_drill source (else its results could differ)."""
    mine = code_digest()
    try:
        theirs = client.run(worker_code)
    except Exception as exc:  # noqa: BLE001 - workers without fmu_drill, etc.
        raise ParameterError("--scheduler", address or "client", "a cluster whose workers can "
                             f"import fmu_drill ({type(exc).__name__}: {exc})") from None
    if not theirs:
        raise ParameterError("--scheduler", address or "client", "a cluster with at least "
                             "one worker (it has none)")
    bad = {w: v for w, v in theirs.items() if v[0] != mine}
    if bad:
        w, (dig, where) = next(iter(bad.items()))
        raise ParameterError("--scheduler", address or "client", f"workers running this "
                             f"fmu_drill source (digest {mine}); worker {w} runs {dig} from "
                             f"{where}")



@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """Hash of the fmu_drill and analyzers sources this process runs (workers must match)."""
    import fmu_drill_analyzers

    import fmu_drill

    h = hashlib.sha256()
    for pkg in (fmu_drill, fmu_drill_analyzers):
        root = Path(pkg.__file__).resolve().parent
        for f in sorted(root.rglob("*.py")):
            h.update(str(f.relative_to(root.parent)).encode())
            h.update(f.read_bytes())
    return h.hexdigest()[:16]


def worker_code() -> tuple[str, str]:
    """(code digest, fmu_drill folder) of the calling process (run on every dask worker)."""
    import fmu_drill

    return code_digest(), str(Path(fmu_drill.__file__).resolve().parent)


# glibc's mallopt parameter: allocations above this size are served by mmap (and unmapped on
# free). glibc adapts it upwards (up to 32 MiB) as a program frees large blocks, but setting
# MALLOC_TRIM_THRESHOLD_ in the environment, as dask's nanny does for every worker
# (distributed.nanny.pre-spawn-environ), freezes it at 128 KiB: then every numpy temporary
# above 128 KiB (a coupled point makes ~270 of 0.15-3.5 MB) is a fresh mmap whose pages are
# faulted in and zeroed again, +25-45 % CPU per point (docs/studies.md, "Dask overhead").
M_MMAP_THRESHOLD = -3
MMAP_THRESHOLD = 4 << 20  # 4 MiB: above the largest temporary of a point, below glibc's cap


def tune_allocator(threshold: int = MMAP_THRESHOLD) -> bool:
    """Serve blocks below ``threshold`` bytes from the heap in this process (glibc only).

    Run on every dask worker before a sweep (:func:`prepare_worker`). The trim threshold that
    dask sets is kept, so freed memory is still given back to the system. Returns whether the
    setting was applied (False on a C library without ``mallopt``)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    if not name:
        return False
    try:
        libc = ctypes.CDLL(name)
        return bool(libc.mallopt(M_MMAP_THRESHOLD, int(threshold)))
    except (OSError, AttributeError):
        return False


def mmap_served(nbytes: int = 1 << 20) -> bool | None:
    """Whether a numpy array of ``nbytes`` is served by its own mmap in this process (glibc's
    mallinfo2 count of mmapped blocks; None where that is not available). A diagnostic of
    :func:`tune_allocator` (tests, benchmarks/bench_sweep.py)."""
    import ctypes
    import ctypes.util

    class Info(ctypes.Structure):
        _fields_ = [(k, ctypes.c_size_t) for k in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks",
            "uordblks", "fordblks", "keepcost")]

    name = ctypes.util.find_library("c")
    try:
        info = ctypes.CDLL(name).mallinfo2
    except (OSError, AttributeError, TypeError):
        return None
    info.restype = Info
    before = info().hblks
    a = np.ones(nbytes // 8)
    grew = info().hblks > before
    del a
    return grew


# dask's statistical profiler: a worker samples its task threads' Python stacks every 10 ms
# (distributed.worker.profile); on compute-bound points it cost ~5 % (docs/studies.md)
_PROFILER = ("profile", "profile-cycle")


def prepare_worker(spec: SweepSpec, dask_worker=None) -> bool:
    """On a dask worker: tune its allocator for numpy temporaries, pause its statistical
    profiler for the sweep (:func:`resume_worker` restarts what this stopped), load the
    kernels."""
    tuned = tune_allocator()
    if dask_worker is not None:
        pc = getattr(dask_worker, "periodic_callbacks", {})
        stopped = [k for k in _PROFILER if k in pc and pc[k].is_running()]
        for k in stopped:
            pc[k].stop()
        paused = getattr(dask_worker, "_fmu_drill_paused", [])
        dask_worker._fmu_drill_paused = paused + stopped
    warm(spec)
    return tuned


def resume_worker(dask_worker=None) -> list[str]:
    """On a dask worker after a sweep: restart the periodic callbacks that
    :func:`prepare_worker` stopped; returns their names."""
    names = list(getattr(dask_worker, "_fmu_drill_paused", []))
    pc = getattr(dask_worker, "periodic_callbacks", {})
    for k in names:
        if k in pc:
            pc[k].start()
    if dask_worker is not None:
        dask_worker._fmu_drill_paused = []
    return names



def dask_results(client, spec, points, todo: Iterable[int], ntodo: int, stack: ExitStack,
                 tune: bool = True, size: int | None = None) -> Iterator[dict]:
    """Results in completion order; at most ``size`` tasks (default 4 per worker thread, at
    least 256) are submitted at a time, so the futures held do not grow with the points."""
    if ntodo == 0:
        return iter(())
    from distributed import as_completed

    client.run(prepare_worker if tune else warm, spec)  # allocator, profiler, kernels
    if tune:  # the workers' profiler runs again after the sweep, however it ends
        stack.callback(client.run, resume_worker)
    if size is None:
        threads = sum(w.get("nthreads", 1) for w in
                      client.scheduler_info().get("workers", {}).values())
        size = max(256, 4 * threads)
    todo = iter(todo)
    live: dict = {}
    stack.callback(lambda: client.cancel(list(live.values())))

    def submit(n):
        idx = list(itertools.islice(todo, n))
        futs = client.map(run_point, [spec] * len(idx), idx, [points[i] for i in idx],
                          pure=False) if idx else []
        live.update((f.key, f) for f in futs)
        return futs

    # with_results: the client fetches the results of the tasks that finish together in one
    # gather, not one round trip each (each result is still yielded as soon as it is here)
    ac = as_completed(submit(size), loop=client.loop, with_results=True)

    def stream():
        for fut, r in ac:
            live.pop(fut.key, None)
            if len(live) <= size // 2:
                ac.update(submit(size - len(live)))
            yield r

    return stream()
