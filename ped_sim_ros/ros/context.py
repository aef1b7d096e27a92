"""rclpy start-up and shutdown for every process of the package: one :func:`main` for
the nodes' console scripts (``sim_node``, ``scenario_node``, ``recorder_node``,
``player_node``, and ``ped-sim replay``), and the :class:`Session` under it that
``ped-sim run`` (ros/system.py) uses too.

Signals: while a session is open, SIGINT (Ctrl-C) and SIGTERM only set
``Session.stop``; the spin loop sees it between two callbacks and returns, so that no
callback is cut in half (a recording is always finalised, a step always completes),
and the node is destroyed and rclpy shut down in order. rclpy's own handlers are not
installed: they would shut the context down under a callback.

DDS discovery: a session opened with ``loopback=True`` (the recorder, the player,
``ped-sim run``) keeps it on this machine unless ROS_AUTOMATIC_DISCOVERY_RANGE is set;
the simulation and scenario nodes follow the environment like every ROS node.
"""
from __future__ import annotations

import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

#: How often a spin loop without a callback to run looks at the stop flag, s.
POLL_S = 0.1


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


class Session:
    """``with Session(args, ...) as ros``: rclpy initialised (:func:`init`, same
    arguments) and SIGINT/SIGTERM setting ``ros.stop`` until the block ends; then rclpy
    is shut down and the previous signal handlers are back."""

    def __init__(self, args=None, *, private: bool = False, loopback: bool = False):
        self._init = dict(args=args, private=private, loopback=loopback)
        self.context: rclpy.Context | None = None
        self.stop = threading.Event()
        self._previous = {}

    def __enter__(self) -> Session:
        if threading.current_thread() is threading.main_thread():  # (Python's rule)
            for s in (signal.SIGINT, signal.SIGTERM):
                self._previous[s] = signal.signal(s, self._on_signal)
        try:
            self.context = init(**self._init)
        except BaseException:
            self._restore()
            raise
        return self

    def _on_signal(self, _signum, _frame) -> None:
        self.stop.set()

    def __exit__(self, *exc) -> bool:
        rclpy.try_shutdown(context=self.context)
        self._restore()
        return False

    def _restore(self) -> None:
        for s, h in self._previous.items():
            signal.signal(s, h)
        self._previous = {}

    def running(self) -> bool:
        """No stop signal yet and the context is up."""
        return not self.stop.is_set() and rclpy.ok(context=self.context)

    def spin(self, *nodes, until=lambda: None, poll_s: float = POLL_S):
        """Run the callbacks of ``nodes`` until a stop signal, the context's shutdown
        (then None) or until ``until()`` returns something other than None (then that)."""
        executor = SingleThreadedExecutor(context=self.context)
        for n in nodes:
            executor.add_node(n)
        try:
            while self.running():
                result = until()
                if result is not None:
                    return result
                executor.spin_once(timeout_sec=poll_s)
            return None
        finally:
            for n in nodes:
                executor.remove_node(n)
            executor.shutdown(timeout_sec=1.0)


def main(prog: str, make_node, args=None, *, refused=(), refused_rc: int = 2,
         to=sys.stdout, run=None, loopback: bool = False) -> int:
    """A node's console script: init, build, spin, clean shutdown; the exit code.

    ``make_node()`` builds the node; if it raises one of ``refused`` (bad parameters,
    a file that cannot be read) the error is one line ``prog: error`` on ``to`` and the
    exit code ``refused_rc``. ``run(node, session)`` runs it and returns the exit code
    (default: spin until stopped, 0); the node is destroyed after it, whatever happens.
    """
    try:
        with Session(args, loopback=loopback) as ros:
            try:
                node = make_node()
            except refused as e:
                print(f"{prog}: {e}", file=to)
                return refused_rc
            try:
                return run(node, ros) if run is not None else (ros.spin(node) or 0)
            finally:
                node.destroy_node()
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
