"""Non-directed trail systems ([HMS94] Fig. 5): ``ped-sim experiment nondirected``,
``ped-sim sweep-d`` and ``ped-sim run`` of a ``model: active_walker`` scenario.

- :func:`run_lattice_scenario` runs a scenario with ``model: active_walker`` (the
  bundled config/nondirected.yaml reproduces Fig. 5) and draws the grey-scale picture
  of the frequency of use on the hexagonal lattice (``figures.draw_lattice``).
- :func:`sweep_D` measures the trail statistics (core.lattice_stats.trail_statistics) over a
  range of diffusion constants D, several seeds each (one job of the executor per run),
  against a no-feedback control, and estimates D_crit from the measured curve;
  :func:`format_sweep` and :func:`plot_sweep` show it.

Theory compared against: core.lattice_theory.d_crit_theory (D_crit = n q T / gamma, with the
saturation correction), see docs/nondirected.md.
"""
from __future__ import annotations

import math
import os
import time

import numpy as np

from ped_sim_ros.core.lattice import LatticeModel
from ped_sim_ros.core.lattice_params import LatticeParams
from ped_sim_ros.core.lattice_stats import trail_statistics
from ped_sim_ros.core.lattice_theory import d_crit_theory
from ped_sim_ros.scenario import Scenario, ScenarioError, bundled, load_scenario
from ped_sim_ros.scenario.lattice_section import lattice_params
from ped_sim_ros.studies.executor import Executor, opened
from ped_sim_ros.studies.figures import draw_lattice, new_figure, shrink_png

MODEL_NAME = "active_walker"
#: the statistics reported per D (keys of trail_statistics)
STAT_KEYS = ("top5_share", "coverage", "n_segments", "participation", "visit_top5_share",
             "field_variance")
#: D where the top-5 % share is at most this multiple of the control's count as
#: disordered for the fluctuation estimate of D_crit
DISORDERED_SHARE = 1.5
#: ... and where var(V)/var_control is at least this (enhancement above the ~3 % seed noise)
MIN_ENHANCEMENT = 1.15
#: default sweep grid in units of the theory's D_crit
D_OVER_DCRIT = (0.1, 0.2, 0.35, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 2.0, 3.0, 5.0)


def lattice_scenario(scenario) -> dict:
    """A lattice scenario as a dict: None is the bundled config/nondirected.yaml, a
    mapping is taken as is, a ``Scenario`` is read field by field, a path (or a bundled
    name such as "nondirected") is read by ``load_scenario`` (its errors as ValueError,
    one line)."""
    if scenario is None:
        scenario = bundled("nondirected")
    if isinstance(scenario, dict):
        return scenario
    if isinstance(scenario, Scenario):
        return {"name": scenario.name, "description": scenario.description,
                "seed": scenario.seed, "model": scenario.model, "lattice": scenario.lattice}
    try:   # the scenario reader: its bounds (file size, YAML budgets, lattice limits)
        return lattice_scenario(load_scenario(scenario))
    except ScenarioError as e:
        raise ValueError(str(e)) from None


def lattice_params_from_scenario(scenario, seed: int | None = None,
                                 steps: int | None = None) -> LatticeParams:
    """LatticeParams from a scenario's ``lattice:`` section (the scenario's ``seed`` is the
    default seed; ``seed``/``steps`` arguments override). Errors name the field."""
    sc = lattice_scenario(scenario)
    model = sc.get("model", MODEL_NAME)
    if model != MODEL_NAME:
        raise ValueError(f"model: expected {MODEL_NAME!r} for a lattice scenario, got "
                         f"{model!r}")
    return lattice_params(sc.get("lattice"), default_seed=sc.get("seed"), seed=seed,
                          steps=steps)


def plot_sweep(results: dict, path) -> str:
    """Statistics vs D (mean +- sd over seeds), control band, D_crit measured and theory.

    Panels: top-5 % share, coverage, trail segments, participation ratio, frequency-of-use
    top-5 % share, and var(V)/var_control against the linear-response curve
    1/(1 - D_crit/D).
    """
    D = np.array(results["D"])
    dc = results["d_crit_theory"]
    keys = ("top5_share", "coverage", "n_segments", "participation", "visit_top5_share")
    fig, axs = new_figure(2, 3, figsize=(13, 7), sharex=True)
    axs = axs.ravel()
    for ax, k in zip(axs, keys):
        m = np.array(results["stats"][k]["mean"])
        s = np.array(results["stats"][k]["sd"])
        ax.errorbar(D, m, yerr=s, marker="o", ms=4, capsize=3, label="active walkers")
        cm, cs = results["control"][k]["mean"], results["control"][k]["sd"]
        ax.axhspan(cm - cs, cm + cs, color="grey", alpha=0.3)
        ax.axhline(cm, color="grey", lw=1, label="control (no feedback)")
        ax.set_ylabel(k)
    ax = axs[5]
    vc = results["control"]["field_variance"]["mean"]
    m = np.array(results["stats"]["field_variance"]["mean"]) / vc
    s = np.array(results["stats"]["field_variance"]["sd"]) / vc
    ax.errorbar(D, m, yerr=s, marker="o", ms=4, capsize=3, label="active walkers")
    Dt = np.geomspace(dc * 1.05, D.max() * 1.1, 100)
    ax.plot(Dt, 1.0 / (1.0 - dc / Dt), "C3:", label="1/(1 - D_crit/D), theory")
    ax.axhline(1.0, color="grey", lw=1)
    ax.set_yscale("log")
    ax.set_ylabel("var(V) / var(V) control")
    for ax in axs:
        ax.axvline(dc, color="C3", ls="--", lw=1, label=f"theory D_crit = {dc:.3g}")
        if results.get("d_crit_measured") is not None:
            ax.axvline(results["d_crit_measured"], color="C2", lw=1.5,
                       label=f"half-way D = {results['d_crit_measured']:.3g}")
        if results.get("d_crit_fluctuation") is not None:
            ax.axvline(results["d_crit_fluctuation"], color="C1", lw=1.2, ls="-.",
                       label=f"fluctuation D_crit = {results['d_crit_fluctuation']:.3g}")
        ax.set_xscale("log")
        ax.grid(alpha=0.3, which="both")
    for ax in axs[3:]:
        ax.set_xlabel("diffusion constant D  [a^2 / step]")
    axs[0].legend(fontsize=7)
    axs[5].legend(fontsize=7)
    p = results["params"]
    fig.suptitle(f"non-directed trails: N={p['n_walkers']}, {p['size'][0]}x{p['size'][1]}, "
                 f"{p['steps']} steps, q={p['q']:g}, T={p['T']:g}, gamma={p['gamma']:g}, "
                 f"view={p['view']}, V_max={p['saturation'] or 'off'}, start={p['start']}, "
                 f"{results['n_seeds']} seeds (mean +- sd)", fontsize=9)
    fig.tight_layout()
    path = str(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    return path


# --------------------------------------------------------------------------- sweep

def _mean_sd(xs) -> dict:
    a = np.asarray(xs, dtype=np.float64)
    return {"mean": float(a.mean()), "sd": float(a.std(ddof=1)) if a.size > 1 else 0.0}


def half_way_crossing(D_values, curve, low: float, control: float) -> float | None:
    """The D where ``curve`` first falls below (low + control)/2, log-linear interpolation.

    ``low`` is the low-D plateau, ``control`` the no-feedback level. None if the curve
    never crosses inside the grid (returns the first D if it starts below).
    """
    D = np.asarray(D_values, dtype=np.float64)
    y = np.asarray(curve, dtype=np.float64)
    half = 0.5 * (low + control)
    below = np.nonzero(y < half)[0]
    if below.size == 0:
        return None
    i = int(below[0])
    if i == 0:
        return float(D[0])
    x0, x1 = math.log(D[i - 1]), math.log(D[i])
    f = (y[i - 1] - half) / (y[i - 1] - y[i])
    return float(math.exp(x0 + f * (x1 - x0)))


def fluctuation_d_crit(D_values, share, variance, share_control: float,
                       variance_control: float):
    """D_crit from the growth of the field's fluctuations on the disordered side.

    Linear response above the threshold: the feedback slows the relaxation of field
    fluctuations by the factor (1 - D_crit/D), so var(V)/var_control = 1/(1 - D_crit/D)
    and each disordered D gives D_crit = D (1 - var_control/var(V)). Used at the D where
    the top-5 % share is <= DISORDERED_SHARE x control (no trails) and the enhancement is
    >= MIN_ENHANCEMENT (measurable). Returns (median, list of (D, estimate)) or (None, []).
    """
    each = []
    for D, s, v in zip(D_values, share, variance):
        if s <= DISORDERED_SHARE * share_control and v >= MIN_ENHANCEMENT * variance_control:
            each.append((float(D), float(D * (1.0 - variance_control / v))))
    if not each:
        return None, []
    return float(np.median([e for _, e in each])), each


def lattice_statistics(params: LatticeParams) -> dict:
    """``trail_statistics`` of one run of the lattice model (one job of a sweep)."""
    return trail_statistics(LatticeModel(params).run())


def sweep_D(params: LatticeParams, D_values=None, seeds=3,
            executor: Executor | None = None) -> dict:
    """Trail statistics vs D (several seeds each) and a no-feedback control, every run
    one job of ``executor`` (default: local worker processes).

    D_values: the diffusion constants (default: D_OVER_DCRIT times the theory D_crit).
    seeds: a number (seeds params.seed .. params.seed + n - 1) or a list of seeds.
    The control walks with the same choice rule while ignoring the markings
    (feedback=False, equivalent to q = 0, test_lattice checks it) and still produces
    them, so that the same statistics can be measured; it does not depend on D.

    D_crit (measured) = half-way crossing of the top-5 % share between its low-D plateau
    (the value at the smallest D) and the control's mean, on the seed-mean curve;
    ``d_crit_seeds`` are the same crossings on each seed's own curve (their spread is
    the measurement's uncertainty). ``d_crit_fluctuation`` is the independent estimate
    from the disordered side (fluctuation_d_crit).
    """
    if isinstance(seeds, (int, np.integer)) and not isinstance(seeds, bool):
        if seeds < 1:
            raise ValueError(f"seeds: expected >= 1, got {seeds}")
        seeds = [params.seed + s for s in range(int(seeds))]
    seeds = [int(s) for s in seeds]
    dc = d_crit_theory(params)
    if D_values is None:
        D_values = [round(f * dc, 6) for f in D_OVER_DCRIT]
    D_values = sorted(float(d) for d in D_values)
    if not D_values or D_values[0] <= 0:
        raise ValueError(f"D_values: expected positive diffusion constants, got {D_values}")

    t0 = time.perf_counter()
    jobs = [params.replace(D=D, seed=s) for D in D_values for s in seeds]
    jobs += [params.replace(feedback=False, seed=s) for s in seeds]
    with opened(executor) as ex:
        stats = ex.map(lattice_statistics, jobs, "sweep-d")
    per = {k: np.zeros((len(D_values), len(seeds))) for k in STAT_KEYS}
    for i in range(len(D_values)):
        for j in range(len(seeds)):
            st = stats[i * len(seeds) + j]
            for k in STAT_KEYS:
                per[k][i, j] = st[k]
    ctrl = {k: [] for k in STAT_KEYS}
    for st in stats[len(D_values) * len(seeds):]:
        for k in STAT_KEYS:
            ctrl[k].append(st[k])
    wall = time.perf_counter() - t0

    share = per["top5_share"]
    c_share = float(np.mean(ctrl["top5_share"]))
    d_meas = half_way_crossing(D_values, share.mean(axis=1), float(share[0].mean()), c_share)
    d_seeds = [half_way_crossing(D_values, share[:, j], float(share[0, j]), c_share)
               for j in range(len(seeds))]
    valid = [d for d in d_seeds if d is not None]
    d_fl, d_fl_each = fluctuation_d_crit(D_values, share.mean(axis=1),
                                         per["field_variance"].mean(axis=1), c_share,
                                         float(np.mean(ctrl["field_variance"])))
    return {
        "params": params.as_dict(),
        "D": D_values,
        "D_over_Dcrit": [d / dc for d in D_values],
        "seeds": seeds,
        "n_seeds": len(seeds),
        "stats": {k: {"mean": per[k].mean(axis=1).tolist(),
                      "sd": (per[k].std(axis=1, ddof=1) if len(seeds) > 1
                             else np.zeros(len(D_values))).tolist(),
                      "per_seed": per[k].tolist()} for k in STAT_KEYS},
        "control": {k: {**_mean_sd(v), "per_seed": list(map(float, v))}
                    for k, v in ctrl.items()},
        "d_crit_theory": dc,
        "d_crit_measured": d_meas,
        "d_crit_seeds": d_seeds,
        "d_crit_seed_sd": float(np.std(valid, ddof=1)) if len(valid) > 1 else None,
        "ratio_measured_theory": (d_meas / dc) if d_meas is not None else None,
        "d_crit_fluctuation": d_fl,
        "d_crit_fluctuation_each": d_fl_each,
        "ratio_fluctuation_theory": (d_fl / dc) if d_fl is not None else None,
        "wall_time_s": wall,
    }


def format_sweep(res: dict) -> str:
    """Human-readable table: one row per D, mean +- sd over seeds, control, D_crit."""
    lines = []
    p = res["params"]
    lines.append(f"non-directed trails, {p['n_walkers']} walkers, {p['size'][0]}x{p['size'][1]}"
                 f" ({p['boundary']}), {p['steps']} steps, q={p['q']:g}, T={p['T']:g}, "
                 f"gamma={p['gamma']:g}, view={p['view']}, V_max={p['saturation'] or 'off'},"
                 f" start={p['start']}, seeds={res['seeds']}")
    hdr = (f"{'D':>9} {'D/Dc':>6} | {'top5 share':>15} {'coverage':>15} {'segments':>13} "
           f"{'particip.':>15} {'visits top5':>15} {'var/var_ctrl':>12}")
    vc = res["control"]["field_variance"]["mean"]
    lines.append(hdr)
    lines.append("-" * len(hdr))

    def cell(m, s, w, prec):
        return f"{m:.{prec}f} +- {s:.{prec}f}".rjust(w)

    for i, D in enumerate(res["D"]):
        st = res["stats"]
        lines.append(f"{D:9.4g} {res['D_over_Dcrit'][i]:6.2f} | "
                     f"{cell(st['top5_share']['mean'][i], st['top5_share']['sd'][i], 15, 3)} "
                     f"{cell(st['coverage']['mean'][i], st['coverage']['sd'][i], 15, 3)} "
                     f"{cell(st['n_segments']['mean'][i], st['n_segments']['sd'][i], 13, 1)} "
                     f"{cell(st['participation']['mean'][i], st['participation']['sd'][i], 15, 3)}"
                     f" {cell(st['visit_top5_share']['mean'][i], st['visit_top5_share']['sd'][i], 15, 3)}"
                     f" {st['field_variance']['mean'][i] / vc:12.3f}")
    c = res["control"]
    lines.append(f"{'control':>9} {'':>6} | {cell(c['top5_share']['mean'], c['top5_share']['sd'], 15, 3)} "
                 f"{cell(c['coverage']['mean'], c['coverage']['sd'], 15, 3)} "
                 f"{cell(c['n_segments']['mean'], c['n_segments']['sd'], 13, 1)} "
                 f"{cell(c['participation']['mean'], c['participation']['sd'], 15, 3)} "
                 f"{cell(c['visit_top5_share']['mean'], c['visit_top5_share']['sd'], 15, 3)} "
                 f"{1.0:12.3f}")
    dm = res["d_crit_measured"]
    dt = res["d_crit_theory"]
    per = ", ".join("n/a" if d is None else f"{d:.3g}" for d in res["d_crit_seeds"])
    lines.append(f"D_crit theory (linear stability, n q T / gamma"
                 f"{' with saturation' if p['saturation'] else ''}): {dt:.4g}")
    if dm is None:
        lines.append("D_crit measured: the top-5 % share never fell half-way to the control "
                     "inside the grid")
    else:
        lines.append(f"D_crit measured (top-5 % share half-way to control): {dm:.4g} "
                     f"= {dm / dt:.2f} x theory; per seed: {per}")
    df = res.get("d_crit_fluctuation")
    if df is None:
        lines.append("D_crit from fluctuations: no disordered D with a measurable enhancement")
    else:
        each = ", ".join(f"{e:.3g} (D={d:.3g})" for d, e in res["d_crit_fluctuation_each"])
        lines.append(f"D_crit from fluctuations above it, D (1 - var_ctrl/var): {df:.4g} = "
                     f"{df / dt:.2f} x theory; each: {each}")
    lines.append(f"({res['n_seeds'] * (len(res['D']) + 1)} runs in {res['wall_time_s']:.1f} s)")
    return "\n".join(lines)


# --------------------------------------------------------------------------- Fig. 5

def run_lattice_scenario(scenario=None, picture=None, seed: int | None = None,
                         steps: int | None = None) -> dict:
    """Run a ``model: active_walker`` scenario (path, dict or None = bundled Fig. 5).

    Writes the grey-scale picture of the frequency of use to ``picture`` (PNG) if given.
    Returns the parameters, trail statistics, D_crit of the theory, D / D_crit and the
    wall time. Bad lattice fields -> ValueError naming the field.
    """
    sc = lattice_scenario(scenario)
    params = lattice_params_from_scenario(sc, seed=seed, steps=steps)
    t0 = time.perf_counter()
    model = LatticeModel(params).run()
    wall = time.perf_counter() - t0
    stats = trail_statistics(model)
    dc = d_crit_theory(params)
    out = {"name": sc.get("name", ""), "model": MODEL_NAME, "params": params.as_dict(),
           "steps_done": model.t, "statistics": stats, "d_crit_theory": dc,
           "D_over_Dcrit": params.D / dc if dc > 0 else None, "wall_time_s": wall}
    if picture:
        title = (f"{sc.get('name', 'non-directed trails')}: {params.n_walkers} walkers, "
                 f"{model.t} steps, D = {params.D:g} = {params.D / dc:.2f} D_crit "
                 f"(top-5 % share {stats['top5_share']:.2f})")
        out["picture"] = draw_lattice(model.visits, picture, title, params.spacing)
    return out


# --------------------------------------------------------------------------- paper rule
#: p_random of the paper-rule sweep (share of random steps)
P_RANDOM = (0.05, 0.1, 0.2, 0.35, 0.5, 0.8, 1.0)


def sweep_paper_rule(params: LatticeParams, p_values=P_RANDOM, seeds=3,
                     executor: Executor | None = None) -> dict:
    """The paper's own model: its verbal choice rule (``rule: paper``), linear
    production (no saturation) and a lattice with edges (reflecting boundary), the Fig.
    5 set-up otherwise; trail statistics against the share of random steps p_random,
    and the no-feedback control."""
    base = params.replace(rule="paper", saturation=0.0, boundary="reflecting")
    seeds = [base.seed + s for s in range(int(seeds))]
    jobs = [base.replace(p_random=float(pr), seed=s) for pr in p_values for s in seeds]
    jobs += [base.replace(feedback=False, seed=s) for s in seeds]
    with opened(executor) as ex:
        stats = ex.map(lattice_statistics, jobs, "paper-rule")
    rows = []
    for i, pr in enumerate(p_values):
        st = stats[i * len(seeds):(i + 1) * len(seeds)]
        rows.append({"p_random": float(pr), **{k: _mean_sd([x[k] for x in st])
                                               for k in ("top5_share", "coverage",
                                                         "n_segments")}})
    ctrl = stats[len(p_values) * len(seeds):]
    return {"params": base.as_dict(), "seeds": seeds, "rows": rows,
            "control": {k: _mean_sd([x[k] for x in ctrl])
                        for k in ("top5_share", "coverage", "n_segments")}}


# --------------------------------------------------------------------------- experiment
def exp_nondirected(seeds: int = 3, out: str | None = None,
                    executor: Executor | None = None) -> dict:
    """Non-directed active walkers on the lattice ([HMS94] Fig. 5): ``sweep_D`` of the
    bundled scenario (Boltzmann rule, saturation, periodic: extensions), trail
    statistics against D, D_crit measured vs theory; and the paper's own rule
    (``sweep_paper_rule``)."""
    res = sweep_D(lattice_params_from_scenario(None), None, seeds, executor)
    res["paper_rule"] = sweep_paper_rule(lattice_params_from_scenario(None), P_RANDOM,
                                         seeds, executor)
    figs = []
    if out:
        os.makedirs(out, exist_ok=True)
        path = plot_sweep(res, os.path.join(out, "nondirected.png"))
        shrink_png(path)
        figs.append(path)
    res["figures"] = figs
    res["name"] = "nondirected"
    return res
