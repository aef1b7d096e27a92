"""Pictures of a run in the style of the paper's figures, and the plumbing of the
studies' figures (matplotlib's object API: files only, no window, no global state).

* ``draw_crowd``: walkers as arrows coloured by flow, length proportional to speed,
  walls drawn (paper Fig. 2-4); ``snapshot``: the same of a scene at time t;
* ``draw_trail_picture``: the trail potential V_tr in grey with the entry points
  marked (paper Fig. 5 style);
* ``draw_lattice``: per-site values on the hexagonal lattice of the non-directed model;
* ``new_figure``, ``save`` and ``shrink_png`` for the experiments' figures.
"""
from __future__ import annotations

import math
import os

import numpy as np
from matplotlib.collections import LineCollection, PolyCollection
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Polygon, Rectangle
from PIL import Image

from ped_sim_ros.core.lattice import SQRT3_2, site_xy
from ped_sim_ros.studies.scenes import run_scene

FLOW_COLOURS = ["#1f3a93", "#d35400", "#1e8449", "#8e44ad", "#c0392b", "#117a65",
                "#7d6608", "#2e4053"]


# --------------------------------------------------------------------------- plumbing
def new_figure(nrows: int = 1, ncols: int = 1, figsize=None, dpi=None, **subplots):
    """(figure, axes) like ``pyplot.subplots``, without pyplot."""
    fig = Figure(figsize=figsize, dpi=dpi)
    return fig, fig.subplots(nrows, ncols, **subplots)


def save(fig, out: str | None, name: str) -> str | None:
    """Write ``fig`` as ``out``/``name`` at 80 dpi (nothing without ``out``)."""
    if not out:
        return None
    os.makedirs(out, exist_ok=True)
    path = os.path.join(out, name)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    return path


def shrink_png(path, max_width: int = 900) -> None:
    """Re-save a PNG at most ``max_width`` px wide (keeps docs/results small)."""
    with Image.open(path) as img:
        if img.width <= max_width:
            return
        small = img.convert("RGB").resize(
            (max_width, max(1, round(img.height * max_width / img.width))), Image.LANCZOS)
    small.save(path, optimize=True)


def _makedirs_for(path) -> str:
    path = str(path)
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    return path


# --------------------------------------------------------------------------- crowd
def flow_rgba(flow: np.ndarray) -> np.ndarray:
    """(N, 4) float32 colours per flow index."""
    table = np.array([to_rgba(c) for c in FLOW_COLOURS], np.float32)
    return table[np.asarray(flow, int) % len(table)]


def draw_crowd(path, pos, vel, flow, segments=None, bounds=None, title="",
               flow_names=None, areas=()):
    """Write a PNG. pos/vel (N,2), flow (N,), segments (M,4) walls, ``areas`` (sources,
    goals: ``core.geometry.Area``) dashed."""
    pos = np.asarray(pos, float).reshape(-1, 2)
    vel = np.asarray(vel, float).reshape(-1, 2)
    flow = np.asarray(flow, int).reshape(-1)
    if bounds is None:
        lo = pos.min(0) - 1 if len(pos) else np.zeros(2)
        hi = pos.max(0) + 1 if len(pos) else np.ones(2)
        bounds = (lo[0], lo[1], hi[0], hi[1])
    xmin, ymin, xmax, ymax = bounds
    w, h = xmax - xmin, ymax - ymin
    scale = 12.0 / max(w, h)
    fig, ax = new_figure(figsize=(max(4.0, w * scale) + 0.5, max(2.5, h * scale) + 0.8),
                         dpi=110)
    if segments is not None and len(segments):
        segs = np.asarray(segments, float).reshape(-1, 2, 2)
        ax.add_collection(LineCollection(segs, colors="k", linewidths=2.0))
    for a in areas:
        _draw_area(ax, a)
    if len(pos):
        cols = flow_rgba(flow)
        ax.quiver(pos[:, 0], pos[:, 1], vel[:, 0], vel[:, 1], color=cols, angles="xy",
                  scale_units="xy", scale=1.0, width=0.0025 * max(1.0, 20 / max(w, h)),
                  headwidth=3.5, headlength=4, minlength=0.3)
        ax.scatter(pos[:, 0], pos[:, 1], s=4, c=cols, linewidths=0)
        if flow_names:
            handles = [Line2D([], [], color=flow_rgba([i])[0], lw=3, label=n)
                       for i, n in enumerate(flow_names) if np.any(flow == i)]
            if handles:
                ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.8)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(_makedirs_for(path))
    return path


def _draw_area(ax, area):
    kind, data = area.kind, area.data
    style = dict(fill=False, ls="--", lw=0.8, ec="#888888")
    if kind == "rect":
        x0, y0, x1, y1 = data
        ax.add_patch(Rectangle((min(x0, x1), min(y0, y1)), abs(x1 - x0), abs(y1 - y0), **style))
    elif kind == "circle":
        ax.add_patch(Circle((data[0], data[1]), data[2], **style))
    elif kind == "point":
        ax.plot([data[0]], [data[1]], "x", color="#888888")
    elif kind == "polygon":
        ax.add_patch(Polygon(np.asarray(data, float), closed=True, **style))


def snapshot(data, params, seed, t, out, name, title, view=None):
    """Walkers of scene ``data`` at time t (arrows, paper Fig. 2-4 style), shrunk."""
    if not out:
        return None
    run = run_scene(data, params, seed)
    run.advance(t)
    s = run.sim.state
    path = os.path.join(out, name)
    draw_crowd(path, s.pos, s.vel, s.flow, run.sim.segments,
               view or run.scenario.world.bounds, title=title,
               flow_names=[f.name for f in run.scenario.flows])
    shrink_png(path)
    return path


# --------------------------------------------------------------------------- trails
def draw_trail_picture(sim, trail, path: str, entries=None, title: str | None = None
                       ) -> str:
    """Grey-scale picture of V_tr of ``trail`` (a ``core.trail.TrailField``; darker =
    deeper trail, like the paper's Fig. 5) with the ``entries`` (k, 2) marked and the
    walkers of ``sim`` as dots."""
    f = trail.field64()
    H, W = f.shape
    x0, y0 = trail.origin
    ext = (x0, x0 + W * trail.resolution, y0, y0 + H * trail.resolution)
    depth = -f
    top = np.percentile(depth[depth > 0], 99.5) if np.any(depth > 0) else 1.0
    w = ext[1] - ext[0]
    h = ext[3] - ext[2]
    sc = 7.0 / max(w, h)
    fig, ax = new_figure(figsize=(w * sc + 0.6, h * sc + 0.9), dpi=120)
    ax.imshow(np.clip(depth / top, 0, 1), origin="lower", cmap="Greys", vmin=0, vmax=1,
              extent=ext, interpolation="bilinear")
    st = sim.state
    if st.n:
        ax.plot(st.pos[:, 0], st.pos[:, 1], ".", ms=3, color="#d35400", label="walkers")
    if entries is not None:
        e = np.asarray(entries, float).reshape(-1, 2)
        ax.plot(e[:, 0], e[:, 1], "o", ms=9, mfc="none", mec="#1f3a93", mew=2,
                label="entry points")
        for k, (x, y) in enumerate(e):
            ax.annotate("ABCDEFGH"[k % 8], (x, y), xytext=(6, 6),
                        textcoords="offset points", color="#1f3a93", fontsize=11)
    p = trail.params
    ax.set_title(title or f"trail potential, t = {sim.time:.0f} s  (q = {p.q:g} 1/s, "
                          f"T = {p.T:g} s; black = -V_tr >= {top:.3g} m^2/s^2)",
                 fontsize=9)
    ax.set_xlim(ext[0], ext[1])
    ax.set_ylim(ext[2], ext[3])
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    return path


# --------------------------------------------------------------------------- lattice
def _hexagons(W: int, H: int, spacing: float = 1.0) -> np.ndarray:
    """(W*H, 6, 2) vertices of each site's hexagonal cell (pointy top, circumradius a/sqrt3)."""
    c = site_xy(np.arange(W * H), W, spacing)
    ang = np.pi / 6 + np.arange(6) * np.pi / 3
    r = spacing / math.sqrt(3.0)
    return c[:, None, :] + r * np.stack([np.cos(ang), np.sin(ang)], axis=1)[None]


def draw_lattice(values: np.ndarray, path, title: str = "", spacing: float = 1.0,
                 label: str = "frequency of use") -> str:
    """Grey-scale picture of per-site values (H, W) on the hexagonal lattice.

    Each site is drawn as its hexagonal cell at its true position (offset rows, so the
    picture is the W a x H a sqrt(3)/2 rectangle); dark = large value. Grey level
    sqrt(value / max) so that minor trails stay visible next to major ones.
    """
    v = np.asarray(values, dtype=np.float64)
    H, W = v.shape
    vmax = float(v.max()) if v.size and v.max() > 0 else 1.0
    w_m, h_m = W * spacing, H * spacing * SQRT3_2
    fig, ax = new_figure(figsize=(7.0, 7.0 * h_m / w_m + 0.6))
    pc = PolyCollection(_hexagons(W, H, spacing), array=np.sqrt(np.clip(v.ravel(), 0, None)
                                                               / vmax),
                        cmap="Greys", edgecolors="none")
    pc.set_clim(0.0, 1.0)
    ax.add_collection(pc)
    ax.set_xlim(0, w_m)
    ax.set_ylim(0, h_m)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    ax.set_title(title, fontsize=9)
    cb = fig.colorbar(pc, ax=ax, fraction=0.04, pad=0.02)
    cb.set_label(f"sqrt({label} / max), max = {vmax:.4g}", fontsize=8)
    fig.tight_layout()
    path = _makedirs_for(path)
    fig.savefig(path, dpi=110)
    return path
