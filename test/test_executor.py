"""The studies' executor (studies/executor.py): local worker processes and a real Dask
cluster (scheduler and workers as separate processes on loopback) give the same numbers
for the same seeds, in submission order."""
import json
import operator
import subprocess
import sys

import distributed
import pytest
import yaml

from ped_sim_ros.cli.main import main
from ped_sim_ros.studies.executor import SCHEDULER_ENV, Executor
from ped_sim_ros.studies.fundamental import fd_curve
from ped_sim_ros.studies.sets import CALIBRATED, make_params

#: a lattice scenario whose runs take milliseconds (the one of test_lattice's sweep test)
SMALL = {"name": "small", "model": "active_walker", "seed": 0,
         "lattice": {"size": [40, 40], "n_walkers": 16, "steps": 1500, "T": 400.0,
                     "saturation": 10.0, "D": 0.5}}


@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None) as c:
        yield c


def test_local_results_come_back_in_submission_order():
    with Executor(workers=2, progress=False) as ex:
        assert ex.map(operator.neg, range(7)) == [0, -1, -2, -3, -4, -5, -6]
        assert ex.calls(dict, [{"a": 7}, {"b": 9, "c": 4}]) == [{"a": 7}, {"b": 9, "c": 4}]


def _sweep(capsys, path, *extra) -> dict:
    assert main(["sweep-d", "--scenario", str(path), "--seeds", "2", "--d-values", "0.2",
                 "0.5", "1.0", "2.0", "--plot", "", "--json", *extra]) == 0
    res = json.loads(capsys.readouterr().out)
    res.pop("wall_time_s")
    return res


def test_sweep_d_gives_the_same_numbers_on_a_cluster(cluster, tmp_path, capsys):
    path = tmp_path / "small.yaml"
    path.write_text(yaml.safe_dump(SMALL))
    local = _sweep(capsys, path)
    remote = _sweep(capsys, path, "--scheduler", cluster.scheduler_address)
    assert remote == local
    assert len(local["stats"]["top5_share"]["per_seed"]) == 4


def test_a_study_gives_the_same_numbers_through_the_environment(cluster, monkeypatch):
    """The fundamental diagram at two densities, 2 seeds: DASK_SCHEDULER_ADDRESS sends
    the runs to the cluster; the curve equals the one of local worker processes (PedPy
    measures in the workers)."""
    pytest.importorskip("pedpy")
    p = make_params(CALIBRATED)
    with Executor(workers=2, progress=False) as ex:
        local = fd_curve(p, seeds=2, densities=(0.5, 1.0), executor=ex, voronoi=False)
    monkeypatch.setenv(SCHEDULER_ENV, cluster.scheduler_address)
    with Executor(progress=False) as ex:
        assert ex.scheduler == cluster.scheduler_address
        remote = fd_curve(p, seeds=2, densities=(0.5, 1.0), executor=ex, voronoi=False)
    assert remote == local


def test_scheduler_without_dask_is_one_clear_line_and_exit_2():
    code = ("import sys; sys.modules['distributed'] = None\n"
            "from ped_sim_ros.cli.main import main\n"
            "sys.exit(main(['experiment', 'lanes', '--scheduler', 'tcp://127.0.0.1:8786']))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 2
    err = out.stderr.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "tcp://127.0.0.1:8786" in err and "pip install -e .[cluster]" in err
