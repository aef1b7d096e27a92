"""What a way-system run measures as it goes (a ``sim.post_step`` hook)."""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from ped_sim_ros.core.trail import TrailField


@njit(cache=True)
def _closest_pairs(pos, n, centres, rclip, contact):
    """Smallest distance between two walkers that are both farther than ``rclip`` from
    every entry, and the number of such pairs closer than ``contact``."""
    keep = np.ones(n, np.bool_)
    for i in range(n):
        for k in range(centres.shape[0]):
            if (pos[i, 0] - centres[k, 0]) ** 2 + (pos[i, 1] - centres[k, 1]) ** 2 \
                    < rclip * rclip:
                keep[i] = False
    dmin = np.inf
    close = 0
    for i in range(n):
        if not keep[i]:
            continue
        for j in range(i + 1, n):
            if not keep[j]:
                continue
            d = math.sqrt((pos[i, 0] - pos[j, 0]) ** 2 + (pos[i, 1] - pos[j, 1]) ** 2)
            if d < dmin:
                dmin = d
            if d < contact:
                close += 1
    return dmin, close


#: Body radius below which two walkers' centres count as a collision [P]: 0.2 m, the
#: shoulder half-width used by JuPedSim's social force agents and HM95's pictures.
CONTACT = 0.2


class TrailRecorder:
    """Measurements taken during a run (a ``sim.post_step`` hook).

    * ``mean_field``: V_tr averaged over samples every ``sample_s`` seconds from
      ``average_from`` on (the network is measured on it, not on one noisy frame);
    * ``on_trail``: per window of ``window_s``, the share of walker steps (outside the
      entry disks) taken where V_tr <= -threshold;
    * closest approach of two walkers outside the entry disks (``CONTACT``: collision);
    * mean speed outside the entry disks.
    """

    def __init__(self, trail: TrailField, entries, threshold: float, clip_radius: float,
                 average_from: float, sample_s: float = 1.0, window_s: float = 100.0):
        self.trail = trail
        self.entries = np.ascontiguousarray(np.asarray(entries, float).reshape(-1, 2))
        self.threshold = float(threshold)
        self.clip = float(clip_radius)
        self.average_from = float(average_from)
        self.sample_s = float(sample_s)
        self.window_s = float(window_s)
        self.sum_field = np.zeros(trail.shape)
        self.n_field = 0
        self.windows: dict[int, list] = {}
        self.dmin = math.inf
        self.close_steps = 0
        self.pair_steps = 0
        self.speed_sum = 0.0
        self.speed_n = 0
        self._next_sample = 0.0

    def attach(self, sim) -> "TrailRecorder":
        sim.post_step.append(self)
        return self

    def __call__(self, sim) -> None:
        st = sim.state
        n = st.n
        if n >= 2:
            d, c = _closest_pairs(st.raw("pos"), n, self.entries, self.clip, CONTACT)
            self.dmin = min(self.dmin, d)
            self.close_steps += c
        if sim.time + 1e-9 < self._next_sample:
            return
        self._next_sample += self.sample_s
        if n:
            pos = st.pos
            far = np.min(np.hypot(pos[:, None, 0] - self.entries[None, :, 0],
                                  pos[:, None, 1] - self.entries[None, :, 1]), 1) > self.clip
            if far.any():
                v = self.trail.values_at(pos[far])
                w = self.windows.setdefault(int(sim.time // self.window_s), [0, 0])
                w[0] += int(np.sum(v <= -self.threshold))
                w[1] += int(far.sum())
                sp = np.hypot(st.vel[far, 0], st.vel[far, 1])
                self.speed_sum += float(sp.sum())
                self.speed_n += len(sp)
        if sim.time >= self.average_from - 1e-9:
            self.sum_field += self.trail.field64()
            self.n_field += 1

    @property
    def mean_field(self) -> np.ndarray:
        return self.sum_field / max(self.n_field, 1)

    def on_trail_share(self) -> list[tuple[float, float]]:
        """[(window start s, share of sampled walker positions on trail cells)]."""
        return [(k * self.window_s, w[0] / w[1]) for k, w in sorted(self.windows.items())
                if w[1] > 0]

    @property
    def mean_speed(self) -> float:
        return self.speed_sum / self.speed_n if self.speed_n else math.nan
