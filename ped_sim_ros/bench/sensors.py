"""Section ``sensors``: what one robot's ``<robot>/scan`` (720 beams, 10 Hz) and
``<robot>/people`` cloud (10 Hz) cost the node in a crowd of 10,000 walkers, as share
of one core (issue 13's target: under 5 % each).

The world is core.sensors.bench_world: a square room at 0.5 walkers/m^2 (10,000
walkers, 141 m across), walled, with 1 m pillars every 10 m, the sensor in the middle;
ranges 10 m (an indoor lidar) and 30 m. Each case times what the node does per
message (ros/fleet.py, ``Sensors.sense``): the core computation (ray casting /
visibility, core/sensors.py) and the message (LaserScan built and serialized; the
people cloud encoded by ros/cdr.py). The best of ``repeats`` blocks is kept (other
processes on a shared machine only ever add time).
"""
from __future__ import annotations

import math
import time

import numpy as np

from ped_sim_ros.core.sensors import (LaserScanner, LaserSpec, PeopleDetector, PeopleSpec,
                                      bench_world)

RATE = 10.0     # Hz, both sensors


def _best_ms(fn, calls: int, repeats: int = 5) -> float:
    fn()                                      # compile (numba caches on disk)
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - t0) / calls * 1e3)
    return best


def bench_sensors(n: int = 10_000, ranges=(10.0, 30.0), calls: int = 40) -> list[dict]:
    from ped_sim_ros.ros import cdr
    from ped_sim_ros.ros import robot_msgs as rm
    segs, pos, vel, pose = bench_world(n, 0.5, seed=0)
    ids = np.arange(n, dtype=np.int64)
    rows = []
    for rmax in ranges:
        spec = LaserSpec(range_max=rmax)
        scanner = LaserScanner(spec, np.random.default_rng(0))
        people = PeopleDetector(PeopleSpec(range_max=rmax), np.random.default_rng(0))

        def scan():
            r, _ = scanner.scan(pose, segs, pos, vel)
            return cdr.serialize(rm.laser_scan(1, "r1/base_scan", spec, r))

        def cloud():
            seen = people.detect(pose, segs, pos, vel)
            return rm.people(1, "r1/base_scan", seen, ids[seen.rows])
        core_scan = _best_ms(lambda: scanner.scan(pose, segs, pos, vel), calls)
        core_people = _best_ms(lambda: people.detect(pose, segs, pos, vel), calls)
        seen = people.detect(pose, segs, pos, vel)
        r, hits = scanner.scan(pose, segs, pos, vel)
        for case, core_ms, fn, extra in (
                ("scan", core_scan, scan, {"beams": spec.n_beams,
                                           "beams_on_walkers": int((hits >= 0).sum())}),
                ("people", core_people, cloud, {"walkers_seen": len(seen.rows)})):
            ms = _best_ms(fn, calls)
            rows.append({"case": case, "walkers": n, "range_max_m": rmax, "rate_hz": RATE,
                         "core_ms": round(core_ms, 3), "with_message_ms": round(ms, 3),
                         "core_share_pct": round(ms * 1e-3 * RATE * 100.0, 2), **extra})
    return rows
