"""Simplified active walker model of non-directed trail systems, [HMS94] Fig. 5.

The paper's last section ("Formation of non-directed trail systems"): walkers with no
destination and no memory move on a triangular lattice, leave delta-function markings
that decay, see the markings only within an angle of view ahead and step towards the
strongest one, or, through fluctuations, at random.

Continuum model ([HMS94] frank2 and the delta production term, diffgl)::

    dr_a/dt  = -(1/gamma) grad V_tr(r_a, t) + sqrt(2 D) xi_a(t)            (frank2)
    dV_tr/dt = -V_tr/T + Q,   Q(r, t) = -q sum_b delta[r - r_b(t)]          (diffgl)

Lattice
-------
Triangular lattice of W x H sites stored as offset rows ("odd rows shifted right by
a/2"), so that the lattice tiles a W a x H h rectangle, h = a sqrt(3)/2, and the
periodic boundary is an exact torus (H even). Site (i, j) (column i, row j, flat index
j W + i) has its centre at::

    x = a (i + 1/4 + (j mod 2)/2),   y = h (j + 1/2)

and owns a hexagonal cell of area a h. The six neighbours are the axial unit vectors
e_d = (cos 60 d, sin 60 d), d = 0..5 (E, NE, NW, W, SW, SE); the dynamics only ever use
the neighbour table ``nbr[site, d]`` (-1 = outside, for the reflecting boundary).

One time step (unit time step tau = 1, unit spacing a = 1 for the dynamics)
--------------------------------------------------------------------------
1. Every walker chooses its next site among the sites in its angle of view, the
   ``view`` neighbours around its heading h (view 3: directions h-1, h, h+1, i.e. +-60
   deg; view 5: all but backwards; view 6: all six), using the field V of the previous
   step (simultaneous update) and one uniform random number u::

       p_j = exp(-V_j / theta) / sum_k exp(-V_k / theta),   theta = kappa gamma D

   Its heading becomes the direction of the step. D = 0 means "step to the strongest
   marking" (ties at random); D -> inf or q = 0 is a random walk among the view.
   This Boltzmann rule is our extension [P]: the paper only says walkers step
   "towards the strongest marking, but, due to the fluctuations, with a certain
   probability they 'ignore' the markings and make a random decision". That verbal
   rule is ``rule: paper``: with probability ``p_random`` a uniformly random site of
   the view, otherwise the most strongly marked one (ties at random; no marking in
   view = random); the same one uniform number decides both.
   Reflecting boundary: view sites outside the lattice are dropped; if the whole view
   is outside (facing a corner), the walker chooses among all its inside neighbours.
2. Decay: V <- V exp(-1/T) at every site (durability T in steps).
3. Production (delta term): every walker adds -q at its new site (with saturation
   V_max > 0: -q (1 + V/V_max), so that V stays above -V_max). ``visits`` counts it.

Extensions beyond the paper (``ped-sim check`` and docs/nondirected.md name them): the
Boltzmann choice rule (``rule``), the saturation V_max (``saturation``; the paper's
production is linear) and the periodic boundary (``boundary``; the paper's Fig. 5
lattice has edges, its boundary is not described).

Decay-then-deposit gives for a walker pinned to one site
V_n = -q (1 - e^{-n/T}) / (1 - e^{-1/T}) -> -q / (1 - e^{-1/T}) ~ -q T (T >> 1).
The paper's discretisation of intdar, V(t) = sum_{n>=1} Q(t - n) e^{-n/T}, evaluates
the field one step later, i.e. it is ours times e^{-1/T}: the same model with q
replaced by q e^{-1/T} (a 0.1 % difference for T = 1000).

How D and gamma enter: derivation of theta = kappa gamma D
-----------------------------------------------------------
The Fokker-Planck equation of frank2 is dP/dt = div[(1/gamma) P grad V + D grad P]: the
drift per unit force and the diffusion constant stand in the ratio mu/D = 1/(gamma D)
(Einstein relation; the stationary density in a fixed V is exp(-V/(gamma D))). We choose
theta so that the coarse-grained lattice walk has the same ratio. For weak gradients
g = grad V, p_j = (1/m) [1 - (a e_j.g - <a e.g>)/theta] over the m sites of the view.
With c = (1/m) sum_{turns t in view} cos(60 deg t), the mean cosine of the turning
angle (view 3: c = 2/3, view 5: c = 1/5, view 6: c = 0), a persistent-walk calculation
(heading Markov chain on Z_6, linear response of the heading distribution) gives

    lattice diffusion   D_L = (1 + c) / (4 (1 - c))   a^2 / tau
    lattice drift       v   = -(1 + c) / 2 * (a^2 / (tau theta)) g

so mu / D_L = 2 (1 - c) / theta, and mu / D_L = 1/(gamma D) requires

    theta = kappa gamma D,   kappa = 2 (1 - c)   (view 6: 2, view 5: 8/5, view 3: 2/3).

For the isotropic walk (view 6) this is the familiar exp(-V_j/(2 gamma D)); for the
three forward neighbours the persistence raises D_L five-fold but the drift only
five-thirds, hence kappa = 2/3. Both constants are checked by measurement in
test/test_lattice.py. The lattice walk then obeys frank2 with time rescaled by D_L/D
(the lattice fixes the absolute diffusion constant); since T and q rescale with it,
n q T and every statement about D/D_crit is unchanged. Hence the linear stability
estimate of the homogeneous state (Keller-Segel type, docs/physics.md, Non-directed trails)

    D_crit = n q T / gamma,   n = walkers per site,

holds for this rule with D in units of a^2/tau (see :func:`d_crit_theory`).

With saturation V_max (production -q (1 + V/V_max)) the same linearisation gives
D_crit = n q T / [gamma (1 + s)^2], s = n q T / V_max. :func:`linear_growth_factor`
linearises the exact lattice step map (persistence, lattice-scale modes) and reproduces
both. Measured (docs/nondirected.md): with saturation the top-5 % share falls half-way
to the control at 0.73-0.79 D_crit and the fluctuations above the transition give
D_crit within 3 %; without saturation the walkers condense into a few loops and the
transition is subcritical (1.5-2.6 D_crit), so the bundled Fig. 5 scenario saturates.

Where the code is: this module holds the lattice geometry, the walk's kernels and
:class:`LatticeModel`; the parameters :class:`LatticeParams` and the constants of the
angle of view are in ``lattice_params``, the linear stability above (``d_crit_theory``,
``linear_growth_factor``, ``d_crit_lattice``) in ``lattice_theory``, the measures of a
trail system (``trail_statistics``) in ``lattice_stats``. No ROS import here.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

from .lattice_params import LatticeParams, check_int, view_turns

SQRT3_2 = math.sqrt(3.0) / 2.0
#: axial unit vectors of the six directions d = 0..5 (E, NE, NW, W, SW, SE)
DIRECTIONS = np.array([[math.cos(math.pi / 3 * d), math.sin(math.pi / 3 * d)]
                       for d in range(6)])


# --------------------------------------------------------------------------- geometry

def neighbour_table(W: int, H: int, boundary: str) -> np.ndarray:
    """nbr[site, d]: flat index of the neighbour of ``site`` in direction d, -1 outside.

    Offset rows: in row j the six axial neighbours of column i are E (i+1, j),
    W (i-1, j) and, with s = j mod 2, NE (i+s, j+1), NW (i+s-1, j+1), SW (i+s-1, j-1),
    SE (i+s, j-1).
    """
    i, j = np.meshgrid(np.arange(W), np.arange(H))
    i, j = i.ravel(), j.ravel()
    s = j % 2
    di = np.stack([np.ones_like(i), s, s - 1, -np.ones_like(i), s - 1, s], axis=1)
    dj = np.array([0, 1, 1, 0, -1, -1])[None, :]
    ni, nj = i[:, None] + di, j[:, None] + dj
    if boundary == "periodic":
        return ((nj % H) * W + (ni % W)).astype(np.int64)
    inside = (ni >= 0) & (ni < W) & (nj >= 0) & (nj < H)
    return np.where(inside, nj * W + ni, -1).astype(np.int64)


def site_xy(sites: np.ndarray, W: int, spacing: float = 1.0) -> np.ndarray:
    """Cartesian centres (N, 2) of flat site indices: x = a(i + 1/4 + (j%2)/2), y = h(j+1/2)."""
    sites = np.asarray(sites, dtype=np.int64)
    j, i = np.divmod(sites, W)
    x = spacing * (i + 0.25 + 0.5 * (j % 2))
    y = spacing * SQRT3_2 * (j + 0.5)
    return np.stack([x, y], axis=-1)


def nearest_site(x: np.ndarray, y: np.ndarray, W: int, H: int, spacing: float = 1.0,
                 periodic: bool = True) -> np.ndarray:
    """Flat index of the lattice site nearest to each point (its hexagonal cell).

    The nearest site lies in one of the two rows bracketing y (the nearer row's best
    site is at distance^2 <= h^2/4 + a^2/4 < h^2), so two candidates suffice.
    """
    a, h = spacing, spacing * SQRT3_2
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    j0 = np.floor(y / h - 0.5).astype(np.int64)
    best = np.full(np.broadcast(x, y).shape, -1, dtype=np.int64)
    bestd = np.full(best.shape, np.inf)
    for jj in (j0, j0 + 1):
        off = 0.25 + 0.5 * (jj % 2)
        ii = np.floor(x / a - off + 0.5).astype(np.int64)
        dx = x - a * (ii + off)
        dy = y - h * (jj + 0.5)
        d = dx * dx + dy * dy
        if periodic:
            ok = np.ones(d.shape, dtype=bool)
            idx = (jj % H) * W + (ii % W)
        else:
            jc, ic = np.clip(jj, 0, H - 1), np.clip(ii, 0, W - 1)
            ok = (jj == jc) & (ii == ic)
            idx = jc * W + ic
        take = ok & (d < bestd)
        best = np.where(take, idx, best)
        bestd = np.where(take, d, bestd)
    if not periodic:  # points off the lattice's edge rows/columns: clamp to the border
        jc = np.clip(np.floor(y / h).astype(np.int64), 0, H - 1)
        ic = np.clip(np.floor(x / a - 0.25 - 0.5 * (jc % 2) + 0.5).astype(np.int64), 0, W - 1)
        best = np.where(best < 0, jc * W + ic, best)
    return best


# --------------------------------------------------------------------------- kernels

@njit(cache=True)
def mark(V, visits, sites, q, decay, vmax):
    """One step of diffgl with the delta production term: V *= decay, then -q per walker.

    V (M,) float64, visits (M,) int64, sites (N,) int64 flat indices. With vmax > 0 the
    production is -q (1 + V/vmax) (saturation).
    """
    for k in range(V.size):
        V[k] *= decay
    for a in range(sites.size):
        s = sites[a]
        if vmax > 0.0:
            V[s] -= q * (1.0 + V[s] / vmax)
        else:
            V[s] -= q
        visits[s] += 1


@njit(cache=True)
def _walk(V, visits, site, heading, nbr, turns, u, theta, feedback, q, decay, vmax,
          paper=False, p_random=0.0):
    """Advance u.shape[0] steps: move (simultaneous), decay, deposit. One u per walker.
    ``paper``: the paper's rule (module docstring) instead of the Boltzmann weights."""
    n_steps, N = u.shape
    cand = np.empty(6, dtype=np.int64)
    cdir = np.empty(6, dtype=np.int64)
    w = np.empty(6, dtype=np.float64)
    for t in range(n_steps):
        for a in range(N):
            s = site[a]
            k = 0
            for tt in turns:
                d = (heading[a] + tt) % 6
                j = nbr[s, d]
                if j >= 0:
                    cand[k] = j
                    cdir[k] = d
                    k += 1
            if k == 0:  # reflecting wall blocks the whole view: any site still inside
                for d in range(6):
                    j = nbr[s, d]
                    if j >= 0:
                        cand[k] = j
                        cdir[k] = d
                        k += 1
            if paper:
                # u < p_random: random site of the view (u / p_random spread over them);
                # else the strongest marking, ties split by the rest of u
                uu = u[t, a]
                if not feedback:
                    f = uu
                    strongest = False
                elif uu < p_random:
                    f = uu / p_random
                    strongest = False
                else:
                    f = (uu - p_random) / (1.0 - p_random)
                    strongest = True
                nmin = k
                if strongest:
                    vmin = V[cand[0]]
                    for c in range(1, k):
                        if V[cand[c]] < vmin:
                            vmin = V[cand[c]]
                    if vmin < 0.0:                    # some marking in view
                        nmin = 0
                        for c in range(k):
                            if V[cand[c]] == vmin:
                                cdir[nmin], cand[nmin] = cdir[c], cand[c]
                                nmin += 1
                pick = min(int(f * nmin), nmin - 1)
                site[a] = cand[pick]
                heading[a] = cdir[pick]
                continue
            if feedback:
                vmin = V[cand[0]]
                for c in range(1, k):
                    if V[cand[c]] < vmin:
                        vmin = V[cand[c]]
                for c in range(k):
                    if theta > 0.0:
                        w[c] = math.exp(-(V[cand[c]] - vmin) / theta)
                    else:
                        w[c] = 1.0 if V[cand[c]] == vmin else 0.0
            else:
                for c in range(k):
                    w[c] = 1.0
            total = 0.0
            for c in range(k):
                total += w[c]
            r = u[t, a] * total
            pick = k - 1
            acc = 0.0
            for c in range(k):
                acc += w[c]
                if r < acc:
                    pick = c
                    break
            site[a] = cand[pick]
            heading[a] = cdir[pick]
        mark(V, visits, site, q, decay, vmax)


# --------------------------------------------------------------------------- model

class LatticeModel:
    """The simplified active walker model on a triangular lattice (module docstring).

    State (structure of arrays): ``site`` (N,) flat indices, ``heading`` (N,) 0..5, the
    field ``V`` (H*W,) and ``visit_counts`` (H*W,). Same params (incl. seed) -> the same
    field, whatever the split of step(n) calls.
    """

    #: steps per call of the numba kernel (bounds the memory of the random numbers)
    _CHUNK_NUMBERS = 1 << 20

    def __init__(self, params: LatticeParams | None = None, **overrides):
        if params is None:
            params = LatticeParams(**overrides)
        elif overrides:
            params = params.replace(**overrides)
        if not isinstance(params, LatticeParams):
            raise ValueError(f"params: expected LatticeParams, got {type(params).__name__}")
        self.params = params
        W, H = params.size
        self.W, self.H = W, H
        self.nbr = neighbour_table(W, H, params.boundary)
        self._turns = view_turns(params.view)
        self._rng = np.random.Generator(np.random.PCG64(params.seed))
        N = params.n_walkers
        if params.start == "center":
            self.site = np.full(N, (H // 2) * W + W // 2, dtype=np.int64)
        else:
            self.site = self._rng.integers(0, W * H, size=N).astype(np.int64)
        self.heading = self._rng.integers(0, 6, size=N).astype(np.int64)
        self.V = np.zeros(W * H, dtype=np.float64)
        self.visit_counts = np.zeros(W * H, dtype=np.int64)
        self.t = 0

    # -- dynamics
    def step(self, n: int = 1) -> "LatticeModel":
        """Advance n time steps (move, decay, deposit)."""
        n = check_int("n", n, 0, 10**12)
        p = self.params
        N = p.n_walkers
        chunk = max(1, self._CHUNK_NUMBERS // N)
        decay = math.exp(-1.0 / p.T)
        done = 0
        while done < n:
            m = min(chunk, n - done)
            u = self._rng.random((m, N))
            _walk(self.V, self.visit_counts, self.site, self.heading, self.nbr, self._turns,
                  u, p.theta, p.feedback, p.q, decay, p.saturation, p.rule == "paper",
                  p.p_random)
            done += m
        self.t += n
        return self

    def run(self) -> "LatticeModel":
        """Run the remaining of params.steps."""
        return self.step(max(0, self.params.steps - self.t))

    # -- views
    @property
    def field(self) -> np.ndarray:
        """V_tr as an (H, W) array (row j = y), a view of the state (values <= 0)."""
        return self.V.reshape(self.H, self.W)

    @property
    def visits(self) -> np.ndarray:
        """Frequency of use: number of markings ever made per site, (H, W) int64."""
        return self.visit_counts.reshape(self.H, self.W)

    @property
    def extent(self) -> tuple[float, float]:
        """(width, height) in metres of the rectangle the lattice tiles."""
        a = self.params.spacing
        return self.W * a, self.H * a * SQRT3_2

    def positions_xy(self) -> np.ndarray:
        """(N, 2) Cartesian walker positions in metres (spacing a = params.spacing)."""
        return site_xy(self.site, self.W, self.params.spacing)

    def headings_rad(self) -> np.ndarray:
        """(N,) heading angles, direction of the last step, 60 deg * d."""
        return self.heading * (math.pi / 3.0)

    def field_to_grid(self, resolution: float) -> np.ndarray:
        """Resample V onto a square grid of cell size ``resolution`` metres.

        Grid: origin (0, 0) = lower-left corner of the lattice rectangle, shape
        (ceil(height/resolution), ceil(width/resolution)), row r / column c has its centre
        at ((c + 1/2) res, (r + 1/2) res) (OccupancyGrid row-major order, row 0 at y = 0).
        Each cell takes the value V of the lattice site nearest its centre, i.e. of the
        hexagonal cell containing it (nearest neighbour: no smoothing, trails keep their
        contrast; cells past the last half-row clamp to the border for reflecting).
        """
        res = float(resolution)
        if not math.isfinite(res) or res <= 0:
            raise ValueError(f"resolution: expected a positive number of metres, got "
                             f"{resolution!r}")
        w, h = self.extent
        nx, ny = int(math.ceil(w / res - 1e-9)), int(math.ceil(h / res - 1e-9))
        if nx * ny > 10**8:
            raise ValueError(f"resolution: expected at most 1e8 cells, got {nx} x {ny}")
        xc = (np.arange(nx) + 0.5) * res
        yc = (np.arange(ny) + 0.5) * res
        X, Y = np.meshgrid(xc, yc)
        idx = nearest_site(X, Y, self.W, self.H, self.params.spacing,
                           periodic=self.params.boundary == "periodic")
        return self.V[idx]


def occupancy_from_field(grid: np.ndarray, vref: float | None = None) -> np.ndarray:
    """OccupancyGrid values 0..100 (int8): round(100 |V| / vref), clipped.

    vref defaults to max |V| (the strongest marking -> 100, unmarked -> 0); a fixed vref
    (e.g. V_max of the saturation, or q T) keeps the scale constant over time.
    """
    a = np.abs(np.asarray(grid, dtype=np.float64))
    if vref is None:
        vref = float(a.max()) if a.size else 0.0
    if not math.isfinite(vref) or vref < 0:
        raise ValueError(f"vref: expected a finite number >= 0, got {vref!r}")
    if vref == 0:
        return np.zeros(a.shape, dtype=np.int8)
    return np.clip(np.rint(100.0 * a / vref), 0, 100).astype(np.int8)
