"""The results page (studies/page.py, page_pedpy.py, results.py): the PedPy columns of
the fundamental diagram and the bottleneck come from the result dicts; one section can
be regenerated into an existing page (``ped-sim experiment NAME --update-page``) with
the others kept as results.json holds them; without PedPy the experiments that need it
refuse in one line."""
from __future__ import annotations

import copy
import json
import os
import re
import shutil
import subprocess
import sys

import pytest

from ped_sim_ros.cli.main import main
from ped_sim_ros.studies import registry
from ped_sim_ros.studies.bottleneck import BN_WIDTHS
from ped_sim_ros.studies.fundamental import FD_DENSITIES
from ped_sim_ros.studies.page import section_md, write_page
from ped_sim_ros.studies.page_pedpy import bn_pedpy_table, fd_voronoi_table
from ped_sim_ros.studies.results import read_results

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, "docs", "results")


@pytest.fixture()
def page_dir(tmp_path):
    """A copy of docs/results (results.json, figures) and docs/results.md."""
    shutil.copytree(DOCS, tmp_path / "results")
    shutil.copy(DOCS + ".md", tmp_path / "results.md")
    return tmp_path / "results"


def sections(text: str) -> dict:
    parts = re.split(r"^(## .*)$", text, flags=re.M)
    return {parts[i]: parts[i + 1] for i in range(1, len(parts) - 1, 2)}


def test_fundamental_section_shows_voronoi_beside_classic(page_dir):
    r = copy.deepcopy(read_results(str(page_dir))["fundamental"])
    for c in r["curves"].values():
        for row in c["rows"]:
            row["density_voronoi"] = row["density"] * 0.99
            row["speed_voronoi"] = row["speed"] * 1.02
    md = section_md(r, str(page_dir))
    first = next(iter(r["curves"].values()))["rows"][0]
    assert "compute_voronoi_density" in md and "Voronoi measurement (PedPy)" in md
    assert f"{first['density_voronoi']:.2f}, {first['speed_voronoi']:.2f} " \
           "(-1.0 %, +2.0 %)" in md
    assert md.count("(-1.0 %, +2.0 %)") == len(FD_DENSITIES) * len(r["curves"])
    for c in r["curves"].values():      # a result without them (before PedPy): no table
        for row in c["rows"]:
            del row["density_voronoi"]
    assert fd_voronoi_table(r, FD_DENSITIES) == ""


def test_bottleneck_section_shows_pedpy_flow_beside_j(page_dir):
    r = copy.deepcopy(read_results(str(page_dir))["bottleneck"])
    for c in r["curves"].values():
        for row in c["rows"]:
            m = row["flow"]["mean"]
            row["flow_pedpy"] = {"mean": None if m is None else 1.03 * m}
            row["pedpy_rel"] = {"mean": None if m is None else 0.03, "min": 0.01,
                                "max": 0.05}
            row["missed_crossings"] = 0
    md = section_md(r, str(page_dir))
    assert "compute_flow" in md and "compute_n_t" in md
    row = next(x for x in next(iter(r["curves"].values()))["rows"]
               if x["flow"]["mean"] is not None)
    assert f"{1.03 * row['flow']['mean']:.2f} (+3.0 %)" in md
    assert "+1.0 % to +5.0 % from J, above it on average" in md.replace("\n", " ")
    assert "left out" not in md
    row["missed_crossings"] = 2
    md = section_md(r, str(page_dir)).replace("\n", " ")
    assert "`compute_n_t` left out 2 walker(s) that crossed the line" in md
    del row["flow_pedpy"]
    assert bn_pedpy_table(r, BN_WIDTHS).count("|") < md.count("|")


def test_update_page_replaces_one_section_and_keeps_the_others(page_dir, monkeypatch,
                                                              capsys):
    out = str(page_dir)
    before = read_results(out)
    # the page as this code writes it from results.json before the update
    with open(write_page(copy.deepcopy(before), out), encoding="utf-8") as fh:
        before_page = fh.read()
    new = copy.deepcopy(before["fundamental"])
    new.pop("generated")
    new["seeds"] = 7                               # visible in the section's text
    new["figures"] = []
    monkeypatch.setitem(registry.EXPERIMENTS, "fundamental",
                        lambda **kw: copy.deepcopy(new))
    assert main(["experiment", "fundamental", "--out", out, "--update-page"]) == 0
    capsys.readouterr()
    after = json.loads((page_dir / "results.json").read_text(encoding="utf-8"))
    assert after["fundamental"]["seeds"] == 7
    assert "--update-page" in after["fundamental"]["generated"]["command"]
    for n in before:
        if n != "fundamental":
            assert after[n] == before[n], n
    page = (page_dir.parent / "results.md").read_text(encoding="utf-8")
    old_s, new_s = sections(before_page), sections(page)
    assert list(old_s) == list(new_s)
    for h in old_s:
        if not h.startswith("## Fundamental") and not h.startswith("## Summary"):
            assert new_s[h] == old_s[h], h
    assert "7 seeds per density" in new_s["## Fundamental diagram (Weidmann 1993)"]
    # the header keeps the full run's provenance and names the regenerated section
    base = before["lanes"]["generated"]
    assert f"on {base['date']}, commit {base['commit']}" in page.split("##")[0]
    assert "Regenerated since: fundamental by `ped-sim experiment fundamental" in page
    # no results.json to update: refused before running
    empty = page_dir.parent / "empty"
    empty.mkdir()
    assert main(["experiment", "fundamental", "--out", str(empty), "--update-page"]) == 2
    err = capsys.readouterr().err.strip()
    assert "results.json does not exist" in err and len(err.splitlines()) == 1


def test_experiments_that_measure_with_pedpy_refuse_without_it():
    code = ("import sys; sys.modules['pedpy'] = None\n"
            "from ped_sim_ros.cli.main import main\n"
            "for n in ('fundamental', 'bottleneck', 'params', 'all'):\n"
            "    print(main(['experiment', n, '--out', '/nonexistent/x']))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["2", "2", "2", "2"]
    err = out.stderr.strip().splitlines()
    assert len(err) == 4 and "Traceback" not in out.stderr
    assert all("pip install -e '.[analysis]'" in line for line in err)
    assert err[0].startswith("ped-sim experiment fundamental: needs PedPy")
    assert err[3].endswith("(for fundamental, bottleneck, params)")
