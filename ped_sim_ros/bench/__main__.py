"""``python -m ped_sim_ros.bench --case KIND ARGS``: one timing case in this (fresh)
process, its row printed as one JSON line (``cases.run_case`` starts it)."""
from __future__ import annotations

import json
import sys

from ped_sim_ros.bench.core import core_case
from ped_sim_ros.bench.peers import jupedsim_case, pysocialforce_case


def main(argv: list[str]) -> None:
    kind, *rest = argv
    if kind == "core":
        n, density, parallel = int(rest[0]), float(rest[1]), bool(int(rest[2]))
        res = core_case(n, density, parallel, params=rest[3] if len(rest) > 3 else "hm95")
    elif kind == "jupedsim":
        res = jupedsim_case(int(rest[0]), float(rest[1]))
    elif kind == "pysocialforce":
        res = pysocialforce_case(int(rest[0]), float(rest[1]))
    else:
        raise SystemExit(f"unknown case {kind}")
    print(json.dumps(res))


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--case":
        main(sys.argv[2:])
