"""The execution backend of ``servo-cli sweep`` and multi-log ``servo-cli replay``.

A task is a whole run (one simulation or one replay: a C++ batch call that releases the GIL),
and tasks are independent, so they are farmed out to processes and the results come back in
the tasks' order whatever the backend. Results are small (a few numbers per task).

Backends:

- ``dask``: an embedded ``distributed.LocalCluster`` on the loopback interface (``workers``
  processes of one thread each, no dashboard, no profiler: :data:`EMBEDDED_CLUSTER_CONFIG`), or, with ``scheduler="tcp://HOST:PORT"``, an
  existing Dask cluster used as it is (its workers must have ``servo-uio`` installed and, for
  replays, see the log files at the same paths). Needs ``pip install "servo-uio[dask]"``.
- ``processes``: a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes (forked
  on Linux when the calling process has a single thread, else spawned).
- ``serial``: in this process, one task after the other (for debugging and tests).
- ``auto`` (the default): ``dask`` when it is installed, else ``processes``; a ``scheduler``
  always means ``dask``.

Every backend runs the same function on the same inputs, so the results are identical.
Worker processes that are spawned (Dask's always, the pool's when the caller has threads)
import the caller's ``__main__``: a script that calls this must guard its entry point with
``if __name__ == "__main__":`` (``servo-cli`` does).
"""
from __future__ import annotations

import importlib
import os
import sys
import threading
import time
from functools import partial
from dataclasses import dataclass
from typing import Any, Callable, Sequence

from servo_cli.common import interrupts
from servo_cli.common.errors import ServoCliError

BACKENDS = ("auto", "dask", "processes", "serial")
#: Dask settings of the embedded LocalCluster (a cluster given by address keeps its own).
EMBEDDED_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}
DASK_HINT = 'Dask is not installed: pip install "servo-uio[dask]" (dask and distributed)'


@dataclass(frozen=True)
class ParallelOptions:
    """How to run a set of independent tasks.

    Attributes
    ----------
    workers : int, optional
        Worker processes (default: the CPUs this process may use). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler, e.g. ``tcp://10.0.0.5:8786``.
    backend : str
        ``auto``, ``dask``, ``processes`` or ``serial``.
    connect_timeout : float
        Seconds to wait for the ``scheduler`` to answer.
    """

    workers: int | None = None
    scheduler: str | None = None
    backend: str = "auto"
    connect_timeout: float = 10.0  # [s], to reach a scheduler


@dataclass
class RunInfo:
    """What ran where, and how long it took (wall-clock seconds)."""

    backend: str  # "dask", "processes" or "serial"
    where: str  # e.g. "LocalCluster", "tcp://127.0.0.1:8786", "ProcessPoolExecutor"
    workers: int
    tasks: int
    startup: float  # starting the cluster or the pool (and connecting), workers warmed up
    compute: float  # from the first submission to the last result
    shutdown: float = 0.0  # closing the pool or the cluster

    def as_dict(self) -> dict:
        return {"backend": self.backend, "where": self.where, "workers": self.workers, "tasks": self.tasks,
                "startup_s": self.startup, "compute_s": self.compute, "shutdown_s": self.shutdown}

    def describe(self) -> str:
        what = {"dask": f"Dask ({self.where})", "processes": "a process pool", "serial": "this process"}[self.backend]
        return (f"{self.tasks} tasks on {what}, {self.workers} worker{'s' if self.workers != 1 else ''}: "
                f"{self.compute:.3g} s (start-up {self.startup:.3g} s, shut-down {self.shutdown:.3g} s)")


def have_dask() -> bool:
    """True when ``dask.distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


def default_workers() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not Linux
        return max(1, os.cpu_count() or 1)


#: Environment variable: the cores one task (one replay, one identify) may use. Local pools set
#: it in their workers (this process's cores / the workers); readers start their read-ahead
#: thread only with two or more (:func:`task_cores`). Unset: all of this process's CPUs.
TASK_CORES_ENV = "SERVO_UIO_TASK_CORES"


def task_cores() -> int:
    """The cores a task of this process may use: ``$SERVO_UIO_TASK_CORES`` when set (a local pool
    sets it in its workers), else :func:`default_workers`."""
    value = os.environ.get(TASK_CORES_ENV, "")
    try:
        return max(1, int(value)) if value.strip() else default_workers()
    except ValueError:
        return default_workers()


def _set_task_cores(cores: int) -> None:
    """Run in each local worker: its share of the machine's cores (:data:`TASK_CORES_ENV`)."""
    os.environ[TASK_CORES_ENV] = str(cores)


def _init_pool_worker(cores: int, parent: int) -> None:
    """Run in each pool worker: its cores, and dying with its client (:mod:`.interrupts`)."""
    _set_task_cores(cores)
    interrupts.init_worker(parent)


def _local_share(workers: int) -> int:
    """Each local worker's cores: this process's (:func:`task_cores`, so a
    ``SERVO_UIO_TASK_CORES`` set by the user is divided too) over the workers."""
    return max(1, task_cores() // max(1, workers))


def resolve_backend(options: ParallelOptions) -> str:
    """The backend that will run: ``dask``, ``processes`` or ``serial`` (errors for bad choices)."""
    if options.backend not in BACKENDS:
        raise ServoCliError(f"unknown backend {options.backend!r}: choose {', '.join(BACKENDS)}")
    if options.workers is not None and options.workers < 1:
        raise ServoCliError(f"--workers must be >= 1, got {options.workers}")
    if options.scheduler is not None:
        if options.backend not in ("auto", "dask"):
            raise ServoCliError(f"--scheduler needs the dask backend, not {options.backend!r}")
        if not have_dask():
            raise ServoCliError(f"--scheduler {options.scheduler}: {DASK_HINT}")
        return "dask"
    if options.backend == "auto":
        return "dask" if have_dask() else "processes"
    if options.backend == "dask" and not have_dask():
        raise ServoCliError(DASK_HINT)
    return options.backend


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any],
    options: ParallelOptions | None = None,
    *,
    on_done: Callable[[int], None] | None = None,
) -> tuple[list[Any], RunInfo]:
    """Runs ``fn(task)`` for every task; returns the results in the tasks' order and a
    :class:`RunInfo`.

    ``fn`` must be a module-level function and the tasks picklable. ``on_done(n)`` is called
    with the number of tasks finished so far. The first task to raise cancels the rest and its
    exception is raised here.
    """
    options = options or ParallelOptions()
    backend = resolve_backend(options)
    tasks = list(tasks)
    workers = options.workers or default_workers()
    if backend != "dask" or options.scheduler is None:
        workers = max(1, min(workers, len(tasks)))
    if backend == "serial":
        return _run_serial(fn, tasks, on_done)
    if backend == "processes":
        return _run_processes(fn, tasks, workers, on_done)
    return _run_dask(fn, tasks, workers, options.scheduler, options.connect_timeout, on_done)


def _run_serial(fn, tasks, on_done):
    t0 = time.perf_counter()
    results = []
    for i, task in enumerate(tasks):
        results.append(fn(task))
        if on_done is not None:
            on_done(i + 1)
    return results, RunInfo("serial", "in process", 1, len(tasks), 0.0, time.perf_counter() - t0)


def _mp_context():
    import multiprocessing  # here, not at the top: the log reader imports this module (start-up)

    # fork is fast (no re-import) but unsafe in a process that runs other threads (and
    # deprecated there from Python 3.12); spawn is safe everywhere.
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return multiprocessing.get_context("fork")
    return multiprocessing.get_context("spawn")


def _run_processes(fn, tasks, workers, on_done):
    from concurrent.futures import FIRST_EXCEPTION, ProcessPoolExecutor, wait

    t0 = time.perf_counter()
    results: list[Any] = [None] * len(tasks)
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=_mp_context(), initializer=_init_pool_worker,
                               initargs=(_local_share(workers), os.getpid()))
    try:
        # the workers start on the first submission: time start-up (with the task's module
        # imported) apart from the work
        list(pool.map(_warm, [fn.__module__] * workers))
        t1 = time.perf_counter()
        run = partial(interrupts.run_in_worker, fn)
        futures = {pool.submit(run, task): i for i, task in enumerate(tasks)}
        pending = set(futures)
        done_count = 0
        while pending:
            done, pending = wait(pending, return_when=FIRST_EXCEPTION)
            for fut in done:
                exc = fut.exception()
                if exc is not None:
                    for other in pending:
                        other.cancel()
                    raise exc
                results[futures[fut]] = fut.result()
                done_count += 1
                if on_done is not None:
                    on_done(done_count)
        t2 = time.perf_counter()
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return results, RunInfo("processes", "ProcessPoolExecutor", workers, len(tasks), t1 - t0, t2 - t1,
                            time.perf_counter() - t2)


def _stop_pool(pool: "ProcessPoolExecutor", timeout: float = 10.0) -> None:
    """Stops a pool at once (an error or an interrupt in the client): SIGTERM to every worker,
    whose running task unwinds (its staging files removed), then waits for them to end
    (SIGKILL after ``timeout`` seconds), so that no worker outlives the client."""
    procs = list((getattr(pool, "_processes", None) or {}).values())
    for p in procs:
        try:
            p.terminate()
        except (OSError, ValueError, AttributeError):
            pass
    pool.shutdown(wait=False, cancel_futures=True)
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.join(max(0.0, deadline - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join(1.0)
        except (OSError, ValueError, AttributeError, AssertionError):
            pass


def _warm(module: str) -> None:
    """Imports the task's module in a worker (so the first task does not pay for it)."""
    importlib.import_module(module)


def _run_dask(fn, tasks, workers, scheduler, connect_timeout, on_done):
    import logging

    t0 = time.perf_counter()  # start-up includes importing distributed (about 0.4 s)
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    try:
        if scheduler is None:
            import dask

            # Short CPU-bound tasks: no statistical profiler sampling the worker's stack every
            # 10 ms, and no MALLOC_TRIM_THRESHOLD_ handing memory back to the OS (its page
            # faults on every large numpy array): together 20-30 % of a task's time here.
            with dask.config.set(EMBEDDED_CLUSTER_CONFIG):
                # No dashboard; the scheduler's HTTP endpoints (/health, /metrics) on a free local
                # port: their default, 8787, may be taken (another cluster on the machine), and
                # distributed's fallback then leaks a socket.
                cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                                       dashboard_address=None, scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                                       silence_logs=logging.ERROR)
            client = Client(cluster, set_as_default=False)
            client.run(_set_task_cores, _local_share(workers))
            where = "LocalCluster"
        else:
            try:
                client = Client(scheduler, timeout=f"{connect_timeout}s", set_as_default=False)
            except (OSError, TimeoutError) as exc:
                raise ServoCliError(f"cannot reach the Dask scheduler at {scheduler}: {exc}") from None
            where = scheduler
            workers = sum(client.nthreads().values())
            if workers == 0:
                client.close()
                raise ServoCliError(f"the Dask scheduler at {scheduler} has no workers")
        try:
            try:
                client.run(_warm, fn.__module__)
            except Exception as exc:  # e.g. ModuleNotFoundError from a worker
                raise ServoCliError(f"the Dask workers cannot import {fn.__module__} (is servo-uio installed "
                                    f"on them?): {type(exc).__name__}: {exc}") from None
            t1 = time.perf_counter()
            futures = client.map(fn, tasks, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            results: list[Any] = [None] * len(tasks)
            done_count = 0
            for fut in as_completed(futures, loop=client.loop):
                if fut.status == "error":
                    exc = fut.exception()
                    client.cancel(futures)
                    raise exc
                results[index[fut.key]] = fut.result()
                done_count += 1
                if on_done is not None:
                    on_done(done_count)
            t2 = time.perf_counter()
        finally:
            client.close()
    finally:
        if cluster is not None:
            cluster.close()
    return results, RunInfo("dask", where, workers, len(tasks), t1 - t0, t2 - t1, time.perf_counter() - t2)
