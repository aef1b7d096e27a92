"""Section ``record``: what recording costs through McapWriter (ros/mcap/writer.py).

A crowd of walkers on smooth random paths is encoded as PoseArray + PointCloud2 (the
numpy CDR encoders of :mod:`ped_sim_ros.ros.cdr`, untimed) and written as the
in-process tap writes it; the writer's CPU time and the file size are measured.
"""
from __future__ import annotations

import os
import tempfile
import time

import numpy as np
from rclpy.qos import QoSProfile

from ped_sim_ros.ros import cdr
from ped_sim_ros.ros.mcap.format import NS
from ped_sim_ros.ros.mcap.info import read_info
from ped_sim_ros.ros.mcap.writer import McapWriter


def _bench_frames(n_walkers: int, seed: int):
    """Walker states (xy, vxy, yaw, ids) advancing along smooth paths, for the bench."""
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0.0, 100.0, (n_walkers, 2))
    speed = rng.normal(1.34, 0.26, n_walkers)          # Helbing & Molnar 1995, v0 ~ N(1.34, 0.26)
    heading = rng.uniform(-np.pi, np.pi, n_walkers)
    ids = np.arange(n_walkers, dtype=np.int64)
    return rng, xy, speed, heading, ids


def bench_record(n_walkers: int = 10000, rate_hz: float = 20.0, sim_seconds: float = 60.0,
                 path: str | None = None, compression: str = "zstd",
                 chunk_size: int = 1 << 20, seed: int = 0) -> dict:
    """Record PoseArray + PointCloud2 of ``n_walkers`` at ``rate_hz`` for
    ``sim_seconds`` of sim time through :class:`McapWriter` (as the in-process tap).

    The messages are built with ped_sim_ros.ros.cdr (numpy CDR encoders) outside the
    timed part; only ``McapWriter.write`` (serialising, chunking, zstd, disk writes)
    and ``close`` are timed, in process CPU time (all threads). Returns
    {n_walkers, rate_hz, sim_seconds, messages_given, messages_written, drops,
    cpu_s, cpu_per_sim_s (cores needed to record in real time), wall_s,
    file_bytes, mb_per_sim_minute, raw_mb_per_sim_minute, compression_ratio,
    chunk_count}.
    """
    rng, xy, speed, heading, ids = _bench_frames(n_walkers, seed)
    dt = 1.0 / rate_hz
    steps = int(round(sim_seconds * rate_hz))
    tmpdir = None
    if path is None:
        tmpdir = tempfile.mkdtemp(prefix="ped_sim_bench_")
        path = os.path.join(tmpdir, "bench.mcap")
    given = 0
    raw = 0
    cpu = 0.0
    wall = 0.0
    try:
        w = McapWriter(path, chunk_size=chunk_size, compression=compression,
                       time_source="sim")
        w.add_topic("/pedestrians", "geometry_msgs/msg/PoseArray", QoSProfile(depth=10))
        w.add_topic("/pedestrians/cloud", "sensor_msgs/msg/PointCloud2", QoSProfile(depth=10))
        for k in range(steps):
            heading += rng.normal(0.0, 0.05, n_walkers)
            vxy = np.stack([speed * np.cos(heading), speed * np.sin(heading)], axis=1)
            xy += vxy * dt
            t_ns = int(round(k * dt * NS))
            stamp = (t_ns // NS, t_ns % NS)
            pa = cdr.pose_array(stamp, "map", xy, heading)
            pc = cdr.pointcloud2(stamp, "map", xy, vxy, ids)
            c0, w0 = time.process_time(), time.perf_counter()
            w.write("/pedestrians", pa, t_ns)
            w.write("/pedestrians/cloud", pc, t_ns)
            cpu += time.process_time() - c0
            wall += time.perf_counter() - w0
            given += 2
            raw += len(pa) + len(pc)
        c0, w0 = time.process_time(), time.perf_counter()
        w.close()
        cpu += time.process_time() - c0
        wall += time.perf_counter() - w0
        written = w.message_count
        info = read_info(path)
        size = os.path.getsize(path)
    finally:
        if tmpdir is not None:
            for name in os.listdir(tmpdir):
                os.unlink(os.path.join(tmpdir, name))
            os.rmdir(tmpdir)
    minutes = sim_seconds / 60.0
    return {"n_walkers": n_walkers, "rate_hz": rate_hz, "sim_seconds": sim_seconds,
            "compression": compression, "messages_given": given,
            "messages_written": written, "messages_in_file": info["message_count"],
            "drops": given - info["message_count"], "cpu_s": cpu,
            "cpu_per_sim_s": cpu / sim_seconds, "wall_s": wall,
            "file_bytes": size, "mb_per_sim_minute": size / 1e6 / minutes,
            "raw_mb_per_sim_minute": raw / 1e6 / minutes,
            "compression_ratio": raw / size if size else float("nan"),
            "chunk_count": info["chunk_count"]}


def bench_recorder(quick: bool = False) -> list[dict]:
    """The section's rows: ``bench_record`` of 10,000 walkers at 20 Hz for 60 s of sim
    time (10 s with ``quick``)."""
    return [bench_record(sim_seconds=10 if quick else 60)]
