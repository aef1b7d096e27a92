"""The benchmark sections run and report every case (timing is not asserted)."""
import os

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


@pytest.mark.ros
def test_bench_sensors_reports_scan_and_people():
    from ped_sim_ros.bench.sensors import bench_sensors
    rows = bench_sensors(n=500, ranges=(5.0,), calls=2)
    assert [r["case"] for r in rows] == ["scan", "people"]
    for r in rows:
        assert r["with_message_ms"] >= r["core_ms"] * 0.5 > 0
        assert r["core_share_pct"] == pytest.approx(r["with_message_ms"] * 1e-3 * 10 * 100,
                                                    abs=0.01)
    assert rows[0]["beams"] == 720 and rows[1]["walkers_seen"] > 0


def test_core_case_reports_its_step_and_where_it_goes():
    """A small case: every figure the issue asks for is there and consistent (the shares
    of the step add up to 100 %, ms per simulated second is ms per step / dt)."""
    from ped_sim_ros.bench.core import core_case
    r = core_case(300, 1.0, False, budget_s=0.2, max_blocks=2)
    assert r["threads"] == 1 and r["blocks"] >= 2
    assert r["ms_per_sim_s"] == pytest.approx(r["ms_per_step"] / 0.05, rel=1e-2)
    assert r["ms_per_step_median"] >= r["ms_per_step"]      # the fastest block is reported
    assert r["ns_per_walker"] == pytest.approx(r["ms_per_step"] * 1e6 / 300, rel=1e-2)
    share = r["share_pct"]
    assert set(share) == {"list_build", "pair_forces", "borders", "integration",
                          "bookkeeping"}
    assert all(v >= 0 for v in share.values())
    assert sum(share.values()) == pytest.approx(100.0, abs=0.6)   # rounding of 5 parts


def _row(n, d, threads, ms, rss=200.0):
    return {"n": n, "density": d, "parallel": threads > 1, "threads": threads,
            "ms_per_step": ms,
            "ms_per_sim_s": ms / 0.05, "peak_rss_mb": rss}


def test_summary_gives_speedups_scaling_and_the_targets():
    from ped_sim_ros.bench.core import summary
    rows = [_row(10000, 0.5, 1, 3.0), _row(10000, 0.5, 2, 1.5),
            _row(100000, 0.5, 1, 40.0), _row(100000, 0.5, 2, 18.0, rss=450.0)]
    out = summary(rows)
    s10 = next(r for r in out if r.get("n") == 10000)
    assert s10["speedup"] == 2.0 and s10["meets_ms"] and s10["meets_speedup"]
    s100 = next(r for r in out if r.get("n") == 100000)
    assert s100["speedup"] == pytest.approx(40 / 18, abs=0.01)
    assert s100["meets_ms"] and not s100["meets_rss"]        # 450 MB > 400 MB
    sc = {r["threads"]: r for r in out if "scaling" in r}
    assert sc["all"]["ratio"] == 12.0 and not sc["all"]["meets"]     # 18 / 1.5
    assert sc[1]["ratio"] == pytest.approx(13.33, abs=0.01)


def test_peer_ratios_per_step_and_per_simulated_second():
    from ped_sim_ros.bench.peers import ratios
    peer = {"peer": "jupedsim", "n": 1000, "density": 1.0, "ms_per_step": 2.0,
            "ms_per_sim_s": 200.0}
    rows = [peer, _row(1000, 1.0, 1, 0.5), _row(1000, 1.0, 2, 0.25)]
    (r,) = ratios(rows)
    # a small crowd runs on one thread even when parallel: still the "all cores" case
    small = dict(_row(1000, 1.0, 1, 0.25), parallel=True)
    assert ratios([peer, _row(1000, 1.0, 1, 0.5), small]) == [r]
    assert r["per_step_one_thread"] == 4.0 and r["per_step_all_threads"] == 8.0
    assert r["per_sim_s_one_thread"] == 20.0 and r["per_sim_s_all_threads"] == 40.0


def test_plot_draws_every_series_into_a_png(tmp_path):
    from ped_sim_ros.bench.plot import plot_scaling, series
    out = {"core": [_row(1000, 0.5, 2, 0.3), _row(10000, 0.5, 2, 2.0)],
           "peers": [{"peer": "jupedsim", "n": 1000, "density": 1.0, "ms_per_step": 2.0,
                      "ms_per_sim_s": 200.0}, _row(1000, 1.0, 1, 0.5)]}
    lines = series(out)
    assert set(lines) == {"ped_sim_ros 0.5 /m², all cores", "jupedsim 1 /m²",
                          "ped_sim_ros 1 /m², 1 core"}
    assert lines["ped_sim_ros 0.5 /m², all cores"] == [(1000, 0.3, 0.3 / 0.05),
                                                      (10000, 2.0, 2.0 / 0.05)]
    path = plot_scaling(out, str(tmp_path / "s.png"))
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="no core or peers rows"):
        plot_scaling({"machine": {}}, str(tmp_path / "t.png"))


def test_summary_keeps_the_parameter_sets_apart():
    """hm95 and default rows at the same (N, density) give a summary row each; rows
    without ``params`` (bench JSON from before the field) are hm95 rows."""
    from ped_sim_ros.bench.core import summary
    rows = [_row(10000, 0.5, 1, 3.0), _row(10000, 0.5, 2, 1.5),
            dict(_row(10000, 0.5, 1, 2.0), params="default"),
            dict(_row(10000, 0.5, 2, 0.5), params="default")]
    out = {r["params"]: r for r in summary(rows)}
    assert out["hm95"]["speedup"] == 2.0 and out["default"]["speedup"] == 4.0


def test_plot_draws_the_default_set_beside_hm95():
    from ped_sim_ros.bench.plot import series
    out = {"core": [_row(1000, 0.5, 2, 0.3), dict(_row(1000, 0.5, 2, 0.2), params="default"),
                    dict(_row(1000, 0.5, 1, 0.4), params="default")]}
    assert series(out) == {"ped_sim_ros 0.5 /m², all cores": [(1000, 0.3, 0.3 / 0.05)],
                           "ped_sim_ros default set 0.5 /m², all cores":
                               [(1000, 0.2, 0.2 / 0.05)]}


def test_core_case_runs_each_parameter_set():
    from ped_sim_ros.bench.core import core_case
    from ped_sim_ros.bench.scenes import param_set
    for ps in ("hm95", "default"):
        r = core_case(200, 1.0, False, budget_s=0.1, max_blocks=2, params=ps)
        assert r["params"] == ps and r["ms_per_step"] > 0
    assert param_set("hm95").step_time == 2.0 and param_set("default").step_time == 0.8
    with pytest.raises(ValueError, match="params: expected one of"):
        param_set("fast")


def test_trail_bench_reports_every_stride_and_where_the_trail_step_goes():
    from ped_sim_ros.bench.trail import bench_trail, hall_side
    rows = bench_trail(sizes=(200,), strides=(1, 4), threads=(1,))
    assert [(r["stride"], r["default_settings"], r["threads"]) for r in rows] == [
        (1, True, 1), (4, False, 1)]
    side = hall_side(200, 1.0, 0.25)
    assert side == pytest.approx(14.25) and rows[0]["grid"] == "57x57"
    for r in rows:
        assert r["ms_per_step_trail"] > 0 and r["ms_per_step_plain"] > 0
        # from the unrounded times: the ms shown are rounded to 1 us
        assert r["overhead_pct"] == pytest.approx(
            100 * (r["ms_per_step_trail"] / r["ms_per_step_plain"] - 1), abs=2.0)
        assert sum(r["share_of_trail_step_pct"].values()) == pytest.approx(100, abs=0.2)


def test_the_machine_section_names_the_processor():
    """Figures from two machines differ by 1.4-1.6x for the same code (README): the
    bench says which processor it ran on, read from /proc/cpuinfo."""
    from ped_sim_ros.bench.report import cpu_model
    info = cpu_model()
    if not os.path.exists("/proc/cpuinfo"):
        assert info == {}
        return
    assert isinstance(info["cpu_model"], str) and info["cpu_model"]
    assert info.get("cpu_mhz", 1.0) > 0


def test_the_pysocialforce_peer_leaves_no_log_file_behind(tmp_path, monkeypatch):
    """pysocialforce opens file.log in the working directory when imported; the bench
    imports it elsewhere, so the user's directory stays as it was."""
    import importlib.util
    import subprocess
    import sys
    # found, not imported: importing it here would open file.log in this directory
    if importlib.util.find_spec("pysocialforce") is None:
        pytest.skip("pysocialforce (the extra [bench]) is not installed")
    monkeypatch.chdir(tmp_path)
    code = "from ped_sim_ros.bench.peers import _import_pysocialforce; _import_pysocialforce()"
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    assert list(tmp_path.iterdir()) == []
