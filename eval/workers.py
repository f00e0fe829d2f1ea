"""Worker processes and Ray: a spawn pool of single-threaded workers that ignore Ctrl-C, or Ray
tasks, each result collected as it comes."""

from __future__ import annotations

import os
import signal
import socket

from eval.commandline import UsageError

BACKENDS = ("local", "ray")


THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "NUMBA_NUM_THREADS")


def _threads_env() -> None:
    # One core per worker: numpy/torch thread pools would fight each other over 2 cores.
    for var in THREAD_VARIABLES:
        os.environ.setdefault(var, "1")


class WorkerDied(UsageError):
    """A worker process ended without returning its result (killed, out of memory, or code
    it ran that ended the process, os._exit)."""


def spawn_pool(function, tasks: list[tuple], workers: int):
    """A spawn-context pool of ``workers`` single-threaded workers that ignore Ctrl-C, with
    ``function(task)`` submitted for every task: the pool and the futures, in task order.

    The workers are started inside this call (the pool spawns them as tasks are submitted) with
    one thread per library in their environment and SIGINT ignored, which a spawned interpreter
    inherits from its first instruction (Ctrl-C is the parent's: it terminates the pool, with no
    traceback from a worker still importing; a Ctrl-C in the instant the workers start is
    therefore lost, the parent ignoring it too); the parent's environment and handler are
    restored at once (numba refuses a changed NUMBA_NUM_THREADS once its own threads run, at its
    next compilation)."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    saved = {var: os.environ.get(var) for var in THREAD_VARIABLES}
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN)
    _threads_env()
    try:
        pool = ProcessPoolExecutor(workers, multiprocessing.get_context("spawn"),
                                   initializer=_threads_env)
        return pool, [pool.submit(function, task) for task in tasks]
    finally:
        signal.signal(signal.SIGINT, handler)
        for var, value in saved.items():
            if value is None:
                os.environ.pop(var, None)
            else:
                os.environ[var] = value


def run_tasks(function, tasks: list[tuple], workers: int, collect, backend: str = "local",
              ray_address: str | None = None) -> None:
    """``collect(*function(task))`` for every task, as each finishes: in this process (one
    worker or one task), in a pool of ``workers`` spawned processes, or as Ray tasks
    (``backend="ray"``, :func:`run_ray`).  ``function`` must be importable (a module-level
    function) for the pool and Ray.  A pool's worker that dies raises :class:`WorkerDied`."""
    if backend == "ray":
        run_ray(function, tasks, workers, collect, ray_address)
    elif workers == 1 or len(tasks) <= 1:
        for task in tasks:
            collect(*function(task))
    else:
        run_pool(function, tasks, min(workers, len(tasks)), collect)


def run_pool(function, tasks: list[tuple], workers: int, collect) -> None:
    """:func:`run_tasks` in a pool of spawned processes (fresh interpreters: no inherited
    numba/torch thread pools; the numba kernels come from the on-disk cache).  Leaving it
    terminates the workers: Ctrl-C or an error stops at once, without running the queued
    tasks."""
    from concurrent.futures import as_completed
    from concurrent.futures.process import BrokenProcessPool

    pool, futures = spawn_pool(function, tasks, workers)
    processes = list(pool._processes.values())  # no public handle on the workers
    done = False
    try:
        for future in as_completed(futures):
            collect(*future.result())
        done = True
    except BrokenProcessPool:
        processes += [p for p in pool._processes.values() if p not in processes]
        codes = sorted({p.exitcode for p in processes  # is_alive() reaps an ended one
                        if not p.is_alive() and p.exitcode not in (None, 0)})
        raise WorkerDied(f"a worker process ended without its result (exit code "
                         f"{', '.join(map(str, codes)) or '?'}: killed, out of memory, or "
                         "code it ran ended the process)") from None
    finally:
        pool.shutdown(wait=done, cancel_futures=True)
        if not done:
            for process in processes:
                process.terminate()


def run_ray(function, tasks: list[tuple], workers: int, collect,
            address: str | None) -> None:
    """``collect(*function(task))`` for every task, as Ray tasks of one CPU each, on a local Ray
    of ``workers`` CPUs or the cluster at ``address``; an error or Ctrl-C cancels the rest."""
    try:
        import ray
    except ImportError as error:
        raise RuntimeError("--backend ray needs Ray: pip install 'chute-env[ray]'") from error
    started = False
    if not ray.is_initialized():
        if address:
            _connect_ray(ray, address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        started = True
    pending = []
    try:
        remote = ray.remote(num_cpus=1)(function)
        pending = [remote.remote(task) for task in tasks]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                collect(*ray.get(ref))
    finally:
        for ref in pending:  # an error or Ctrl-C: the queued tasks are not run
            ray.cancel(ref, force=True)
        if started:
            ray.shutdown()


RAY_CONNECT_TIMEOUT_S = 10.0  # socket probe of --ray-address


def _connect_ray(ray, address: str) -> None:
    """``ray.init(address)``, or a :class:`~eval.commandline.UsageError` within about a minute:
    a socket probe first (nothing listening, no route, unknown host), then Ray's own connection
    with one attempt (about 40 s against a port that answers but is not Ray)."""

    if address != "auto":
        host, _, port = address.removeprefix("ray://").rpartition(":")
        if not (host and port.isdigit() and 0 < int(port) < 65536):
            raise UsageError(f"--ray-address must be HOST:PORT, ray://HOST:PORT or auto, got "
                             f"{address!r}")
        try:
            socket.create_connection((host, int(port)), timeout=RAY_CONNECT_TIMEOUT_S).close()
        except OSError as error:
            raise UsageError(f"--ray-address {address}: cannot connect within "
                             f"{RAY_CONNECT_TIMEOUT_S:g} s ({error})") from None
    os.environ.setdefault("RAY_gcs_server_port_wait_time_s", "1")
    try:
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    except Exception as error:  # Ray raises ConnectionError, RuntimeError, its own types...
        raise UsageError(f"--ray-address {address}: Ray did not connect "
                         f"({type(error).__name__}: {error})") from None
