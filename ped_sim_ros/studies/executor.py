"""Where a study's independent seeded runs go: local worker processes or a Dask cluster.

Every experiment and sweep (``ped-sim experiment``, ``ped-sim sweep-d``, the parameter
search, the trail sweeps) hands its runs to one ``Executor`` and gets the results back
in submission order, so the numbers do not depend on where the runs went:

* by default, ``PED_SIM_JOBS`` (default: all CPUs) local worker processes, nothing to
  start; with one worker (or one run) everything runs in this process;
* with ``scheduler="tcp://HOST:8786"`` (``--scheduler``) or the environment variable
  ``DASK_SCHEDULER_ADDRESS``, the workers of that Dask distributed cluster
  (``pip install -e .[cluster]``; start workers with ``--nthreads 1`` and as many
  processes as cores). Each worker process must import this package (the same
  install on every machine).

One numba thread per run: runs go side by side, so each should use one thread or the
processes fight for the cores (and a run gives the same numbers wherever it goes).
NUMBA_NUM_THREADS is read when numba is imported, so the local workers are *spawned*
(a fresh interpreter that imports numba anew) with the variable set for them only:
the calling process keeps its own threads and its environment is restored (a changed
NUMBA_NUM_THREADS in a process whose threads already run makes numba refuse to
launch parallel kernels). On a cluster each task sets its thread's numba threads to 1.
"""
from __future__ import annotations

import contextlib
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor, as_completed

import numba

from ped_sim_ros.studies.progress import Progress

#: Environment variable naming the scheduler when no ``scheduler`` is given.
SCHEDULER_ENV = "DASK_SCHEDULER_ADDRESS"


class ExecutorError(RuntimeError):
    """The cluster cannot be used (dask missing, scheduler unreachable): one line."""


def local_workers() -> int:
    """``PED_SIM_JOBS`` worker processes, default (unset, 0 or not a number) all CPUs."""
    try:
        return max(1, int(os.environ.get("PED_SIM_JOBS", "0")) or (os.cpu_count() or 1))
    except ValueError:
        return os.cpu_count() or 1


def pool_map(fn, jobs, workers: int, on_done=None) -> list:
    """``[fn(j) for j in jobs]`` in ``workers`` spawned processes (fn must be importable).

    ``on_done(k)`` is called after each finished run with the number finished so far."""
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        out = []
        for j in jobs:
            out.append(fn(j))
            if on_done:
                on_done(len(out))
        return out
    old = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=ctx) as ex:
            futures = [ex.submit(fn, j) for j in jobs]  # workers start here, env set
            _restore_numba_threads(old)
            old = False
            for k, _ in enumerate(as_completed(futures), 1):
                if on_done:
                    on_done(k)
            return [f.result() for f in futures]
    finally:
        if old is not False:
            _restore_numba_threads(old)


def _restore_numba_threads(old: str | None) -> None:
    if old is None:
        os.environ.pop("NUMBA_NUM_THREADS", None)
    else:
        os.environ["NUMBA_NUM_THREADS"] = old


def _one_thread(fn, job):
    """A cluster task: ``fn(job)`` with one numba thread, as in a local worker."""
    numba.set_num_threads(1)
    return fn(job)


def _apply(job):
    """``fn(**kwargs)`` for a job ``(fn, kwargs)`` (see ``Executor.calls``)."""
    fn, kwargs = job
    return fn(**kwargs)


class Executor:
    """Runs independent jobs locally or on a Dask cluster; results in submission order.

    ``scheduler``: address of a Dask scheduler, default ``$DASK_SCHEDULER_ADDRESS``;
    none: local processes. ``workers``: local worker processes (default
    ``local_workers()``). ``progress``: a bar per ``map`` on a terminal. Use as a
    context manager (or call ``close``) to disconnect from the cluster.
    """

    def __init__(self, scheduler: str | None = None, workers: int | None = None,
                 progress: bool = True):
        self.scheduler = scheduler or os.environ.get(SCHEDULER_ENV) or None
        self.workers = local_workers() if workers is None else int(workers)
        self.progress = progress
        self._client = None
        if self.scheduler:
            self._client = _connect(self.scheduler)

    def __enter__(self) -> "Executor":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def close(self) -> None:
        if self._client is not None:
            self._client.close()
            self._client = None

    def map(self, fn, jobs, label: str = "runs") -> list:
        """``[fn(j) for j in jobs]``; ``fn`` a module-level function (it is pickled)."""
        jobs = list(jobs)
        bar = Progress(len(jobs), label, unit="runs", rate_unit=" runs/s") \
            if self.progress and jobs else None
        try:
            if self._client is None:
                return pool_map(fn, jobs, self.workers, bar.update if bar else None)
            return self._cluster_map(fn, jobs, bar)
        finally:
            if bar:
                bar.close()

    def calls(self, fn, kwargs_list, label: str = "runs") -> list:
        """``[fn(**kw) for kw in kwargs_list]``, like ``map``."""
        return self.map(_apply, [(fn, kw) for kw in kwargs_list], label)

    def _cluster_map(self, fn, jobs, bar) -> list:
        # pure=False: run every job as given (dask would otherwise hash the arguments
        # and hand equal-looking jobs one shared result)
        futures = [self._client.submit(_one_thread, fn, j, pure=False) for j in jobs]
        out = []
        for f in futures:             # in submission order; the bar counts the same way
            out.append(f.result())
            if bar:
                bar.update(len(out))
        return out


def _connect(address: str):
    """A ``distributed.Client`` on ``address``, or ExecutorError saying why not."""
    try:  # optional dependency: the extra [cluster]
        from distributed import Client
        from distributed.comm.addressing import parse_address, parse_host_port
    except ImportError:
        raise ExecutorError(f"scheduler {address}: the Dask cluster needs dask and "
                            "distributed (pip install -e .[cluster])") from None
    try:
        parse_host_port(parse_address(address)[1])   # before a Client exists to clean up
        return Client(address, timeout="10s", set_as_default=False)
    except (OSError, TimeoutError, ValueError) as e:
        raise ExecutorError(f"scheduler {address}: cannot connect ({e})") from None


@contextlib.contextmanager
def opened(executor: Executor | None):
    """``executor`` as it is, or (None) a default ``Executor()`` closed afterwards."""
    if executor is not None:
        yield executor
        return
    with Executor() as ex:
        yield ex
