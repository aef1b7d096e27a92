"""Section ``node``: does the simulation node sustain a crowd in real time while
publishing at ``rate`` Hz to a subscriber in another process (``python -m
ped_sim_ros.bench.node listen TOPICS`` is that subscriber)?"""
from __future__ import annotations

import json
import os
import resource
import struct
import subprocess
import sys
import threading
import time


def _bench_listener(topics) -> None:
    """Child process of bench_node: raw subscriptions to ``topics``; prints ``ready``,
    spins until a line arrives on stdin, then prints JSON [[topic, wall time, sim
    stamp ns, bytes], ...] of everything it received."""
    # rclpy is optional (the extra [ros]) and takes seconds to import
    import rclpy
    from geometry_msgs.msg import PoseArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from ped_sim_ros.ros import context
    types = {"pedestrians": PoseArray, "pedestrians_cloud": PointCloud2,
             "pedestrian_markers": MarkerArray}
    ctx = context.init([], private=True, loopback=True)
    node = rclpy.create_node("ped_sim_bench_listener", context=ctx)
    got = []

    def cb(topic):
        def f(data):
            sec, nsec = struct.unpack_from("<iI", data, 4)   # header.stamp after CDR header
            got.append((topic, time.time(), sec * 1_000_000_000 + nsec, len(data)))
        return f
    for t in topics:
        node.create_subscription(types[t], t, cb(t), 10, raw=True)
    stop = threading.Event()
    threading.Thread(target=lambda: (sys.stdin.readline(), stop.set()), daemon=True).start()
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    print("ready", flush=True)
    while not stop.is_set():
        ex.spin_once(timeout_sec=0.05)
    print(json.dumps(got), flush=True)
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)


def bench_node(n_walkers: int = 10000, rate: float = 20.0, seconds: float = 10.0,
               markers: bool = False, density: float = 1.0, seed: int = 0) -> dict:
    """Does the simulation node sustain ``n_walkers`` at ``rate`` Hz in real time?

    World: a periodic corridor 50 m wide at ``density`` walkers/m^2, half walking
    east, half west (lanes form), real_time_factor 1, dt 0.05 s. A subscriber in
    another process takes pedestrians and pedestrians_cloud (and pedestrian_markers
    with ``markers``) as raw CDR. After a warm-up, for ``seconds`` of wall time we
    measure: the achieved real-time factor (sim s / wall s), frames published per
    wall second, messages received per wall second by the other process, the mean
    cost of a physics step and of a frame (encode + publish of all topics), and the
    CPU the node's process used (cores = CPU s / wall s).
    """
    # rclpy is optional (the extra [ros]) and takes seconds to import
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    from ped_sim_ros.ros import context
    from ped_sim_ros.ros import services as sv
    from ped_sim_ros.ros.sim_node import SimNode

    n_walkers = int(n_walkers)
    width = 50.0
    length = max(n_walkers / (density * width), 10.0)
    topics = ["pedestrians", "pedestrians_cloud"] + (["pedestrian_markers"] if markers else [])
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    child = subprocess.Popen([sys.executable, "-m", "ped_sim_ros.bench.node", "listen",
                              *topics], stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                             text=True, env=env)
    ctx = context.init([], private=True, loopback=True)
    node = None
    try:
        node = SimNode(context=ctx, use_global_arguments=False, parameter_overrides=[
            Parameter("real_time_factor", value=1.0), Parameter("publish_rate", value=float(rate)),
            Parameter("publish_markers", value=bool(markers)), Parameter("seed", value=seed),
            Parameter("world.bounds", value=[0.0, 0.0, length, width]),
            Parameter("world.periodic_x", value=True),
            Parameter("world.walls", value=[f"0,0 {length!r},0", f"0,{width!r} {length!r},{width!r}"]),
            Parameter("start_paused", value=True)])
        half = n_walkers // 2
        for k, ex_ in ((half, 1.0), (n_walkers - half, -1.0)):
            node.spawn(sv.spawn_from_mapping(
                {"source": {"rect": [0.0, 0.3, length, width - 0.3]}, "count": k,
                 "direction": [ex_, 0.0], "flow": 0 if ex_ > 0 else 1, "min_spacing": 0.0},
                "bench", "map", n_walkers))
        for _ in range(3):  # warm-up: numba kernels, encoders
            node.step_once()
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        if child.stdout.readline().strip() != "ready":
            raise RuntimeError("bench_node: the listener process did not start")
        t_end = time.monotonic() + 30.0
        pubs = {"pedestrians": node.pub_poses, "pedestrians_cloud": node.pub_cloud,
                "pedestrian_markers": node.pub_markers}
        while any(pubs[t].get_subscription_count() == 0 for t in topics) \
                and time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)
        node.set_paused(False)
        warm_end = time.perf_counter() + 2.0
        while time.perf_counter() < warm_end:
            executor.spin_once(timeout_sec=0.05)
        s0 = dict(node.stats)
        sim0 = node.time
        ru0 = resource.getrusage(resource.RUSAGE_SELF)
        w0, wall0 = time.time(), time.perf_counter()
        while time.perf_counter() - wall0 < seconds:
            executor.spin_once(timeout_sec=0.05)
        wall = time.perf_counter() - wall0
        w1 = time.time()
        ru1 = resource.getrusage(resource.RUSAGE_SELF)
        sim_dt = node.time - sim0
        s1 = dict(node.stats)
        out_text, _ = child.communicate("stop\n", timeout=60.0)
        got = json.loads(out_text.strip().splitlines()[-1])
        steps = s1["steps"] - s0["steps"]
        frames = s1["frames"] - s0["frames"]
        cpu = (ru1.ru_utime + ru1.ru_stime) - (ru0.ru_utime + ru0.ru_stime)
        recv = {t: [g for g in got if g[0] == t and w0 <= g[1] <= w1] for t in topics}
        stamps = [g[2] for g in recv["pedestrians"]]
        out = {
            "n_walkers": int(node.engine.n), "rate_hz": float(rate), "seconds": round(wall, 2),
            "achieved_rtf": round(sim_dt / wall, 3),
            "publish_rate_hz": round(frames / wall, 2),
            "received_hz": {t: round(len(v) / wall, 2) for t, v in recv.items()},
            "stamps_increasing": all(b > a for a, b in zip(stamps, stamps[1:])),
            "step_ms": round(1e3 * (s1["step_s"] - s0["step_s"]) / max(steps, 1), 3),
            "frame_ms": round(1e3 * (s1["publish_s"] - s0["publish_s"]) / max(frames, 1), 3),
            "bytes_per_frame": sum(v[0][3] for v in recv.values() if v),
            "cpu_cores": round(cpu / wall, 2),
        }
        out["sustained"] = bool(out["achieved_rtf"] >= 0.95
                                and out["publish_rate_hz"] >= 0.95 * rate
                                and all(v >= 0.9 * rate for v in out["received_hz"].values()))
        return out
    finally:
        if child.poll() is None:
            child.kill()
            child.wait(timeout=10.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=ctx)


if __name__ == "__main__":  # the benchmark's listener process
    if len(sys.argv) > 1 and sys.argv[1] == "listen":
        _bench_listener(sys.argv[2:])
