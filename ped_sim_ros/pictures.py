"""Pictures of a run, in the style of the paper's figures (matplotlib, Agg, no display).

``draw_crowd``: walkers as arrows coloured by flow, length proportional to speed, walls
drawn (paper Fig. 2-4); optionally the trail potential underneath in grey (Fig. 5 style).
"""
from __future__ import annotations

import os

import numpy as np

FLOW_COLOURS = ["#1f3a93", "#d35400", "#1e8449", "#8e44ad", "#c0392b", "#117a65",
                "#7d6608", "#2e4053"]


def flow_rgba(flow: np.ndarray) -> np.ndarray:
    """(N, 4) float32 colours per flow index, shared by pictures and RViz markers."""
    from matplotlib.colors import to_rgba
    table = np.array([to_rgba(c) for c in FLOW_COLOURS], np.float32)
    return table[np.asarray(flow, int) % len(table)]


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def draw_crowd(path, pos, vel, flow, segments=None, bounds=None, title="",
               trail=None, trail_extent=None, occupancy=None, flow_names=None,
               areas=()):
    """Write a PNG. pos/vel (N,2), flow (N,), segments (M,4) walls, trail (H,W) V_tr with
    row 0 at the bottom (drawn in grey, darker = stronger trail)."""
    plt = _plt()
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
    fig, ax = plt.subplots(figsize=(max(4.0, w * scale) + 0.5, max(2.5, h * scale) + 0.8),
                           dpi=110)
    if trail is not None:
        t = np.asarray(trail, float)
        m = np.nanmax(np.abs(t)) if t.size else 0.0
        ax.imshow(-t / m if m > 0 else t, origin="lower", cmap="Greys", vmin=0, vmax=1,
                  extent=trail_extent or (xmin, xmax, ymin, ymax), interpolation="nearest")
    if occupancy is not None:
        occ = occupancy
        hgt, wid = occ.data.shape
        ext = (occ.origin[0], occ.origin[0] + wid * occ.resolution,
               occ.origin[1], occ.origin[1] + hgt * occ.resolution)
        ax.imshow(np.ma.masked_where(~occ.occupied_mask(), np.ones_like(occ.data, float)),
                  origin="lower", cmap="gray_r", vmin=0, vmax=1.5, extent=ext,
                  interpolation="nearest")
    if segments is not None and len(segments):
        from matplotlib.collections import LineCollection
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
            from matplotlib.lines import Line2D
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
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def _draw_area(ax, area):
    from matplotlib.patches import Circle, Rectangle, Polygon
    kind, data = getattr(area, "kind", None), getattr(area, "data", None)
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
