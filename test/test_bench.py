"""The benchmark sections run and report every case (timing is not asserted)."""
import pytest

from ped_sim_ros.bench.publish import bench_publish


@pytest.mark.ros
def test_bench_publish_reports_every_case():
    rows = bench_publish(sizes=(10, 50), repeats=2, budget_s=1.0)
    assert [(r["n"], r["kind"]) for r in rows] == [
        (10, "PoseArray"), (10, "PointCloud2"), (50, "PoseArray"), (50, "PointCloud2")]
    for r in rows:
        assert r["ours_ms"] > 0 and r["rclpy_ms"] > 0
        assert r["speedup"] == pytest.approx(r["rclpy_ms"] / r["ours_ms"])
