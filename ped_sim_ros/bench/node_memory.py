"""The memory a simulation node needs per walker and per map cell: the numbers behind
the simulation node section of scenario/limits.py (NODE_WALKER_BYTES, SET_MAP_CELL_BYTES).

``python -m ped_sim_ros.bench.node_memory [walkers|maps|all]`` starts ``sim_node`` in a
process of its own for each case, with a raw subscriber to its crowd topics (so every
message is encoded and sent, as for a real consumer), makes the request and reads the
node's peak resident memory (VmHWM of /proc/PID/status) before and after. Per walker:
the slope between two crowd sizes (so the node's base drops out); per map cell: a
set_map grid of each pattern (all free, rooms, random noise) over the peak before it.
Prints one JSON line per case. Takes minutes and gigabytes: not part of ``ped-sim
bench``.
"""
from __future__ import annotations

import array
import json
import os
import subprocess
import sys
import time

import numpy as np


def _status(pid: int) -> dict:
    out = {}
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(("VmHWM", "VmRSS")):
                out[line.split(":")[0]] = int(line.split()[1]) * 1024
    return out


class _Node:
    """A sim_node process and a client node (rclpy) calling it."""

    def __init__(self, *params: str):
        import rclpy
        from geometry_msgs.msg import PoseArray
        from sensor_msgs.msg import PointCloud2
        from visualization_msgs.msg import MarkerArray

        from ped_sim_ros.ros import context
        args = [sys.executable, "-m", "ped_sim_ros.ros.sim_node", "--ros-args"]
        for p in params:
            args += ["-p", p]
        self.log = open(os.devnull, "w")
        self.proc = subprocess.Popen(args, stdout=self.log, stderr=subprocess.STDOUT)
        self.ctx = context.init([], private=True, loopback=True)
        self.node = rclpy.create_node(f"node_memory_{os.getpid()}", context=self.ctx)
        self.got = 0
        for typ, topic in ((PoseArray, "pedestrians"), (PointCloud2, "pedestrians_cloud"),
                           (MarkerArray, "pedestrian_markers")):
            self.node.create_subscription(typ, topic, self._count, 10, raw=True)
        from rclpy.executors import SingleThreadedExecutor
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)

    def ready(self) -> None:
        """Wait for the node's services (it is up, its world built), then 2 s more."""
        from std_srvs.srv import Trigger
        cli = self.node.create_client(Trigger, "reset")
        if not cli.wait_for_service(timeout_sec=120.0):
            raise RuntimeError("the node did not come up")
        self.spin(2.0)

    def _count(self, data) -> None:
        self.got += 1

    def call(self, srv_type, name: str, request, timeout: float = 600.0):
        cli = self.node.create_client(srv_type, name)
        if not cli.wait_for_service(timeout_sec=120.0):
            raise RuntimeError(f"{name} not available")
        fut = cli.call_async(request)
        deadline = time.monotonic() + timeout
        while not fut.done() and time.monotonic() < deadline:
            self.ex.spin_once(timeout_sec=0.05)
        return fut.result()

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.ex.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        import rclpy
        self.proc.send_signal(2)
        try:
            self.proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.ctx)
        self.log.close()


def walkers(counts=(1, 50_000, 100_000)) -> dict:
    """Peak memory of a node with ``counts`` walkers in an open 1 km^2 world, published
    to a raw subscriber for 10 s; the slope per walker between the two largest crowds
    and from one walker to the largest."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    peaks = {}
    for n in counts:
        # map_resolution 1 m: the map topic's raster of the open world stays small
        node = _Node("world.bounds:=[0.0, 0.0, 1000.0, 1000.0]", "real_time_factor:=1.0",
                     "map_resolution:=1.0")
        try:
            node.ready()
            before = _status(node.proc.pid)["VmHWM"]
            req = SetParameters.Request()
            item = json.dumps({"source": {"rect": [0, 0, 1000, 1000]}, "count": n,
                               "goal": {"rect": [990, 0, 1000, 1000]}})
            req.parameters = [Parameter("w", value=item).to_parameter_msg()]
            t = time.perf_counter()
            res = node.call(SetParameters, "spawn", req).results[0]
            took = time.perf_counter() - t
            node.spin(10.0)
            after = _status(node.proc.pid)["VmHWM"]
            peaks[n] = after
            print(json.dumps({"case": "walkers", "walkers": n, "spawn_ok": res.successful,
                              "spawn_s": round(took, 3), "frames_received": node.got,
                              "peak_before_MiB": before >> 20, "peak_MiB": after >> 20,
                              "rss_MiB": _status(node.proc.pid)["VmRSS"] >> 20}),
                  flush=True)
        finally:
            node.close()
    a, b, c = counts[0], counts[-2], counts[-1]
    slope = (peaks[c] - peaks[b]) / (c - b)
    whole = (peaks[c] - peaks[a]) / (c - a)
    print(json.dumps({"case": "walkers", "bytes_per_walker": round(slope),
                      "bytes_per_walker_from_one": round(whole)}), flush=True)
    return {"bytes_per_walker": slope, "bytes_per_walker_from_one": whole}


def _pattern(kind: str, w: int, h: int) -> np.ndarray:
    g = np.zeros((h, w), np.int8)
    if kind == "rooms":            # walls every 100 cells with doors
        g[::100, :] = 100
        g[:, ::100] = 100
        g[50::100, ::100] = 0
        g[::100, 50::100] = 0
    elif kind == "noise":          # 5 % of the cells blocked at random
        g[np.random.default_rng(0).random((h, w)) < 0.05] = 100
    return g


def maps(side: int = 4000, kinds=("free", "rooms", "noise")) -> dict:
    """Peak memory of a node taking a ``side`` x ``side`` grid (0.05 m cells) of each
    pattern by set_map; bytes per cell over the peak before the request."""
    from nav_msgs.srv import SetMap
    out = {}
    for kind in kinds:
        node = _Node("world.bounds:=[0.0, 0.0, 20.0, 10.0]")
        try:
            node.ready()
            before = _status(node.proc.pid)["VmHWM"]
            req = SetMap.Request()
            req.map.header.frame_id = "map"
            req.map.info.width = req.map.info.height = side
            req.map.info.resolution = 0.05
            req.map.info.origin.orientation.w = 1.0
            grid = _pattern(kind, side, side)
            req.map.data = array.array("b", grid.tobytes())
            edges = int(np.count_nonzero(grid[:, 1:] != grid[:, :-1])
                        + np.count_nonzero(grid[1:] != grid[:-1]))
            t = time.perf_counter()
            ok = node.call(SetMap, "set_map", req).success
            took = time.perf_counter() - t
            node.spin(2.0)
            after = _status(node.proc.pid)["VmHWM"]
            cells = side * side
            out[kind] = (after - before) / cells
            print(json.dumps({"case": "map", "pattern": kind, "cells": cells, "edges": edges,
                              "accepted": ok, "set_map_s": round(took, 2),
                              "peak_before_MiB": before >> 20, "peak_MiB": after >> 20,
                              "bytes_per_cell": round(out[kind], 1)}), flush=True)
        finally:
            node.close()
    return out


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    what = argv[0] if argv else "all"
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if what in ("walkers", "all"):
        walkers()
    if what in ("maps", "all"):
        maps()
    return 0


if __name__ == "__main__":
    sys.exit(main())
