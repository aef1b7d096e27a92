"""rclpy start-up and shutdown for every process of the package: one :func:`main` for
the nodes' console scripts (``sim_node``, ``scenario_node``, ``recorder_node``,
``player_node``, and ``ped-sim replay``), and the :class:`Session` under it that
``ped-sim run`` (ros/system.py) uses too.

Signals: while a session is open, SIGINT (Ctrl-C) and SIGTERM only set
``Session.stop``; the spin loop sees it between two callbacks and returns, so that no
callback is cut in half (a recording is always finalised, a step always completes),
and the node is destroyed and rclpy shut down in order. rclpy's own handlers are not
installed: they would shut the context down under a callback (the RCLError
tracebacks and exit code 1 of a busy node stopped with rclpy's handlers). A callback
that is still running :data:`GRACE_S` after the signal, or a second signal, is
interrupted (KeyboardInterrupt raised in it; the process still exits 0). A callback
stuck in compiled code that holds the GIL cannot be interrupted from Python: the
sessions of the simulation node and of ``ped-sim run`` also arm a
:class:`~ped_sim_ros.ros.watchdog.Deadline`, which ends the process
:data:`~ped_sim_ros.ros.watchdog.HARD_EXIT_S` after the signal.

Exit: a console script returns through :func:`exit_now` once its session is closed:
the streams are flushed and the process ends without the interpreter's teardown,
which costs 0.6-1.7 s after numba's kernels and a DDS participant (measured on the
shared 2-core machine; it alone broke the 2 s a launch system waits). Everything that
matters is done before: nodes destroyed, rclpy shut down, files closed.

DDS discovery: a session opened with ``loopback=True`` (the recorder, the player,
``ped-sim run``) keeps it on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set;
the simulation and scenario nodes follow the environment like every ROS node.
"""
from __future__ import annotations

import ctypes
import os
import re
import signal
import sys
import threading

import rclpy
from rclpy._rclpy_pybind11 import RCLError
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

#: How often a spin loop without a callback to run looks at the stop flag, s.
POLL_S = 0.1
#: Wall seconds a callback may still run after a stop signal before it is interrupted,
#: s [P]: callbacks last milliseconds (a physics tick at most TICK_BUDGET_S plus one
#: step and one frame: ~0.1 s at 10,000 walkers); the rest of the 2 s a launch system
#: waits is the orderly shutdown.
GRACE_S = 0.8


def init(args=None, *, private: bool = False, loopback: bool = False) -> rclpy.Context:
    """rclpy initialised without its signal handlers; the context. ``args``: the
    command line (``--ros-args ...``; None = sys.argv); ``private``: a context of its
    own (several runs in one process) instead of the default one; ``loopback``: DDS
    discovery on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE says otherwise."""
    if loopback:
        os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    ctx = rclpy.Context() if private else rclpy.get_default_context()
    rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    return ctx


class BadArguments(ValueError):
    """The ROS command line (``--ros-args ...``) that rcl could not parse; one line."""


def one_line(err: BaseException) -> str:
    """An rcl/rclpy error as one line: its first line without the C source locations
    (``..., at /project/src/rcl/arguments.c:352``)."""
    text = (str(err).splitlines() or [type(err).__name__])[0]
    return re.sub(r",? at \S+\.c(pp)?:\d+", "", text).strip()


class Session:
    """``with Session(args, ...) as ros``: rclpy initialised (:func:`init`, same
    arguments) and SIGINT/SIGTERM setting ``ros.stop`` until the block ends; then rclpy
    is shut down and the previous signal handlers are back. ``hard_exit``: the name the
    :class:`~ped_sim_ros.ros.watchdog.Deadline` gives in its last line (None: no
    deadline), ``hard_exit_code`` the status it exits with."""

    def __init__(self, args=None, *, private: bool = False, loopback: bool = False,
                 hard_exit: str | None = None, hard_exit_code: int = 0):
        self._init = dict(args=args, private=private, loopback=loopback)
        self.context: rclpy.Context | None = None
        self.stop = threading.Event()
        #: name of the first stop signal (SIGINT, SIGTERM), or None
        self.signal: str | None = None
        self._previous = {}
        self._spun_out = threading.Event()   # the spin loop returned after the stop
        self._hard_exit = (hard_exit, hard_exit_code)
        self.deadline = None

    def __enter__(self) -> Session:
        if threading.current_thread() is threading.main_thread():  # (Python's rule)
            for s in (signal.SIGINT, signal.SIGTERM):
                self._previous[s] = signal.signal(s, self._on_signal)
            if self._hard_exit[0] is not None:
                self.deadline = _deadline(*self._hard_exit)
        try:
            self.context = init(**self._init)
        except RCLError as e:       # rcl could not parse the command line
            self._restore()
            raise BadArguments(f"bad ROS arguments: {one_line(e)}") from None
        except BaseException:
            self._restore()
            raise
        return self

    def _on_signal(self, signum, _frame) -> None:
        if self.stop.is_set():      # a second signal, or the grace is over: stop now
            raise KeyboardInterrupt
        self.signal = signal.Signals(signum).name
        self.stop.set()
        threading.Thread(target=self._grace, name="stop grace", daemon=True).start()

    def _grace(self) -> None:
        """Interrupt the main thread if it has not left the spin loop after GRACE_S (a
        callback still running, or the node still being built)."""
        if not self._spun_out.wait(GRACE_S):
            # a real signal (not _thread.interrupt_main, which cannot wake a blocking
            # call): _on_signal runs again in the main thread and raises
            signal.pthread_kill(threading.main_thread().ident, signal.SIGINT)

    def __exit__(self, *exc) -> bool:
        try:
            rclpy.try_shutdown(context=self.context)
        finally:
            self._restore()
        return False

    def _restore(self) -> None:
        self._spun_out.set()            # nothing left to interrupt
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous = {}
        if self.deadline is not None:
            self.deadline.close()
            self.deadline = None

    def running(self) -> bool:
        """No stop signal yet and the context is up."""
        return not self.stop.is_set() and rclpy.ok(context=self.context)

    def spin(self, *nodes, until=lambda: None, poll_s: float = POLL_S):
        """Run the callbacks of ``nodes`` until a stop signal, the context's shutdown
        (then None) or until ``until()`` returns something other than None (then that)."""
        executor = SingleThreadedExecutor(context=self.context)
        for n in nodes:
            executor.add_node(n)
        self._spun_out.clear()
        try:
            while self.running():
                result = until()
                if result is not None:
                    return result
                executor.spin_once(timeout_sec=poll_s)
            return None
        finally:
            if self.stop.is_set():
                self._spun_out.set()
            for n in nodes:
                executor.remove_node(n)
            executor.shutdown(timeout_sec=1.0)


def _deadline(name: str, code: int):
    """An open :class:`~ped_sim_ros.ros.watchdog.Deadline`, or None (with a warning) if
    it cannot run here: the node works without, only a stuck step stops late."""
    try:
        from .watchdog import Deadline   # numba: only the processes that step
        return Deadline(name, code).open()
    except Exception as e:  # a libc without these symbols, an unwritable numba cache...
        print(f"{name}: warning: no stop deadline ({type(e).__name__}: {e}); a step "
              "stuck in compiled code delays the stop until it returns", file=sys.stderr)
        return None


def exit_now(rc: int):
    """End the process with status ``rc``: Python's and C's output buffers flushed, the
    interpreter's teardown skipped (module docstring). Only for a process's last act."""
    for f in (sys.stdout, sys.stderr):
        try:
            f.flush()
        except Exception:  # a closed or broken stream: nothing more to say
            pass
    try:
        ctypes.CDLL(None).fflush(None)   # rcutils logs through C stdio
    except Exception:  # not a libc that has it: the streams are line-buffered anyway
        pass
    os._exit(int(rc))


def main(prog: str, make_node, args=None, *, refused=(), refused_rc: int = 2,
         to=sys.stdout, run=None, loopback: bool = False, hard_exit: bool = False,
         process: bool = False) -> int:
    """A node's console script: init, build, spin, clean shutdown; the exit code.

    ``make_node()`` builds the node; if it raises one of ``refused`` (bad parameters,
    a file that cannot be read) the error is one line ``prog: error`` on ``to`` and the
    exit code ``refused_rc``. ``run(node, session)`` runs it and returns the exit code
    (default: spin until stopped, 0); the node is destroyed after it, whatever happens.
    A stop signal ends it with 0. ``hard_exit``: arm the session's Deadline (callbacks
    in compiled code). ``process``: this is the process's main (a console script):
    end it with :func:`exit_now` instead of returning.
    """
    rc = _main(prog, make_node, args, refused, refused_rc, to, run, loopback, hard_exit)
    if process:
        exit_now(rc)
    return rc


def _main(prog, make_node, args, refused, refused_rc, to, run, loopback, hard_exit) -> int:
    try:
        with Session(args, loopback=loopback, hard_exit=prog if hard_exit else None) as ros:
            try:
                node = make_node()
            except refused as e:
                print(f"{prog}: {e}", file=to)
                return refused_rc
            except ParameterException as e:   # -p / --params-file: wrong type or range
                print(f"{prog}: {one_line(e)}", file=to)
                return refused_rc
            try:
                return run(node, ros) if run is not None else (ros.spin(node) or 0)
            finally:
                node.destroy_node()
    except BadArguments as e:
        print(f"{prog}: {e}", file=to)
        return refused_rc
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
