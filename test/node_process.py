"""A node (or any command) run as a child process with its output in a log file, as
the ROS tests start them: unbuffered, uncoloured logging, so that the log can be
polled for a line; stopped by a signal as a launch system does."""
from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest


def node_env(**extra: str) -> dict:
    """The environment of a node under test: ours (conftest's ROS settings) with its
    logging unbuffered and uncoloured, plus ``extra``."""
    return dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_LOGGING_BUFFERED_STREAM="0",
                RCUTILS_COLORIZED_OUTPUT="0", **extra)


def discovery_range_seen(probe: str, env: str | None, timeout: float) -> str:
    """Run ``probe`` (Python source that prints "RANGE <value>" where an entry point
    would start rcl, then stops) with ROS_AUTOMATIC_DISCOVERY_RANGE set to ``env``
    (None: unset), at most ``timeout`` s; its output, for the test to look for the range
    it saw."""
    environ = {k: v for k, v in os.environ.items() if k != "ROS_AUTOMATIC_DISCOVERY_RANGE"}
    if env is not None:
        environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env
    proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=timeout, env=environ)
    return proc.stdout + proc.stderr


class NodeProcess:
    """``cmd`` started with its stdout and stderr in ``log_path``. ``what`` names it in
    failures; ``timeout`` is the default wait for a log line."""

    def __init__(self, cmd: list[str], log_path, what: str = "", timeout: float = 90.0,
                 env: dict | None = None):
        self.what = what or " ".join(cmd[:3])
        self.timeout = timeout
        self.log_path = str(log_path)
        self._log = open(self.log_path, "w")
        self.p = subprocess.Popen(cmd, stdout=self._log, stderr=subprocess.STDOUT,
                                  env=env if env is not None else node_env())

    def log(self) -> str:
        with open(self.log_path, errors="replace") as f:
            return f.read()

    def wait_log(self, text: str, timeout: float | None = None) -> str:
        """Poll the log until it holds ``text`` (returns the log); fail if the process
        exits first or after ``timeout`` s."""
        timeout = self.timeout if timeout is None else timeout
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            out = self.log()
            if text in out:
                return out
            if self.p.poll() is not None:
                pytest.fail(f"{self.what}: exited ({self.p.returncode}) before logging "
                            f"{text!r}:\n{out}")
            time.sleep(0.05)   # polling a file for an event, with a deadline
        pytest.fail(f"{self.what}: {text!r} not logged within {timeout} s:\n{self.log()}")

    def signal(self, sig, timeout: float) -> tuple[int, bool]:
        """Send ``sig`` and wait up to ``timeout`` s: (exit status, whether it had to be
        killed). The log file is closed."""
        self.p.send_signal(sig)
        killed = False
        try:
            rc = self.p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.p.kill()
            rc = self.p.wait()
            killed = True
        self._log.close()
        return rc, killed

    def kill(self) -> None:
        if self.p.poll() is None:
            self.p.kill()
            self.p.wait()
        self._log.close()
