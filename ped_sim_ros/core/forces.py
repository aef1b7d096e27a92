"""Force laws of the social force model, written as the paper's equations.

[HMS94] Helbing, Molnar, Schweitzer (1994), equation labels of the .tex:

* driving term (Eq3):        f0 = (v0 e - v) / tau
* border repulsion (Eq4):    f_B = -grad_r U(|r - r_B|),  U(d) = U0 exp(-d/R)
  (functional form and values from [HM95] Phys. Rev. E 51, 4282)
* pedestrian repulsion (Eq5, Eq6): f_ab = -grad_{r_ab} V(b(r_ab)),  V(b) = V0 exp(-b/sigma)
* ellipse semi-minor axis (Eq7):
      2b = sqrt((|r| + |r - s|)^2 - |s|^2),   r = r_a - r_b,   s = v_b * step_time
  whose exact gradient follows from d(2b) = A dA / (2b), A = |r| + |r - s|:
      grad_r b = A / (4b) * (r/|r| + (r - s)/|r - s|)
* perception [HM95]: a force whose source lies outside the field of view (angle 2phi
  around the desired direction e_a) is weighted by c:
      w = 1 if e_a . (-f) >= |f| cos(phi) else c

The axis s of beta's ellipse is chosen by ``SocialForceParams.ellipse_axis`` and built
before the kernel runs (``ellipse_steps``):

* ``desired`` -- s = |v_b| step_time e_b with e_b beta's *desired* direction: Eq7 as the
  paper writes it ("v_beta Delta t e_beta", e_beta defined in item 1 as the desired
  direction; [HM95] writes the same). This is the paper's formula.
* ``velocity`` -- s = v_b step_time, beta's *actual* velocity: the ellipse points where
  beta is going (the paper's text: "directed into the direction of motion"; most later
  implementations). The two agree whenever beta walks where it wants to.

b without cancellation (docs/physics.md, "Ellipse"): with t = r - s, A^2 - s^2 =
2 (|r||t| + r.t), and by Lagrange's identity |r||t| + r.t = (r x s)^2 / (|r||t| - r.t).
The first form is used where r.t >= 0, the second where r.t < 0 (between the foci, the
only place where the first cancels), so b is exact to rounding down to b ~ 1e-300 and
grad b = A/(4b) (e1 + e2) keeps its limit on the focal segment, where b -> 0 and
|grad b| -> |s| / (2 sqrt(u (|s| - u))) across the segment (u: the distance along it);
see ``B_MIN``. Everything here is plain numba, no ROS, usable and testable alone.

The scalar laws come first; the pair kernel (``social_forces_parallel`` / ``_serial``)
sums them for every walker (Eq8) over the cell lists of ``neighbours`` and the border
buckets of ``borders``, its arguments grouped as ``_forces_range`` describes.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from .borders import end_is_covered
from .neighbours import wrap_x
from .space import cell_index, nearest_with_end
from .threads import chunk, twins

#: Below this semi-minor axis (m) the gradient is scaled by b / B_MIN, so it falls to 0
#: on the focal segment itself, where b has a kink (its gradient jumps between the two
#: lateral limits +-|s| / (2 sqrt(u (|s| - u))) and 0 is the symmetric choice). With the
#: cancellation-free b the formula is exact to rounding far below this: at 1e-9 m the
#: neglected part of e1 + e2 (rounding 1e-16 times A / 4b) is < 1e-6 of the force.
B_MIN = 1e-9


@njit(cache=True, inline="always")
def _four_b2(rx, ry, sx, sy, d1, d2):
    """(2b)^2 = A^2 - |s|^2 of Eq7 without cancellation (module docstring):
    2 (d1 d2 + r.t) where r.t >= 0, 2 (r x s)^2 / (d1 d2 - r.t) where r.t < 0."""
    dot = rx * (rx - sx) + ry * (ry - sy)
    pp = d1 * d2
    cr = sx * ry - sy * rx
    q_out = 2.0 * (pp + dot)
    q_in = 2.0 * cr * cr / max(pp - dot, 1e-300)
    q = q_out if dot >= 0.0 else q_in
    return max(q, 0.0)


@njit(cache=True)
def ellipse_b(rx, ry, sx, sy):
    """Semi-minor axis b of Eq7 for relative position r = (rx, ry) and step s = (sx, sy)."""
    d1 = math.sqrt(rx * rx + ry * ry)
    d2 = math.sqrt((rx - sx) ** 2 + (ry - sy) ** 2)
    return 0.5 * math.sqrt(_four_b2(rx, ry, sx, sy, d1, d2))


@njit(cache=True)
def ellipse_b_grad(rx, ry, sx, sy):
    """(b, db/drx, db/dry) of Eq7; the gradient is exact (see module docstring).

    Returns a zero gradient at r = 0 or r = s (the foci), where b's gradient is undefined;
    within B_MIN of the focal segment it is scaled by b / B_MIN (``B_MIN``).
    """
    d1 = math.sqrt(rx * rx + ry * ry)
    dx2 = rx - sx
    dy2 = ry - sy
    d2 = math.sqrt(dx2 * dx2 + dy2 * dy2)
    a = d1 + d2
    b = 0.5 * math.sqrt(_four_b2(rx, ry, sx, sy, d1, d2))
    if d1 == 0.0 or d2 == 0.0:
        return b, 0.0, 0.0
    bb = b if b > B_MIN else B_MIN
    k = a / (4.0 * bb)
    return b, k * (rx / d1 + dx2 / d2), k * (ry / d1 + dy2 / d2)


def focal_limit(u: float, step: float) -> float:
    """|grad b| on the focal segment, approached from either side: |s| / (2 sqrt(u (|s| -
    u))), u in (0, |s|) the distance from r_b along s (from 2b = |s| h / sqrt(u (|s| - u))
    + O(h^3) at lateral distance h). The test of the clamp compares with it."""
    return step / (2.0 * math.sqrt(u * (step - u)))


def ellipse_steps(vel: np.ndarray, edes: np.ndarray, n: int, axis: str) -> np.ndarray:
    """The velocities whose multiple s = u * step_time is each walker's ellipse axis (Eq7):
    ``velocity`` -> v_b itself (the array, not a copy); ``desired`` -> |v_b| e_b, the
    paper's v_b Delta t e_b (a new array; a walker without a desired direction gets a
    circle, s = 0)."""
    if axis == "velocity":
        return vel
    out = np.zeros((max(n, 0), 2))
    if n:
        sp = np.sqrt((vel[:n] ** 2).sum(axis=1))
        out[:] = edes[:n] * sp[:, None]
    return out


@njit(cache=True)
def repulsion_potential(rx, ry, sx, sy, V0, sigma):
    """V(b) = V0 exp(-b/sigma) of Eq5/Eq6 for one pair (used by tests and the trail stamp)."""
    return V0 * math.exp(-ellipse_b(rx, ry, sx, sy) / sigma)


@njit(cache=True)
def pair_force(rx, ry, sx, sy, V0, sigma):
    """f_ab = -grad_r V0 exp(-b/sigma) = (V0/sigma) exp(-b/sigma) grad_r b   (Eq5)."""
    b, gx, gy = ellipse_b_grad(rx, ry, sx, sy)
    m = V0 / sigma * math.exp(-b / sigma)
    return b, m * gx, m * gy


@njit(cache=True)
def robot_force(rx, ry, sx, sy, radius, V0, sigma, b_cut):
    """Force of a robot on a walker at r = (rx, ry) from the robot's centre, unweighted:
    the robot repels as a pedestrian would (Eq5-Eq7, its ellipse along s = its velocity
    times step_time) whose body has ``radius``: V0 exp(-(b - radius)^+ / sigma).
    (0, 0) beyond the cutoff b_cut. The crowd kernel and core/socnav.py share it."""
    b, gbx, gby = ellipse_b_grad(rx, ry, sx, sy)
    be = b - radius
    if be < 0.0:
        be = 0.0
    if be > b_cut:
        return 0.0, 0.0
    m = V0 / sigma * math.exp(-be / sigma)
    return m * gbx, m * gby


@njit(cache=True)
def view_weight(ex, ey, fx, fy, cos_phi, c):
    """Perception weight w(e, -f) of [HM95]: 1 inside the view cone, c outside."""
    fn = math.sqrt(fx * fx + fy * fy)
    if -(ex * fx + ey * fy) >= fn * cos_phi:
        return 1.0
    return c


@njit(cache=True)
def border_force(dx, dy, U0, R):
    """f_B = -grad U0 exp(-d/R) for the vector (dx, dy) = r_a - r_B from the border (Eq4)."""
    d = math.sqrt(dx * dx + dy * dy)
    if d == 0.0:
        return 0.0, 0.0
    m = U0 / R * math.exp(-d / R) / d
    return m * dx, m * dy


def interaction_radius(cutoff_b: float, s_max: float) -> float:
    """Largest centre distance |r| at which b <= cutoff_b, for steps up to s_max.

    From 2b = sqrt(A^2 - s^2) <= 2 b_c  =>  A <= sqrt(4 b_c^2 + s^2), and
    |r| - |r - s| <= s  =>  2|r| <= A + s. The neighbour grid uses this as cell size.
    """
    return 0.5 * (math.sqrt(4.0 * cutoff_b ** 2 + s_max ** 2) + s_max)


def cutoff_force_error(cutoff_b: float, V0: float, sigma: float, step: float = 0.0) -> float:
    """Largest force (m/s^2) one neglected pair could have exerted (Eq5-Eq7 at b = b_c):
    (V0/sigma) e^{-b_c/sigma} |grad b|, |grad b| at most A/b_c = sqrt(1 + s^2/(4 b_c^2))
    for a partner whose step is ``step`` = |s| = v_b step_time.

    |grad b| is 1 on the ellipse's minor axis and grows towards the ends of its major axis,
    where it is A/b_c (A the semi-major axis); the perception weight is at most 1. With
    step = 0 this is the minor-axis value (V0/sigma) e^{-b_c/sigma}: 0.0089 m/s^2 with
    HM95's V0 = 2.1 at b_c = 2 m, 0.011 with the default V0 = 2.5, 0.4 % of the driving
    acceleration v0/tau = 2.7 m/s^2. A walker at 1.34 m/s has s = 1.07 m with the default
    step time 0.8 s (x 1.035) and 2.68 m with HM95's 2 s (x 1.20); test_core checks every
    neglected pair of a random crowd against it.
    """
    return V0 / sigma * math.exp(-cutoff_b / sigma) * math.sqrt(
        1.0 + step * step / (4.0 * cutoff_b * cutoff_b))


def law_parameters(p) -> tuple:
    """The ``law`` group of the pair kernel from a ``params.SocialForceParams``:
    (V0, sigma, step_time, b_c, cos phi, c, U0, R, wall cutoff)."""
    return (p.V0, p.sigma, p.step_time, p.cutoff, p.cos_phi, p.c, p.U0, p.R, p.wall_cutoff)


#: fast-math flags of the vectorised pair loop: reassociation (vector reduction),
#: contraction (FMA), approximate reciprocals; no assumption that values are finite.
_VEC_MATH = {"reassoc", "contract", "arcp", "nsz", "afn"}


@njit(cache=True, fastmath=_VEC_MATH, inline="always")
def exp_neg(x):
    """exp(-x) for 0 <= x <= ~10 without a libm call, so loops around it vectorise:
    exp(-x) = (exp(-x/32))^32 with a degree-7 Taylor polynomial for exp(-x/32).
    Relative error < 1e-8 for x <= b_c/sigma = 6.7 and < 2e-7 up to 10 (the
    polynomial's remainder (x/32)^8/8! times the 32-fold amplification of the
    squarings; test_core checks it against math.exp)."""
    y = -x * (1.0 / 32.0)
    p = 1.0 + y * (1.0 + y * (0.5 + y * (1.0 / 6.0 + y * (1.0 / 24.0 + y * (
        1.0 / 120.0 + y * (1.0 / 720.0 + y * (1.0 / 5040.0)))))))
    p = p * p
    p = p * p
    p = p * p
    p = p * p
    return p * p


@njit(cache=True, fastmath=_VEC_MATH, error_model="numpy")
def _pair_sum(brx, bry, bsx, bsy, m, ex, ey, V0, sigma, b_cut, cos_phi, c):
    """sum_b w f_ab (Eq5-Eq7, perception weight) over m partners given by their relative
    position r = r_a - r_b and step s_b; the same algebra as ``pair_force`` and
    ``view_weight``, written without branches. error_model="numpy" drops numba's
    zero-division checks (every divisor here is bounded away from 0), without which
    LLVM does not vectorise the loop: 9.4 -> 6.9 ms per step at 10,000 walkers,
    2 /m^2, one thread (bench scene ``corridor``).

    Two square roots and two divisions fewer than the formulas as written, per pair
    (the divider is the loop's bottleneck: 8.1 -> 7.0 ns per pair, 48 partners, one
    thread, AMD EPYC): the three quotients of the gradient, A/(4b) * (r/d1 + t/d2),
    are one, A (r d2 + t d1) / (4 b d1 d2); and the perception test
    -(e.f) >= |f| cos(phi) is compared in signed squares, u|u| >= |f|^2 cos(phi)
    |cos(phi)| (x -> x|x| is increasing, so the two agree but for rounding), which
    needs no |f|."""
    ax = 0.0
    ay = 0.0
    inv_sigma = 1.0 / sigma
    amp = V0 * inv_sigma
    cc = cos_phi * abs(cos_phi)
    for q in range(m):
        rx = brx[q]
        ry = bry[q]
        sx = bsx[q]
        sy = bsy[q]
        d1 = math.sqrt(rx * rx + ry * ry)
        dx2 = rx - sx
        dy2 = ry - sy
        d2 = math.sqrt(dx2 * dx2 + dy2 * dy2)
        a = d1 + d2
        # b without cancellation (``_four_b2``, written out so the loop stays branch-free)
        dot = rx * dx2 + ry * dy2
        pp = d1 * d2
        cr = sx * ry - sy * rx
        q_in = 2.0 * cr * cr / max(pp - dot, 1e-300)
        q = 2.0 * (pp + dot) if dot >= 0.0 else q_in
        b = 0.5 * math.sqrt(max(q, 0.0))
        # zero gradient at the foci (d = 0), as ellipse_b_grad; b clamped at B_MIN
        on = (d1 > 0.0) & (d2 > 0.0) & (b <= b_cut)
        den = 4.0 * max(b, B_MIN) * pp if on else 1.0
        mag = amp * exp_neg(b * inv_sigma) * on * (a / max(den, 1e-300))
        fx = mag * (rx * d2 + dx2 * d1)
        fy = mag * (ry * d2 + dy2 * d1)
        u = -(ex * fx + ey * fy)
        w = c + (1.0 - c) * (u * abs(u) >= (fx * fx + fy * fy) * cc)
        ax += w * fx
        ay += w * fy
    return ax, ay


@njit(cache=True)
def _forces_range(lo, hi, acc, crowd, pairs, law, borders, robots):
    """Total social force per walker, [HMS94] Eq8:

        f_a = (v0_a e_a - v_a)/tau_a + sum_B f_aB + sum_b w f_ab + sum_robots w f_a,robot

    The arguments come in groups (tuples, built in ``Simulation.compute_accelerations``):

    * ``crowd`` = (pos, vel, edes, v0, tau): the walkers' arrays, edes = e_a of Eq3;
    * ``pairs`` = (cell_start, idx, src, maxc, x0, y0, cell, nx, ny, periodic, period):
      the cell lists of interaction ellipses (``neighbours.CellGrid.pack``: each walker
      beta listed in every cell its ellipse touches, so alpha scans its own cell only;
      src[beta] = [x, y, s_x, s_y]) and their grid;
    * ``law`` = ``law_parameters(params)``: V0, sigma, step_time, b_c, cos phi, c, U0, R,
      wall cutoff;
    * ``borders`` = ``borders.BorderField.arrays()``: segments, their buckets and the
      segments touching each end (the corner-aware nearest-point rule of ``borders``);
    * ``robots`` = (pos, vel, radius, V0): a robot repels like a pedestrian moving with
      the robot's velocity whose ellipse is widened by the robot radius:
      b_eff = max(b - radius, 0), with strength V0.

    Computes the rows lo..hi-1 of acc; each row is independent, so the drivers below
    split the rows over threads (prange) without races, and a row's result does not
    depend on the split. The rows are visited in their order, which ``Simulation``
    keeps sorted by cell: neighbours in a cell scan the same candidate list one after
    the other, and the state is read front to back.
    """
    pos, vel, edes, v0, tau = crowd
    cell_start, idx, src, maxc, gx0, gy0, gcell, gnx, gny, periodic, period = pairs
    V0, sigma, step_time, b_cut, cos_phi, c, U0, R, wall_cutoff = law
    segs, _, bstart, bitems, bx0, by0, bcell, bnx, bny, tstart, titems = borders
    rob_pos, rob_vel, rob_radius, V0_robot = robots
    brx = np.empty(maxc + 1)
    bry = np.empty(maxc + 1)
    bsx = np.empty(maxc + 1)
    bsy = np.empty(maxc + 1)
    inv_period = 1.0 / period if periodic else 0.0
    for i in range(lo, hi):
        px = pos[i, 0]
        py = pos[i, 1]
        ex = edes[i, 0]
        ey = edes[i, 1]
        # driving term, Eq3
        ax = (v0[i] * ex - vel[i, 0]) / tau[i]
        ay = (v0[i] * ey - vel[i, 1]) / tau[i]
        # pedestrians, Eq5-Eq7
        pxw = wrap_x(px, gx0, period) if periodic else px
        k = cell_index(pxw, py, gx0, gy0, gcell, gnx, gny)
        # Two passes over the candidates of alpha's cell. First r and s of each are
        # gathered into small contiguous buffers; then Eq5-Eq7 on all of them in a
        # branch-free loop that the compiler vectorises (exp as ``exp_neg``), where a
        # candidate outside the cutoff ellipse b <= b_c gets exactly 0. A filter that
        # compacted the candidates inside beta's circle (about half of them) before the
        # loop cost more than it saved: its store index depends on the previous test
        # (measured without it: 3.81 -> 3.58 ms per step, 10,000 walkers at 2 /m^2,
        # two threads). alpha itself is a candidate: r = 0, where the force is zero
        # (d1 = 0 below), so it adds nothing. Periodic: the minimum image of r (a
        # multiplication, not a division, per candidate).
        m = 0
        for jj in range(cell_start[k], cell_start[k + 1]):
            j = idx[jj]
            rx = pxw - src[j, 0]
            ry = py - src[j, 1]
            if periodic:
                rx -= period * np.rint(rx * inv_period)
            sx = src[j, 2]
            sy = src[j, 3]
            brx[m] = rx
            bry[m] = ry
            bsx[m] = sx
            bsy[m] = sy
            m += 1
        fpx, fpy = _pair_sum(brx, bry, bsx, bsy, m, ex, ey, V0, sigma, b_cut,
                             cos_phi, c)
        ax += fpx
        ay += fpy
        # robots: pedestrians with the robot's velocity and a body radius
        for r in range(rob_pos.shape[0]):
            rx = px - rob_pos[r, 0]
            ry = py - rob_pos[r, 1]
            fx, fy = robot_force(rx, ry, rob_vel[r, 0] * step_time,
                                 rob_vel[r, 1] * step_time, rob_radius[r], V0_robot,
                                 sigma, b_cut)
            if fx == 0.0 and fy == 0.0:
                continue
            w = view_weight(ex, ey, fx, fy, cos_phi, c)
            ax += w * fx
            ay += w * fy
        # borders, Eq4: the nearest point of each segment within the cutoff, unless a
        # segment touching it is nearer (``borders`` module docstring)
        if segs.shape[0] > 0:
            k = cell_index(px, py, bx0, by0, bcell, bnx, bny)
            for jj in range(bstart[k], bstart[k + 1]):
                s = bitems[jj]
                qx, qy, end = nearest_with_end(px, py, segs[s, 0], segs[s, 1],
                                               segs[s, 2], segs[s, 3])
                ddx = px - qx
                ddy = py - qy
                d = math.sqrt(ddx * ddx + ddy * ddy)
                if d > wall_cutoff:
                    continue
                if end >= 0 and end_is_covered(px, py, s, end, d, segs, tstart, titems):
                    continue
                fx, fy = border_force(ddx, ddy, U0, R)
                ax += fx
                ay += fy
        acc[i, 0] = ax
        acc[i, 1] = ay


def _drive(n, nchunk, crowd, pairs, law, borders, robots, acc):
    """Rows 0..n-1 of acc in ``nchunk`` chunks of consecutive rows."""
    for t in prange(nchunk):
        lo, hi = chunk(t, nchunk, n)
        _forces_range(lo, hi, acc, crowd, pairs, law, borders, robots)


#: All cores (prange over chunks of rows) and one core, for comparison; the same
#: results bit for bit (threads.py). The per-walker work is a plain function, so the
#: parallel transform never touches it.
SOCIAL_FORCES = twins(_drive)
social_forces_parallel, social_forces_serial = SOCIAL_FORCES
