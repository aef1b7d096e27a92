"""A stop deadline that holds while the main thread holds the GIL.

A stop signal (SIGINT, SIGTERM) only sets a flag (ros/context.py): the spin loop sees
it between two callbacks. A callback that runs for seconds in compiled code that holds
the GIL (one physics step of a crowd far too dense for its world is a single numba
call) would keep the process alive for as long: Python runs its signal handlers, and
any other Python thread, only when that call returns. Measured on the shared 2-core
machine: a node stepping 200,000 walkers in a 20 x 10 m world ignored SIGTERM for
more than 20 s.

:class:`Deadline` is a thread that needs no GIL: it runs a numba function compiled with
``nogil=True`` that calls libc directly. Python's C-level signal handler writes the
signal's number to a pipe (``signal.set_wakeup_fd``) the moment the signal arrives,
GIL or not; the thread blocks in ``read`` on that pipe, and after a SIGINT or SIGTERM
it gives the process :data:`HARD_EXIT_S` to finish on its own, then writes one line to
stderr and ends the process with ``_exit`` (no Python, no GIL). :meth:`Deadline.close`
(the orderly shutdown is done) disarms it.

Only for processes whose callbacks run long compiled code (the simulation node,
``ped-sim run``); the others' callbacks are Python, which a Python thread interrupts
(ros/context.py). The function is cached like the kernels of the core (numba
``cache=True``), so a process pays for loading it, not for compiling it.
"""
from __future__ import annotations

import os
import signal
import threading
import time

import numpy as np
from numba import njit, types
from numba.core import cgutils
from numba.extending import intrinsic

#: Wall seconds from the stop signal to the forced exit, s [P]: past the 2 s a launch
#: system or a user waits before killing (issue 11), minus the time an orderly
#: shutdown normally takes (0.05-0.2 s measured at 10,000 walkers), with margin.
HARD_EXIT_S = 1.3
#: How often the deadline thread looks whether the process has finished, s [P].
TICK_S = 0.01
#: Longest wait for the thread to start (compiling the function the first time after
#: an install takes ~3 s on the shared machine; loading it from the cache ~0.1 s), s [P].
OPEN_TIMEOUT_S = 30.0

_read = types.ExternalFunction("read", types.intp(types.intc, types.voidptr, types.uintp))
_write = types.ExternalFunction("write", types.intp(types.intc, types.voidptr, types.uintp))
_usleep = types.ExternalFunction("usleep", types.intc(types.uintc))
_clock_gettime = types.ExternalFunction("clock_gettime", types.intc(types.intc, types.voidptr))
#: CLOCK_MONOTONIC of Linux (time.CLOCK_MONOTONIC)
_MONOTONIC = 1
_exit = types.ExternalFunction("_exit", types.void(types.intc))


@intrinsic
def _address(typingctx, array):
    """The data pointer of a numpy array, as ``void *`` (for libc's read and write)."""
    def codegen(context, builder, signature, args):
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.bitcast(ary.data, cgutils.voidptr_t)
    return types.voidptr(array), codegen


@njit(nogil=True, cache=True)
def _now_ns(ts) -> int:  # pragma: no cover - numba
    _clock_gettime(_MONOTONIC, _address(ts))
    return ts[0] * 1_000_000_000 + ts[1]


@njit(nogil=True, cache=True)
def _watch(fd, state, message, signals, wait_ns, tick_us):  # pragma: no cover - numba
    """Block on ``fd`` (the wakeup pipe); after one of ``signals`` wait up to
    ``wait_ns`` (monotonic clock) for ``state[0]`` (done) to become non-zero, looking
    every ``tick_us``, else write ``message`` to stderr and ``_exit(state[1])``. Returns
    when done, or when the pipe is closed. ``state[2]`` = 1 says the thread is here,
    outside the GIL."""
    buf = np.zeros(1, np.uint8)
    ts = np.zeros(2, np.int64)          # struct timespec on 64-bit Linux
    state[2] = 1
    while True:
        n = _read(fd, _address(buf), np.uint64(1))
        if n == 0:
            return 0                    # closed: the process stops on its own
        if n < 0:
            continue                    # EINTR (the signal hit this thread): read again
        if state[0] != 0:
            return 0
        hit = False
        for s in signals:
            if buf[0] == s:
                hit = True
        if not hit:
            continue
        end = _now_ns(ts) + wait_ns
        while _now_ns(ts) < end:
            _usleep(tick_us)
            if state[0] != 0:
                return 0
        _write(2, _address(message), np.uint64(message.size))
        _exit(np.int32(state[1]))


class Deadline:
    """``Deadline(name, exit_code)``: from :meth:`open` on, a SIGINT or SIGTERM ends the
    process after :data:`HARD_EXIT_S` unless :meth:`close` came first. Open and close
    from the main thread (``signal.set_wakeup_fd``'s rule)."""

    def __init__(self, name: str, exit_code: int = 0, hard_exit_s: float = HARD_EXIT_S):
        self.name = name
        self.hard_exit_s = hard_exit_s
        self._state = np.array([0, exit_code, 0], np.int64)  # done, exit code, running
        self._message = np.frombuffer(
            (f"{name}: still busy in a callback {hard_exit_s:g} s after the stop signal; "
             "exiting without finishing it\n").encode(), np.uint8).copy()
        self._signals = np.array([signal.SIGINT, signal.SIGTERM], np.uint8)
        self._pipe: tuple[int, int] | None = None
        self._previous_fd = -1
        self._thread: threading.Thread | None = None

    def set_exit_code(self, code: int) -> None:
        """The status of a forced exit (e.g. 1 once a recording could not be finalised)."""
        self._state[1] = int(code)

    def open(self) -> Deadline:
        """Arm. Returns once the thread runs outside the GIL: a thread still waiting for
        the GIL would wait for as long as the main thread holds it."""
        r, w = os.pipe()
        os.set_blocking(w, False)       # set_wakeup_fd's rule: the C handler never blocks
        self._pipe = (r, w)
        self._previous_fd = signal.set_wakeup_fd(w, warn_on_full_buffer=False)
        self._thread = threading.Thread(
            target=_watch, name=f"{self.name} stop deadline", daemon=True,
            args=(r, self._state, self._message, self._signals, int(self.hard_exit_s * 1e9),
                  int(TICK_S * 1e6)))
        self._thread.start()
        deadline = time.monotonic() + OPEN_TIMEOUT_S
        while self._state[2] == 0 and self._thread.is_alive() \
                and time.monotonic() < deadline:
            time.sleep(TICK_S)          # let the thread load the (cached) function
        return self

    def close(self) -> None:
        """Disarm: the process stops on its own (idempotent)."""
        if self._pipe is None:
            return
        self._state[0] = 1
        signal.set_wakeup_fd(self._previous_fd)
        r, w = self._pipe
        self._pipe = None
        os.close(w)                     # the thread's read returns 0: it ends
        if self._thread is not None:
            self._thread.join(timeout=2 * TICK_S + 1.0)
            if self._thread.is_alive():
                return                  # (never seen) leave r open: it would spin on EBADF
        os.close(r)
