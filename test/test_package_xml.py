"""A colcon user gets every runtime dependency: each of setup.py's install_requires is
declared in package.xml with its rosdep key, or (no key exists) named in the README's
pip line for colcon users (issue 11: mcap and zstandard reached only pip users)."""
from __future__ import annotations

import ast
import re
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: install_requires name -> rosdep key (None: rosdistro's rosdep/python.yaml has none,
#: checked for this change: no python3-mcap, no python3-zstandard).
ROSDEP = {"numpy": "python3-numpy", "numba": "python3-numba", "pyyaml": "python3-yaml",
          "matplotlib": "python3-matplotlib", "shapely": "python3-shapely",
          "setuptools": "python3-setuptools", "mcap": None, "zstandard": None,
          "tbb": None}


def install_requires() -> list[str]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for n in ast.walk(tree):
        if isinstance(n, ast.keyword) and n.arg == "install_requires":
            return [re.split(r"[<>=!~ \[]", r, maxsplit=1)[0].lower()
                    for r in ast.literal_eval(n.value)]
    raise AssertionError("setup.py has no install_requires")


def test_every_runtime_dependency_reaches_a_colcon_user():
    requires = install_requires()
    unknown = set(requires) - set(ROSDEP)
    assert not unknown, f"say in ROSDEP how a colcon user gets {sorted(unknown)}"
    declared = {e.text for e in ET.parse(ROOT / "package.xml").getroot()
                if e.tag in ("exec_depend", "depend")}
    readme = (ROOT / "README.md").read_text()
    colcon = readme[readme.index("## Using it from a colcon workspace"):]
    pip_lines = [ln for ln in colcon.splitlines() if ln.strip().startswith("pip install")]
    for name in requires:
        key = ROSDEP[name]
        if key is not None:
            assert key in declared, f"package.xml: <exec_depend>{key}</exec_depend>"
        else:
            assert any(re.search(rf"\b{name}\b", ln) for ln in pip_lines), \
                f"README (colcon workspace): pip install ... {name}"
