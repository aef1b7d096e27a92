"""``ped-sim bench --plot``: the scaling figure of the README (docs/bench_scaling.png).

Two log-log panels from the rows of the ``core`` and ``peers`` sections: ms per step
against N (each simulator's own step: ours 0.05 s, JuPedSim's SocialForceModel 0.01 s,
PySocialForce 0.4 s), and ms of computing per simulated second, with the line of real
time (1,000 ms per simulated second). Ours: the core corridor at 0.5 and 2 /m^2 with the
hm95 set on all cores and on one, with the default set on all cores (rows without a
``params`` field, from before the field, are hm95 rows), and the peers' corridor at
1 /m^2.
"""
from __future__ import annotations

from collections import defaultdict

#: where the README expects the figure
DEFAULT_PATH = "docs/bench_scaling.png"


def series(out: dict) -> dict:
    """label -> sorted [(n, ms_per_step, ms_per_sim_s)] from a ``report.collect`` result."""
    from ped_sim_ros.bench.core import on_all_cores, params_of
    lines = defaultdict(list)
    for r in out.get("core", []):
        if "ms_per_step" in r and "n" in r:
            who = "all cores" if on_all_cores(r) else "1 core"
            if params_of(r) == "hm95":
                label = f"ped_sim_ros {r['density']:g} /m², {who}"
            elif who == "all cores":
                label = f"ped_sim_ros {params_of(r)} set {r['density']:g} /m², {who}"
            else:
                continue
            lines[label].append((r["n"], r["ms_per_step"], r["ms_per_sim_s"]))
    for r in out.get("peers", []):
        if "ms_per_step" not in r or "n" not in r:
            continue
        if "peer" in r:
            label = f"{r['peer']} 1 /m²"
        else:
            who = "all cores" if on_all_cores(r) else "1 core"
            label = f"ped_sim_ros 1 /m², {who}"
        lines[label].append((r["n"], r["ms_per_step"], r["ms_per_sim_s"]))
    return {k: sorted(set(v)) for k, v in lines.items()}


def plot_scaling(out: dict, path: str = DEFAULT_PATH) -> str:
    """Draw ``series(out)`` into ``path`` (PNG); returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = series(out)
    if not lines:
        raise ValueError("bench --plot: no core or peers rows to draw (run with "
                         "--only core,peers, or give --from a JSON file that has them)")
    fig, axes = plt.subplots(1, 2, figsize=(12, 5.6))
    for label, pts in sorted(lines.items()):
        ns = [p[0] for p in pts]
        ours = label.startswith("ped_sim_ros")
        style = dict(marker="o", lw=2.0 if ours else 1.5, ls="-" if ours else "--")
        if ours and "1 core" in label:
            style.update(ls=":", lw=1.5)
        if ours and " set " in label:
            style.update(ls="-.")
        axes[0].plot(ns, [p[1] for p in pts], label=label, **style)
        axes[1].plot(ns, [p[2] for p in pts], label=label, **style)
    n_min = min(p[0] for v in lines.values() for p in v)
    axes[1].axhline(1000.0, color="k", lw=0.8)
    axes[1].text(n_min, 1100.0, "real time", fontsize=8)
    axes[0].set_ylabel("ms per step (each simulator's own step)")
    axes[1].set_ylabel("ms per simulated second")
    for ax in axes:
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("walkers N")
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=8, frameon=False)
    title = "Periodic bidirectional corridor, 10 m wide (ped-sim bench)"
    load = out.get("machine", {}).get("load_average_1min")
    if load:
        title += f"; load average {', '.join(f'{v:g}' for v in load)} on " \
                 f"{out['machine'].get('cpus', '?')} cores"
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
