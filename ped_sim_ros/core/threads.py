"""How a step is spread over the cores: one Python function, two compilations.

Every per-step kernel of the core (the ellipse lists of ``neighbours``, the pair kernel
of ``forces``, the integrator of ``integrate``, the walker sort of ``state``) is written
once as a loop over *chunks* of rows, ``for t in prange(nchunk)``; ``twins`` compiles it
twice, with ``parallel=True`` (the chunks run on numba's threads) and without (the same
loop on the calling thread). Both compilations run the same arithmetic on the same rows
in the same order inside each row, so one thread and two give the same results bit for
bit (test_kernel checks it); only the order in which chunks finish differs.

Rules the kernels follow so that this holds:

* a chunk writes only its own rows (or, in the list build, its own slots, found by a
  prefix sum over chunks in chunk order), never a shared accumulator;
* a reduction across chunks (a count, a maximum) is integer, or is combined in chunk
  order after the parallel loop;
* no row's result depends on how the rows were split into chunks.

``chunk(t, nchunk, n)`` gives the bounds of chunk t; ``thread_chunks`` how many chunks a
loop over n rows uses; ``pick`` the compilation and the chunks for a loop.
"""
from __future__ import annotations

import types

from numba import njit

#: Rows per chunk below which a loop is not split further: a chunk must amortise the
#: hand-over to a thread (a few microseconds on an idle machine, up to a time slice of
#: the scheduler on a busy one, when the other thread waits for its core).
MIN_ROWS_PER_CHUNK = 256
#: The same for light loops (a few ns per row: desired directions, arrivals, the
#: gathers of the sort, the prefix sums over cells), which a thread hand-over only pays
#: for from tens of thousands of rows on.
MIN_ROWS_LIGHT = 16384


def twins(f, cache: bool = True, **options):
    """(parallel, serial) compilations of the plain function ``f``.

    numba's on-disk cache is keyed by the function's qualified name and line, so the two
    compilations get names of their own (``<name>_parallel``, ``<name>_serial``), or the
    second would overwrite the first's cache entry."""
    out = []
    for tag, par in (("parallel", True), ("serial", False)):
        name = f"{f.__name__}_{tag}"
        g = types.FunctionType(f.__code__.replace(co_name=name, co_qualname=name),
                               f.__globals__, name, f.__defaults__, f.__closure__)
        g.__qualname__ = name
        g.__doc__ = f.__doc__
        g.__module__ = f.__module__
        out.append(njit(parallel=par, cache=cache, **options)(g))
    return tuple(out)


@njit(cache=True, inline="always")
def chunk(t, nchunk, n):
    """Bounds [lo, hi) of chunk t of nchunk equal chunks of n rows."""
    return (t * n) // nchunk, ((t + 1) * n) // nchunk


def thread_chunks(n: int, threads: int, per_thread: int = 8,
                  min_rows: int = MIN_ROWS_PER_CHUNK) -> int:
    """Chunks for a loop over n rows on ``threads`` threads: ``per_thread`` chunks each,
    none smaller than ``min_rows`` rows; 1 (no thread hand-over) for small loops."""
    if threads <= 1:
        return 1
    return int(max(1, min(threads * per_thread, n // min_rows)))


def pick(pair: tuple, n: int, threads: int, light: bool = False):
    """(compiled function, chunks) for a loop over n rows: the parallel twin of ``pair``
    (``twins``) with ``thread_chunks`` chunks, or the serial one with one chunk where
    the loop is too small to split (``light``: a few ns per row)."""
    if light:
        nchunk = thread_chunks(n, threads, per_thread=1, min_rows=MIN_ROWS_LIGHT)
    else:
        nchunk = thread_chunks(n, threads)
    return (pair[0] if nchunk > 1 else pair[1]), nchunk
