"""A one-line progress bar on a terminal: ``ped-sim run`` (sim seconds) and the studies'
executor (runs done)."""
from __future__ import annotations

import sys
import time


class Progress:
    """A one-line progress bar on a terminal (silent when the stream is not a TTY).

    ``unit`` names what ``done`` and ``total`` count and ``rate_unit`` the rate after
    it: sim seconds and "x real time" by default (``ped-sim run``), runs and "runs/s"
    for a study.
    """

    def __init__(self, total: float, label: str = "sim", stream=None, unit: str = "s",
                 rate_unit: str = "x real time"):
        self.total = max(total, 1e-9)
        self.label = label
        self.unit = unit
        self.rate_unit = rate_unit
        self.stream = stream = stream if stream is not None else sys.stderr
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.t0 = time.perf_counter()
        self.last = 0.0

    def update(self, done: float, extra: str = "") -> None:
        if not self.tty:
            return
        now = time.perf_counter()
        if now - self.last < 0.1 and done < self.total:
            return
        self.last = now
        frac = min(1.0, done / self.total)
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        rate = done / max(now - self.t0, 1e-9)
        count = f"{done:7d}" if isinstance(done, int) else f"{done:7.1f}"
        self.stream.write(f"\r{self.label} [{bar}] {count}/{self.total:.0f} {self.unit} "
                          f"({rate:5.1f}{self.rate_unit}) {extra}   ")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
