"""Worker processes for sweeps and experiments: one numba thread each.

Cases run side by side in processes; each should then use one numba thread, or the
processes fight for the cores. NUMBA_NUM_THREADS is read when numba is imported, so
the workers are *spawned* (a fresh interpreter that imports numba anew) with the
variable set for them only: the calling process keeps its own threads and its
environment is restored (a changed NUMBA_NUM_THREADS in a process whose threads already
run makes numba refuse to launch parallel kernels).
"""
from __future__ import annotations

import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor


def pool_map(fn, jobs, workers: int) -> list:
    """``[fn(j) for j in jobs]`` in ``workers`` spawned processes (fn must be importable)."""
    jobs = list(jobs)
    if workers <= 1 or len(jobs) <= 1:
        return [fn(j) for j in jobs]
    old = os.environ.get("NUMBA_NUM_THREADS")
    os.environ["NUMBA_NUM_THREADS"] = "1"
    try:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(min(workers, len(jobs)), mp_context=ctx) as ex:
            futures = [ex.submit(fn, j) for j in jobs]  # workers start here, env set
            if old is None:
                os.environ.pop("NUMBA_NUM_THREADS", None)
            else:
                os.environ["NUMBA_NUM_THREADS"] = old
            old = False
            return [f.result() for f in futures]
    finally:
        if old is not False:
            if old is None:
                os.environ.pop("NUMBA_NUM_THREADS", None)
            else:
                os.environ["NUMBA_NUM_THREADS"] = old
