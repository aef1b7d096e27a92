"""``ped-sim bench``: run the chosen sections (module ``bench.NAME`` each) and print them
as tables or JSON."""
from __future__ import annotations

import json
import os
import sys

from ped_sim_ros.bench.core import bench_core
from ped_sim_ros.bench.lattice import bench_lattice
from ped_sim_ros.bench.node import bench_node
from ped_sim_ros.bench.peers import bench_peers
from ped_sim_ros.bench.publish import bench_publish
from ped_sim_ros.bench.trail import bench_trail

#: every section, in the order of the output
SECTIONS = ("core", "peers", "publish", "trail", "record", "node", "lattice", "sensors")


def _optional(name: str, fn):
    try:
        return fn()
    except ImportError as e:
        return [{"section": name, "unavailable": str(e)}]
    except Exception as e:  # a broken section must not hide the others
        return [{"section": name, "error": f"{type(e).__name__}: {e}"}]


def _record(quick: bool) -> list[dict]:
    # the writer takes rclpy QoS profiles: rclpy is optional and takes seconds to import
    from ped_sim_ros.bench.record import bench_recorder
    return bench_recorder(quick)


def _sensors(quick: bool) -> list[dict]:
    # the messages are rclpy's (optional, seconds to import)
    from ped_sim_ros.bench.sensors import bench_sensors
    return bench_sensors(ranges=(10.0,) if quick else (10.0, 30.0),
                         calls=10 if quick else 40)


def cpu_model() -> dict:
    """The processor's model name and clock (MHz) from /proc/cpuinfo, so that figures
    from different machines are not compared as if they were one ({} where it cannot
    be read). The absolute targets of issue 15 were set on one machine; the same code
    ran 1.4-1.6x slower per step on a later one (AMD EPYC, 2.45 GHz)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            text = f.read(65536)
    except OSError:
        return {}
    info = {}
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and "cpu_model" not in info:
            info["cpu_model"] = value.strip()
        elif key == "cpu MHz" and "cpu_mhz" not in info:
            try:
                info["cpu_mhz"] = round(float(value), 0)
            except ValueError:
                pass
    return info


def collect(only: set[str], quick: bool) -> dict:
    """The machine (with its load average before and after) and the rows of every
    section in ``only`` (``quick``: small sizes).
    A section other than core that fails gives one row saying why (an ImportError: a
    peer or rclpy not installed)."""
    # the 1-minute load average before and after: on a shared machine it says how
    # much of the cores the other processes left to the timings
    load0 = round(os.getloadavg()[0], 2)
    out = {"machine": {"cpus": os.cpu_count(), **cpu_model(),
                       "python": sys.version.split()[0], "load_average_1min": [load0]}}
    if "core" in only:
        out["core"] = bench_core(quick)
    if "peers" in only:
        out["peers"] = _optional("peers", lambda: bench_peers(quick))
    if "publish" in only:
        out["publish"] = _optional("publish", lambda: bench_publish(
            sizes=(1000, 10000) if quick else (1000, 10000, 100000)))
    if "trail" in only:
        out["trail"] = _optional("trail", lambda: bench_trail(
            sizes=(1000,) if quick else (1000, 10000, 100000)))
    if "record" in only:
        out["record"] = _optional("record", lambda: _record(quick))
    if "node" in only:
        out["node"] = _optional("node", lambda: [bench_node(seconds=5 if quick else 10)])
    if "lattice" in only:
        out["lattice"] = _optional("lattice", lambda: [bench_lattice()])
    if "sensors" in only:
        out["sensors"] = _optional("sensors", lambda: _sensors(quick))
    out["machine"]["load_average_1min"].append(round(os.getloadavg()[0], 2))
    return out


def print_json(out: dict) -> None:
    print(json.dumps(out, indent=2))


def print_tables(out: dict) -> None:
    for section, rows in out.items():
        print(f"== {section}")
        if isinstance(rows, dict):
            rows = [rows]
        if not isinstance(rows, list):   # a plain value (e.g. in a --from file)
            print(f"  {rows}")
            continue
        for r in rows:
            if isinstance(r, dict):
                print("  " + ", ".join(f"{k}={v}" for k, v in r.items()))
            else:
                print(f"  {r}")
