"""``--scheduler``: where a study's runs go (``studies.executor``)."""
from __future__ import annotations

import sys

from ped_sim_ros.studies.executor import SCHEDULER_ENV, Executor, ExecutorError


def add_scheduler_argument(p) -> None:
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:8786",
                   help=f"run on this Dask cluster (default: ${SCHEDULER_ENV}; none: "
                        "PED_SIM_JOBS local worker processes)")


def open_executor(scheduler: str | None, prog: str) -> Executor | None:
    """The Executor of ``--scheduler``; None after printing one line if the cluster
    cannot be used (the command then exits with status 2)."""
    try:
        return Executor(scheduler)
    except ExecutorError as e:
        print(f"{prog}: {e}", file=sys.stderr)
        return None
