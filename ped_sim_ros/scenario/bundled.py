"""The scenarios that ship with the package (config/*.yaml and config/maps/).

``bundled(name)`` finds one by name (``lanes``, ``maps/room.yaml``), ``list_bundled()``
names them all; both look in the source tree, the ament share directory and pip's
data_files (``_config_dirs``).
"""
from __future__ import annotations

import sys
from pathlib import Path


def _config_dirs() -> list[Path]:
    """Where bundled scenarios live: the source tree's config/ (a checkout or an
    editable install: the files you edit), the ament share directory (colcon or pip
    install), and <prefix>/share/ped_sim_ros/config (pip's data_files)."""
    dirs = []
    repo = Path(__file__).resolve().parents[2] / "config"
    if repo.is_dir():
        dirs.append(repo)
    try:
        # optional: only a ROS (ament) install has it
        from ament_index_python.packages import get_package_share_directory
        dirs.append(Path(get_package_share_directory("ped_sim_ros")) / "config")
    except Exception:  # not installed with ament, or AMENT_PREFIX_PATH unset
        pass
    dirs.append(Path(sys.prefix) / "share" / "ped_sim_ros" / "config")
    seen, out = set(), []
    for d in dirs:
        if d not in seen and d.is_dir():
            seen.add(d)
            out.append(d)
    return out


def bundled(name: str) -> str:
    """Path of a bundled config file: ``bundled('lanes')``, ``bundled('lanes.yaml')``,
    ``bundled('maps/room.yaml')``. FileNotFoundError lists what exists."""
    rel = name if Path(name).suffix else f"{name}.yaml"
    for d in _config_dirs():
        p = d / rel
        if p.is_file():
            return str(p)
    raise FileNotFoundError(f"{name}: expected a bundled scenario ({', '.join(list_bundled())}"
                            f"), got none in {', '.join(map(str, _config_dirs())) or 'no config dir'}")


#: config/ files with this suffix are ROS parameter files (config/ped_sim.params.yaml),
#: not scenarios.
PARAMS_SUFFIX = ".params.yaml"


def is_scenario_file(path) -> bool:
    """A config/*.yaml that is a scenario (not a ROS parameter file)."""
    return not Path(path).name.endswith(PARAMS_SUFFIX)


def list_bundled() -> list[str]:
    """Names of the bundled scenarios (config/*.yaml but *.params.yaml), sorted."""
    names = set()
    for d in _config_dirs():
        names.update(p.stem for p in d.glob("*.yaml") if is_scenario_file(p))
    return sorted(names)
