"""A timing case in a fresh process, so that its peak memory is its own (numba and numpy
included): ``run_case(kind, *args)`` runs ``python -m ped_sim_ros.bench --case KIND
ARGS`` (``bench/__main__.py``) and reads the JSON line it prints."""
from __future__ import annotations

import json
import subprocess
import sys


def steps_for(n: int) -> int:
    """Steps to time for n walkers: about 2 million walker steps, 5 to 200 steps."""
    return max(5, min(200, int(2_000_000 / max(n, 1))))


def run_case(kind: str, *args) -> dict:
    cmd = [sys.executable, "-m", "ped_sim_ros.bench", "--case", kind, *map(str, args)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
    except subprocess.TimeoutExpired:
        return {"case": [kind, *args], "error": "timed out after 1800 s"}
    if out.returncode != 0:
        return {"case": [kind, *args], "error": out.stderr.strip().splitlines()[-1:]}
    return json.loads(out.stdout.strip().splitlines()[-1])
