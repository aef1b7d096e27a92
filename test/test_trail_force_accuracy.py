"""The trail force -grad V_tr against the analytic gradient of the stamped footprints.

``core.trail`` stamps each footprint's exact gradient beside its potential and carries
the four cell-centre gradients around a walker to it along their own log-gradients
(``trail_lookup.stored_gradient_at``). Measured here at the defaults (0.25 m grid, the paper's
footprint sigma = 0.3 m, cut at 5 sigma, step time 2 s), against the same footprints
summed analytically (forces.ellipse_b_grad), at random points where V_tr is above 1 %
of its deepest value. The central differences of the cell values used before were off
by 20 % (median) on the sparse set below, 59 % at the 90th percentile.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from ped_sim_ros.core import forces
from ped_sim_ros.core.params import TrailParams
from ped_sim_ros.core.trail import TrailField

DT, STEP_TIME, SIGMA = 0.05, 2.0, 0.3


def analytic(points, prints, sigma=SIGMA, cut=5 * SIGMA, amp=2.1):
    """V and grad V of sum_k -dt V0 e^{-b_k/sigma} (q = 1), b_k <= cut, at the points."""
    V = np.zeros(len(points))
    G = np.zeros((len(points), 2))
    for x, y, sx, sy in prints:
        for i, (px, py) in enumerate(points):
            b, gx, gy = forces.ellipse_b_grad(px - x, py - y, sx, sy)
            if b <= cut:
                e = -DT * amp * math.exp(-b / sigma)
                V[i] += e
                G[i, 0] -= e / sigma * gx
                G[i, 1] -= e / sigma * gy
    return V, G


def laid(prints_v, res=0.25):
    """A field over 20 x 20 m with one stamp per (x, y, vx, vy)."""
    tf = TrailField(TrailParams(enabled=True, q=1.0, T=1e6, resolution=res, sigma=SIGMA,
                                cutoff=5 * SIGMA), (0, 0, 20, 20), parallel=False)
    for x, y, vx, vy in prints_v:
        tf.produce([[x, y]], [[vx, vy]], dt=DT, step_time=STEP_TIME)
    return tf, [(x, y, vx * STEP_TIME, vy * STEP_TIME) for x, y, vx, vy in prints_v]


def errors(tf, prints, points):
    V, G = analytic(points, prints)
    keep = np.abs(V) > 0.01 * np.abs(V).max()
    g = tf.gradient_at(points[keep])
    G = G[keep]
    rel = np.hypot(*(g - G).T) / np.hypot(*G.T)
    ang = np.degrees(np.abs(np.arctan2(g[:, 0] * G[:, 1] - g[:, 1] * G[:, 0],
                                       (g * G).sum(axis=1))))
    return rel, ang


def sparse_prints(seed):
    """Eight footprints, half of standing walkers (s = 0), half walking (0.6-1.6 m/s)."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(8):
        v = 0.0 if k % 2 else rng.uniform(0.6, 1.6)
        a = rng.uniform(0, 2 * math.pi)
        out.append((*rng.uniform(6, 14, 2), v * math.cos(a), v * math.sin(a)))
    return out


def test_stamped_gradient_is_the_analytic_gradient_at_the_cell_centres():
    tf, prints = laid(sparse_prints(0))
    xs, ys = tf.cell_centres()
    X, Y = np.meshgrid(xs[24:56], ys[24:56])
    pts = np.column_stack([X.ravel(), Y.ravel()])
    _, G = analytic(pts, prints)
    rows, cols = np.meshgrid(np.arange(24, 56), np.arange(24, 56), indexing="ij")
    got = np.column_stack([tf.graw_x[rows, cols].ravel(), tf.graw_y[rows, cols].ravel()])
    got *= tf.scale
    # the stamp's b is the plain formula with grad b clamped at 1e-4 m of a ridge: a
    # cell centre that close to one would differ; none is here
    assert np.abs(got - G).max() <= 1e-9 * np.abs(G).max()


def test_force_at_random_points_is_accurate_at_the_defaults():
    """Three sets of sparse footprints, ~1300 points: median error < 2 % and median
    direction error < 3 degrees (the targets of issue 14; measured 1.6 %, 0.22 deg,
    90th percentiles 22 % and 4.5 deg: the points next to a footprint's ridge, where the
    exact gradient flips across a line no grid resolves)."""
    rel, ang = [], []
    for seed in range(3):
        tf, prints = laid(sparse_prints(seed))
        pts = np.random.default_rng(100 + seed).uniform(2, 18, (3000, 2))
        r, a = errors(tf, prints, pts)
        rel.append(r)
        ang.append(a)
    rel, ang = np.concatenate(rel), np.concatenate(ang)
    assert len(rel) > 1000
    assert np.median(rel) < 0.02
    assert np.median(ang) < 3.0


def test_force_beside_a_laid_trail():
    """A trail of 30 walkers (lateral spread 0.25 m, one stamp every 0.2 s): within 1 m
    of it the footprints' ridges are dense, the exact gradient flips sign across each of
    them, and a 0.25 m grid cannot follow every flip: median error 7.3 %, direction
    0.09 deg (90th percentiles 115 % and 3.1 deg; the central differences used before
    gave a median of 22 %, 0.1 deg). This misses the issue's 2 % target; the bounds here
    keep the measured median with margin: 10 % and 1 deg."""
    rng = np.random.default_rng(0)
    prints = []
    for _ in range(30):
        off = rng.normal(0, 0.25)
        v = rng.normal(1.34, 0.2)
        for u in np.arange(2, 18, v * DT * 4):
            prints.append((u, 10 + off, v, 0.0))
    tf, prints_s = laid(prints)
    pts = np.column_stack([rng.uniform(4, 16, 2000), 10 + rng.uniform(-1, 1, 2000)])
    rel, ang = errors(tf, prints_s, pts)
    assert np.median(rel) < 0.10 and np.median(ang) < 1.0


@pytest.mark.parametrize("res", [0.25, 0.1])
def test_a_single_standing_footprint_is_carried_exactly_along_its_exponential(res):
    """One standing walker: away from its centre V = -A e^{-r/sigma} is exponential
    along every ray, which the carried corner gradients reproduce up to the curvature
    of the iso-lines: error < 2 % (median) and < 10 % at the 90th percentile at points
    farther than one cell from the centre."""
    tf, prints = laid([(10.0, 10.0, 0.0, 0.0)], res=res)
    rng = np.random.default_rng(1)
    a = rng.uniform(0, 2 * math.pi, 2000)
    r = rng.uniform(2 * res, 1.4, 2000)
    pts = np.column_stack([10 + r * np.cos(a), 10 + r * np.sin(a)])
    rel, _ = errors(tf, prints, pts)
    assert np.median(rel) < 0.02 and np.percentile(rel, 90) < 0.10
