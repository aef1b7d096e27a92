"""Section ``publish``: encode + publish of PoseArray and PointCloud2 with the numpy CDR
encoders of ros/cdr.py against rclpy message objects, on a real publisher."""
from __future__ import annotations

import array
import os
import time
from typing import Sequence

import numpy as np

from ped_sim_ros.ros.cdr import _POINT_STEP, POINTCLOUD2_FIELDS, pointcloud2, pose_array


def _rclpy_pose_array(stamp, frame_id, xy, yaw):
    """The ordinary way: one Pose (Point, Quaternion) object per walker."""
    from geometry_msgs.msg import Point, Pose, PoseArray, Quaternion  # optional: [ros]
    msg = PoseArray()
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame_id
    half = 0.5 * yaw
    qz, qw = np.sin(half), np.cos(half)
    msg.poses = [Pose(position=Point(x=float(x), y=float(y), z=0.0),
                      orientation=Quaternion(x=0.0, y=0.0, z=float(z), w=float(w)))
                 for (x, y), z, w in zip(xy.tolist(), qz.tolist(), qw.tolist())]
    return msg


def _rclpy_pointcloud2(stamp, frame_id, xy, vxy, ids):
    """The ordinary fast way: sensor_msgs_py.point_cloud2.create_cloud if installed,
    else a numpy structured array's bytes into PointCloud2.data (what it does)."""
    from sensor_msgs.msg import PointCloud2, PointField  # optional: [ros]
    n = xy.shape[0]
    rec = np.zeros(n, np.dtype({"names": [f[0] for f in POINTCLOUD2_FIELDS],
                                "formats": ["<f4"] * 5 + ["<u4"],
                                "offsets": [f[1] for f in POINTCLOUD2_FIELDS],
                                "itemsize": _POINT_STEP}))
    rec["x"], rec["y"] = xy[:, 0], xy[:, 1]
    rec["vx"], rec["vy"] = vxy[:, 0], vxy[:, 1]
    rec["id"] = ids
    fields = [PointField(name=name, offset=off, datatype=dt, count=c)
              for name, off, dt, c in POINTCLOUD2_FIELDS]
    try:
        from sensor_msgs_py import point_cloud2 as pc2
    except ImportError:
        pc2 = None
    if pc2 is not None:
        from std_msgs.msg import Header
        header = Header(frame_id=frame_id)
        header.stamp.sec, header.stamp.nanosec = stamp
        return pc2.create_cloud(header, fields, rec)
    msg = PointCloud2(height=1, width=n, fields=fields, is_bigendian=False,
                      point_step=_POINT_STEP, row_step=_POINT_STEP * n, is_dense=True)
    msg.header.stamp.sec, msg.header.stamp.nanosec = stamp
    msg.header.frame_id = frame_id
    data = array.array("B")
    data.frombytes(rec.tobytes())
    msg.data = data
    return msg


def _median_ms(fn, repeats: int, budget_s: float) -> float:
    """Median wall time of ``fn`` in ms over ``repeats`` runs (fewer if over budget)."""
    fn()                                     # warm-up (allocator, DDS history)
    times = []
    t_end = time.perf_counter() + budget_s
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        if time.perf_counter() > t_end:
            break
    return 1e3 * float(np.median(times))


def bench_publish(sizes: Sequence[int] = (1000, 10000, 100000), repeats: int = 30,
                  budget_s: float = 10.0, seed: int = 0) -> list[dict]:
    """Time encode + publish of PoseArray and PointCloud2: these encoders vs rclpy objects.

    For each N and kind, ``ours_ms`` is the median time of encoding with this
    module and ``Publisher.publish(bytes)``; ``rclpy_ms`` the median time of
    building the message the ordinary way (a Pose per walker; PointCloud2 from a
    numpy structured array) and ``Publisher.publish(msg)``. Both publish on a
    real publisher (reliable, keep last 10) with a subscription to the topic in
    the same context, so Fast DDS delivers each message; a spin after each case
    checks that the subscriber got data. Runs in its own rclpy context; keeps
    discovery on localhost unless ROS_AUTOMATIC_DISCOVERY_RANGE is set.
    ``budget_s`` caps the time spent per (N, kind, method).

    Returns [{"n", "kind", "ours_ms", "rclpy_ms", "speedup", "bytes"}, ...].
    """
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    # rclpy is optional (the extra [ros]) and takes seconds to import
    import rclpy
    from geometry_msgs.msg import PoseArray
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import PointCloud2

    rng = np.random.default_rng(seed)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    results = []
    try:
        node = rclpy.create_node("ped_sim_bench_publish", context=ctx)
        executor = SingleThreadedExecutor(context=ctx)
        executor.add_node(node)
        received = {"n": 0}

        def on_msg(_data):
            received["n"] += 1

        kinds = {"PoseArray": PoseArray, "PointCloud2": PointCloud2}
        pubs = {}
        for kind, typ in kinds.items():
            topic = "bench_" + kind.lower()
            pubs[kind] = node.create_publisher(typ, topic, 10)
            node.create_subscription(typ, topic, on_msg, 10, raw=True)
        # Wait for discovery so that publishing really delivers.
        t_end = time.monotonic() + 5.0
        while (any(p.get_subscription_count() == 0 for p in pubs.values())
               and time.monotonic() < t_end):
            executor.spin_once(timeout_sec=0.05)

        stamp = (12, 345)
        for n in sizes:
            xy = rng.uniform(-50, 50, (n, 2))
            vxy = rng.normal(0, 1.3, (n, 2))
            yaw = np.arctan2(vxy[:, 1], vxy[:, 0])
            ids = np.arange(n, dtype=np.int64)
            cases = {
                "PoseArray": (lambda: pose_array(stamp, "map", xy, yaw),
                              lambda: _rclpy_pose_array(stamp, "map", xy, yaw)),
                "PointCloud2": (lambda: pointcloud2(stamp, "map", xy, vxy, ids),
                                lambda: _rclpy_pointcloud2(stamp, "map", xy, vxy, ids)),
            }
            for kind, (ours, theirs) in cases.items():
                pub = pubs[kind]
                ours_ms = _median_ms(lambda: pub.publish(ours()), repeats, budget_s)
                rclpy_ms = _median_ms(lambda: pub.publish(theirs()), repeats, budget_s)
                received["n"] = 0
                t_end = time.monotonic() + 2.0
                while received["n"] == 0 and time.monotonic() < t_end:
                    executor.spin_once(timeout_sec=0.05)
                if received["n"] == 0:
                    raise RuntimeError(f"bench_publish: the subscriber got no {kind} message")
                results.append({"n": int(n), "kind": kind, "ours_ms": ours_ms,
                                "rclpy_ms": rclpy_ms, "speedup": rclpy_ms / ours_ms,
                                "bytes": len(ours())})
        executor.remove_node(node)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
    return results
