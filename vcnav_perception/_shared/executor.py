"""Independent tasks run serially, on a local process pool, or as Ray tasks: same results.

:func:`run_tasks` calls ``fn(task)`` for every task and yields ``(index, result, error)`` as
each finishes (``error`` is ``None``, or a message when the task could not return at all: its
worker process died). ``fn`` must be a module-level function and tasks and results picklable;
a task should catch its own exceptions when the run must go on (``montecarlo`` records them).

Backends:

``pool`` (default)
    ``workers = 1`` runs in this process; more, a :class:`~concurrent.futures.ProcessPoolExecutor`
    of that many processes (``forkserver`` where the platform has it, else ``spawn``: never a
    bare ``fork`` of a process that holds Open3D's threads).
``ray``
    Ray tasks of one CPU each, on the cluster at ``address`` or on a local Ray instance of
    ``workers`` CPUs (``pip install 'vcnav-perception[ray]'``); an already initialised Ray
    (a script's own ``ray.init``) is used as it is.

At most ``2 * workers`` tasks are in flight, so an interrupted run loses at most those.

A task iterator may yield :data:`NOT_YET` when its next task depends on results still in
flight (a scenario's figures wait for its flights): nothing is sent for it, and the iterator is
drawn from again after the next result comes in. Indices count the real tasks only.

Beside a serial run: :class:`SideProcess` runs tasks of another kind (a comparison's figures)
in one process of its own while this process runs the serial tasks (the flights), on a
second core when the machine has one (:func:`spare_core`); same results as drawing them
in this process, in the same order of sending.

Workers die with their run: each pool worker watches the run's own process in a thread
(gone, or a zombie: the worker ends itself within :data:`WATCH_INTERVAL_S`) and asks Linux to
kill it when its parent process ends (``prctl(PR_SET_PDEATHSIG, SIGKILL)``: the run itself
for a ``spawn`` pool, the fork server for a ``forkserver`` one). The fork server and the
resource tracker end by themselves once every process holding their pipes has (the run and
its workers: each worker holds the fork server's "alive" pipe), so ``kill -9`` of a run
leaves nothing behind (measured: all four processes of a 2-worker ``montecarlo`` gone within
a second; before, they ran on for good). Ray's workers are Ray's (``ray.shutdown`` or the
cluster's own supervision).

Threads: every worker (and the serial run) limits the BLAS libraries' threads with
``threadpoolctl`` and Open3D's threads with ``open3d.utility.set_max_threads`` to
:class:`Threads`; nothing is set through environment variables. The defaults do not
oversubscribe the cores: one BLAS thread everywhere, one Open3D thread per worker when there
are several, Open3D's own in one process. ``vcnav bench scaling`` measures the settings; on
this project's shared 2-core machine their effect was within the noise
(docs/guides/monte-carlo.md, Scaling).
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

from .errors import InputError, one_of

__all__ = [
    "BACKENDS",
    "NOT_YET",
    "SideProcess",
    "Threads",
    "apply_threads",
    "limited_threads",
    "run_tasks",
    "spare_core",
    "thread_limits",
]

BACKENDS: tuple[str, ...] = ("pool", "ray")


@dataclass(frozen=True)
class Threads:
    """Thread limits per process: ``blas`` (OpenBLAS/MKL through ``threadpoolctl``) and
    ``open3d`` (Open3D's TBB pool); ``0`` leaves a library's own default; ``open3d=None``:
    the measured best (module docstring), see :meth:`for_workers`."""

    blas: int = 1
    open3d: int | None = None

    def __post_init__(self) -> None:
        for name in ("blas", "open3d"):
            value = getattr(self, name)
            if value is None and name == "open3d":
                continue
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(f"must be an integer >= 0, got {value!r}", field=f"threads.{name}")

    def for_workers(self, workers: int) -> Threads:
        """Concrete limits for a run on ``workers`` workers (``open3d=None`` resolved)."""
        if self.open3d is not None:
            return self
        return Threads(self.blas, 1 if workers > 1 else 0)


def _open3d_max_threads(n: int) -> int:
    """Set Open3D's thread limit (``0`` removes it); returns the previous limit, or ``-1``
    when this Open3D has no such setting (before 0.19)."""
    # deferred: Open3D (heavy, and missing on some platforms): loaded only when used
    from ._open3d import open3d

    utility = open3d().utility
    if not hasattr(utility, "set_max_threads"):
        return -1
    previous = int(utility.get_max_threads())
    utility.set_max_threads(n)
    return previous


_applied: dict[str, Any] = {}


def apply_threads(threads: Threads) -> None:
    """Limit this process's threads for good (worker processes; idempotent)."""
    if _applied.get("threads") == threads:
        return
    from threadpoolctl import threadpool_limits

    _applied["threads"] = threads
    _applied["limiter"] = threadpool_limits(limits=threads.blas or None, user_api="blas")
    if threads.open3d:
        _open3d_max_threads(threads.open3d)


@contextmanager
def limited_threads(threads: Threads) -> Iterator[None]:
    """Limit this process's threads for a ``with`` block, then restore them."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=threads.blas or None, user_api="blas"):
        previous = _open3d_max_threads(threads.open3d) if threads.open3d else None
        try:
            yield
        finally:
            if previous is not None and previous >= 0:
                _open3d_max_threads(previous)


def thread_limits(_: Any = None) -> dict[str, int]:
    """This process's thread counts: ``blas`` (the most any BLAS library would use) and
    ``open3d`` (``-1``: this Open3D cannot tell). A task function, to check a worker."""
    from threadpoolctl import threadpool_info

    # deferred: Open3D (heavy, and missing on some platforms): loaded only when used
    from ._open3d import open3d

    blas = [i["num_threads"] for i in threadpool_info() if i.get("user_api") == "blas"]
    utility = open3d().utility
    return {
        "blas": max(blas, default=0),
        "open3d": int(utility.get_max_threads()) if hasattr(utility, "get_max_threads") else -1,
    }


#: Seconds between a worker's checks that its run's process is still alive.
WATCH_INTERVAL_S = 0.5
_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (not gone, not a zombie waiting to be reaped)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by another user
        return True
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            state = fh.read().rsplit(b")", 1)[1].split()[0]
    except (OSError, IndexError):
        return True
    return state not in (b"Z", b"X")


def _watch_run(run_pid: int) -> None:
    while True:
        time.sleep(WATCH_INTERVAL_S)
        if not _alive(run_pid):
            os._exit(1)  # the run is gone: nobody will read this worker's result


class _NotYet:
    """The type of :data:`NOT_YET`."""

    def __repr__(self) -> str:
        return "NOT_YET"


#: Yielded by a task iterator of :func:`run_tasks` whose next task waits for results in flight.
NOT_YET = _NotYet()
_DONE = object()  # the task iterator's end, as _draw sees it


def _draw(queue: Iterator[Any], count: list[int], waiting: bool) -> tuple[int, Any] | None:
    """The next real task of ``queue`` as ``(index, task)``, ``None`` when it has none now
    (it is done, or it yielded :data:`NOT_YET`); ``count`` holds the next index. ``waiting``:
    results are in flight that a :data:`NOT_YET` may wait for (else it is a caller's bug)."""
    task = next(queue, _DONE)
    if task is _DONE:
        return None
    if task is NOT_YET:
        if not waiting:
            raise RuntimeError("the task iterator waits (NOT_YET) with no task in flight")
        return None
    count[0] += 1
    return count[0] - 1, task


def die_with_run(run_pid: int) -> None:
    """Pool worker initializer: end this process when the run ``run_pid`` ends (see the
    module docstring): Linux's parent-death signal, and a watchdog thread on ``run_pid``."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):  # pragma: no cover - no prctl: the thread remains
            pass
    if not _alive(run_pid):  # the run ended before the signal was armed
        os._exit(1)
    threading.Thread(target=_watch_run, args=(run_pid,), name="vcnav-watch-run",
                     daemon=True).start()  # fmt: skip


def _call(fn: Callable[[Any], Any], task: Any, threads: Threads) -> Any:
    apply_threads(threads)
    return fn(task)


def _call_pickled(fn: Callable[[Any], Any], data: bytes, threads: Threads) -> Any:
    """:func:`_call` of a task pickled by its sender (:meth:`SideProcess.send`)."""
    return _call(fn, pickle.loads(data), threads)


def _context(fn: Callable[[Any], Any]) -> Any:
    """``forkserver`` (its server imports ``fn``'s module once; workers fork from it) where
    the platform has it, else ``spawn``."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        context = multiprocessing.get_context("forkserver")
        context.set_forkserver_preload([fn.__module__])
        return context
    return multiprocessing.get_context("spawn")


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Iterable[Any],
    *,
    workers: int = 1,
    backend: str = "pool",
    address: str | None = None,
    threads: Threads | None = None,
) -> Iterator[tuple[int, Any, str | None]]:
    """``fn(task)`` for every task; yields ``(index, result, error)`` as each finishes (see
    the module docstring). ``result`` is ``None`` when ``error`` is set. ``tasks`` may be an
    iterator: it is drawn from only as tasks are sent (at most ``2 * workers`` ahead), so a
    run can make its tasks while the first ones run."""
    threads = (threads or Threads()).for_workers(workers)
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InputError(f"must be an integer >= 1, got {workers!r}", field="--workers")
    if backend not in BACKENDS:
        raise InputError(one_of(BACKENDS, backend), field="--backend")
    if address is not None and backend != "ray":
        raise InputError("needs --backend ray", field="--address")
    if isinstance(tasks, Sequence) and not tasks:
        return
    if backend == "ray":
        yield from _run_ray(fn, tasks, workers, address, threads)
    elif workers == 1:
        queue, count = iter(tasks), [0]
        with limited_threads(threads):
            while (item := _draw(queue, count, waiting=False)) is not None:
                yield item[0], fn(item[1]), None
    else:
        yield from _run_pool(fn, tasks, workers, threads)


def _run_pool(
    fn: Callable[[Any], Any], tasks: Iterable[Any], workers: int, threads: Threads
) -> Iterator[tuple[int, Any, str | None]]:
    queue, count = iter(tasks), [0]
    while True:  # one pass per pool; a pool whose worker died is replaced
        pool = ProcessPoolExecutor(
            max_workers=workers,
            mp_context=_context(fn),
            initializer=die_with_run,
            initargs=(os.getpid(),),
        )
        pending: dict[Future[Any], int] = {}
        broken = False
        try:
            _fill(pool, fn, threads, queue, count, pending, 2 * workers)
            while pending:
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    index = pending.pop(future)
                    try:
                        yield index, future.result(), None
                    except BrokenProcessPool:
                        broken = True
                        yield index, None, "worker process died (BrokenProcessPool)"
                if broken:
                    for index in pending.values():
                        yield index, None, "worker process died (BrokenProcessPool)"
                    pending.clear()
                    break
                _fill(pool, fn, threads, queue, count, pending, 2 * workers)
        finally:
            pool.shutdown(wait=not broken, cancel_futures=True)
        if not broken:
            return


def _fill(
    pool: ProcessPoolExecutor,
    fn: Callable[[Any], Any],
    threads: Threads,
    queue: Iterator[Any],
    count: list[int],
    pending: dict[Future[Any], int],
    limit: int,
) -> None:
    while len(pending) < limit:
        item = _draw(queue, count, waiting=bool(pending))
        if item is None:
            return
        pending[pool.submit(_call, fn, item[1], threads)] = item[0]


def spare_core() -> bool:
    """Whether this process may run on more than one core (its CPU affinity, else the
    machine's count): a :class:`SideProcess` then works beside it instead of taking turns."""
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - no affinity call (macOS)
        cores = os.cpu_count() or 1
    return cores > 1


class SideProcess:
    """``fn(task)`` in one worker process of its own, beside the tasks this process runs.

    A serial run sends it the tasks that nothing of the run waits for (a comparison's figures
    while the next flights fly): :meth:`send` returns at once; :meth:`finished` yields the
    tasks done so far, :meth:`drain` waits for the rest; both as ``(key, result, error)`` in
    the order the tasks were sent, like :func:`run_tasks` (``error``: the process died; an
    exception ``fn`` raised is raised again here). The worker is a pool worker
    (:func:`die_with_run`, ``forkserver``), limited to one BLAS and one Open3D thread so that it
    does not take the run's core. Use it as a context manager: leaving it waits for nothing
    still queued when the run failed (those tasks are cancelled) and for everything else.
    """

    def __init__(self, fn: Callable[[Any], Any], threads: Threads | None = None) -> None:
        self._fn = fn
        self._threads = (threads or Threads()).for_workers(2)
        self._pool: ProcessPoolExecutor | None = None
        self._pending: list[tuple[Any, Future[Any]]] = []

    def send(self, key: Any, task: Any) -> None:
        """Queue ``fn(task)``; ``key`` comes back with its result. A task that cannot be
        pickled (objects made in Python: a lambda in a scenario) runs here and now instead."""
        try:
            data = pickle.dumps(task, protocol=pickle.HIGHEST_PROTOCOL)
        except (pickle.PicklingError, AttributeError, TypeError):
            done: Future[Any] = Future()
            try:
                done.set_result(self._fn(task))
            except Exception as exc:  # raised again where its result is taken, as the pool's
                done.set_exception(exc)
            self._pending.append((key, done))
            return
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                max_workers=1,
                mp_context=_context(self._fn),
                initializer=die_with_run,
                initargs=(os.getpid(),),
            )
        future = self._pool.submit(_call_pickled, self._fn, data, self._threads)
        self._pending.append((key, future))

    @property
    def pending(self) -> int:
        """Tasks sent whose results have not been taken yet."""
        return len(self._pending)

    def finished(self) -> Iterator[tuple[Any, Any, str | None]]:
        """The results ready now (without waiting), oldest first, up to the first not ready."""
        while self._pending and self._pending[0][1].done():
            yield self._take()

    def drain(self) -> Iterator[tuple[Any, Any, str | None]]:
        """Every result still to come, waiting for each in turn."""
        while self._pending:
            yield self._take()

    def _take(self) -> tuple[Any, Any, str | None]:
        key, future = self._pending.pop(0)
        try:
            return key, future.result(), None
        except BrokenProcessPool:
            return key, None, "the side process died (BrokenProcessPool)"

    def __enter__(self) -> SideProcess:
        return self

    def __exit__(self, kind: object, *_: object) -> None:
        if self._pool is not None:
            failed = kind is not None
            self._pool.shutdown(wait=not failed, cancel_futures=failed)
            self._pool = None


def _ray() -> Any:
    try:
        import ray
    except ImportError:
        raise InputError(
            "the Ray backend needs Ray: pip install 'vcnav-perception[ray]'", field="--backend"
        ) from None
    return ray


#: Seconds to reach a Ray cluster at ``--address`` before giving up with a clear error.
CLUSTER_TIMEOUT_S = 15


def check_cluster_address(address: str, timeout: float = CLUSTER_TIMEOUT_S) -> None:
    """Refuse a Ray cluster address that does not answer within ``timeout`` seconds (a TCP
    connection to its ``HOST:PORT``, or ``ray://HOST:PORT``), before Ray's own retries
    (which go on for minutes); ``auto`` and ``local`` are left to Ray.

    Raises
    ------
    InputError
        On ``--address``: not ``HOST:PORT``, or nothing answers there within ``timeout``.
    """
    import socket

    if address in ("auto", "local"):
        return
    where = address.removeprefix("ray://")
    host, _, port_text = where.rpartition(":")
    host = host.strip("[]")
    if not host or not port_text.isdigit() or not 0 < int(port_text) < 65536:
        raise InputError(
            f"must be HOST:PORT (or ray://HOST:PORT, auto), got {address!r}", field="--address"
        )
    try:
        with socket.create_connection((host, int(port_text)), timeout=timeout):
            pass
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        if isinstance(exc, TimeoutError):
            reason = "no answer"
        raise InputError(
            f"cannot reach a Ray cluster at {address} within {timeout:g} s ({reason})",
            field="--address",
        ) from None


def _run_ray(
    fn: Callable[[Any], Any],
    tasks: Iterable[Any],
    workers: int,
    address: str | None,
    threads: Threads,
) -> Iterator[tuple[int, Any, str | None]]:
    ray = _ray()
    started = not ray.is_initialized()
    if started:
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": True}
        if address is None:
            options["num_cpus"] = workers
        else:
            check_cluster_address(address)
            # Ray's own wait for a cluster that does not answer (its default is minutes)
            os.environ.setdefault("RAY_py_gcs_connect_timeout_s", str(CLUSTER_TIMEOUT_S))
        try:
            ray.init(address=address, **options)
        except (ConnectionError, TimeoutError, RuntimeError) as exc:
            if address is None:
                raise
            reason = " ".join(str(exc).split())[:200]
            raise InputError(f"cannot join a Ray cluster at {address} ({reason})",
                             field="--address") from None  # fmt: skip
    remote = ray.remote(num_cpus=1, max_retries=0)(_call)
    try:
        queue, count = iter(tasks), [0]
        pending: dict[Any, int] = {}

        def fill() -> None:
            while len(pending) < 2 * workers:
                item = _draw(queue, count, waiting=bool(pending))
                if item is None:
                    return
                pending[remote.remote(fn, item[1], threads)] = item[0]

        fill()
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                index = pending.pop(ref)
                try:
                    value = ray.get(ref)
                except ray.exceptions.RayTaskError as exc:  # fn raised: as the pool would
                    cause = getattr(exc, "cause", None)
                    raise (cause if isinstance(cause, BaseException) else exc) from None
                except ray.exceptions.RayError as exc:  # the task could not return
                    yield index, None, f"{type(exc).__name__}: {str(exc).splitlines()[0]}"
                    continue
                yield index, value, None
            fill()
    finally:
        if started:
            ray.shutdown()
