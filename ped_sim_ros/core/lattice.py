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

Parameters are :class:`LatticeParams`; the model is :class:`LatticeModel`; measures of
the trail system are :func:`trail_statistics`. No ROS import here.

Length: about 820 lines, over the house's 600, because the model, the derivation of its
constants above (kappa, D_L, D_crit) and the functions that check that derivation
(``d_crit_theory``, ``linear_growth_factor``) are read together; the lattice geometry is
shared by all of them.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit

from ped_sim_ros.core.params import _Validated, _meta

SQRT3_2 = math.sqrt(3.0) / 2.0
#: axial unit vectors of the six directions d = 0..5 (E, NE, NW, W, SW, SE)
DIRECTIONS = np.array([[math.cos(math.pi / 3 * d), math.sin(math.pi / 3 * d)]
                       for d in range(6)])
_VIEW_TURNS = {3: (-1, 0, 1), 5: (-2, -1, 0, 1, 2), 6: (-2, -1, 0, 1, 2, 3)}
BOUNDARIES = ("periodic", "reflecting")
STARTS = ("center", "uniform")
#: Choice rules of a step: the Boltzmann weights below (an extension [P]) or the
#: paper's verbal rule ("towards the strongest marking, but with a certain probability
#: at random", [HMS94], last section).
RULES = ("boltzmann", "paper")


def view_turns(view: int) -> np.ndarray:
    """Turns (multiples of 60 deg relative to the heading) inside the angle of view."""
    return np.array(_VIEW_TURNS[view], dtype=np.int64)


def mean_turn_cosine(view: int) -> float:
    """c = mean cos(turning angle) of the unbiased walk with this view."""
    t = view_turns(view)
    return float(np.mean(np.cos(np.pi / 3 * t)))


def kappa(view: int) -> float:
    """theta = kappa gamma D matches frank2's drift/diffusion ratio: kappa = 2 (1 - c)."""
    return 2.0 * (1.0 - mean_turn_cosine(view))


def lattice_diffusion(view: int) -> float:
    """D_L = (1 + c) / (4 (1 - c)) in a^2/tau: diffusion constant of the unbiased walk."""
    c = mean_turn_cosine(view)
    return (1.0 + c) / (4.0 * (1.0 - c))


def lattice_mobility(view: int, theta: float) -> float:
    """mu = (1 + c) / (2 theta): drift per unit gradient of V (a = tau = 1)."""
    return (1.0 + mean_turn_cosine(view)) / (2.0 * theta)


def _int_meta(unit, symbol, source, lo, hi, doc=""):
    # no "lo" key: _Validated would turn the value into a float; checked by _check_int
    return {"unit": unit, "symbol": symbol, "source": source, "ilo": lo, "ihi": hi,
            "doc": doc}


def _check_int(name: str, value, lo: int, hi: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ValueError(f"{name}: expected an integer, got {value!r}")
    value = int(value)
    if value < lo or value > hi:
        raise ValueError(f"{name}: expected an integer in [{lo}, {hi}], got {value!r}")
    return value


def extensions(p: "LatticeParams") -> list[str]:
    """The parts of the model in use that the paper does not have (one line each)."""
    out = []
    if p.rule == "boltzmann":
        out.append("choice rule boltzmann (weights exp(-V/theta), theta = kappa gamma D): "
                   "an extension; the paper's verbal rule is rule: paper")
    if p.saturation > 0:
        out.append(f"saturation V_max = {p.saturation:g}: an extension; the paper's "
                   "production is linear (saturation: 0)")
    if p.boundary == "periodic":
        out.append("periodic boundary: an extension; the paper's lattice has edges "
                   "(boundary: reflecting)")
    return out


@dataclass
class LatticeParams(_Validated):
    """Parameters of the simplified active walker model, [HMS94] frank2, diffgl, Fig. 5.

    Defaults are the paper's Fig. 5 run (100 walkers, 5000 steps, 100 x 100 lattice, all
    starting in the middle) with our q, T, gamma, D, V_max (the paper gives none [P]):
    q = 1, T = 1000 steps, gamma = 1, V_max = 10 q give D_crit = 2.5 (d_crit_theory); the
    default D = 1.75 = 0.7 D_crit shows a clear system of major and minor trails
    (config/nondirected.yaml, docs/nondirected.md).
    """

    size: tuple = field(default=(100, 100), metadata={
        "unit": "sites", "symbol": "W x H", "source": "[HMS94] Fig. 5",
        "doc": "lattice width (sites per row) and height (rows); H even if periodic"})
    n_walkers: int = field(default=100, metadata=_int_meta(
        "1", "N", "[HMS94] Fig. 5", 1, 10_000_000, doc="number of active walkers"))
    steps: int = field(default=5000, metadata=_int_meta(
        "tau", "", "[HMS94] Fig. 5", 0, 10**9, doc="time steps of run()"))
    q: float = field(default=1.0, metadata=_meta(
        "V per step", "q", "[HMS94] delta production term; value [P] (sets the unit of V)",
        0.0, 1e6, doc="strength of one marking: each walker adds -q at its site per step"))
    T: float = field(default=1000.0, metadata=_meta(
        "tau", "T", "[HMS94] diffgl; value [P] (pilot, docs/physics.md, Non-directed trails)", 0.0, 1e9,
        lo_open=True, doc="durability: markings decay by exp(-1/T) per step"))
    gamma: float = field(default=1.0, metadata=_meta(
        "1/tau", "gamma", "[HMS94] frank1, frank2; value [P]", 0.0, 1e9, lo_open=True,
        doc="friction coefficient: the drift is -(1/gamma) grad V"))
    D: float = field(default=1.75, metadata=_meta(
        "a^2/tau", "D", "[HMS94] frank2; value [P] = 0.7 D_crit (docs/nondirected.md)",
        0.0, 1e12, doc="diffusion constant; choice weights exp(-V/(kappa gamma D)); "
                       "0 = always the strongest marking"))
    view: int = field(default=3, metadata={
        "unit": "sites", "symbol": "angle of view", "source": "[HMS94] text; 3 = +-60 deg [P]",
        "ilo": 1, "ihi": 6, "choices": (3, 5, 6),
        "doc": "neighbours considered: 3 forward (+-60 deg), 5 (all but back), 6 (all)"})
    boundary: str = field(default="periodic", metadata={
        "unit": "", "symbol": "", "source": "[P]", "choices": BOUNDARIES,
        "doc": "periodic (torus; an extension, the paper's lattice has edges) or "
               "reflecting (walkers stay inside)"})
    start: str = field(default="center", metadata={
        "unit": "", "symbol": "", "source": "[HMS94] Fig. 5 (middle)", "choices": STARTS,
        "doc": "all walkers start at the central site, or at uniformly random sites"})
    seed: int = field(default=0, metadata=_int_meta(
        "", "", "[P]", 0, 2**63 - 1, doc="seed of the random numbers (numpy PCG64)"))
    rule: str = field(default="boltzmann", metadata={
        "unit": "", "symbol": "", "choices": RULES,
        "source": "boltzmann: [P] extension (weights exp(-V/theta)); paper: [HMS94] "
                  "verbal rule (strongest marking, random with probability p_random)",
        "doc": "choice of the next site: 'boltzmann' (extension; D sets theta) or "
               "'paper' (the paper's rule; p_random sets the share of random steps)"})
    p_random: float = field(default=0.2, metadata=_meta(
        "1", "", "[HMS94] 'a certain probability'; value [P]: with the paper's linear "
        "production 0.2 gives a trail system (top-5 % share 0.6, docs/nondirected.md)",
        0.0, 1.0,
        doc="rule 'paper' only: probability that a step ignores the markings and goes "
            "to a random site of the view"))
    saturation: float = field(default=10.0, metadata=_meta(
        "V", "V_max", "[P] extension (the paper's production is linear), cf. G_max of "
        "HKM97; 10 q: docs/nondirected.md", 0.0, 1e12,
        doc="if > 0, production -q (1 + V/V_max) keeps V >= -V_max; 0 or None = off "
            "(then the walkers condense into a few small loops instead of a trail "
            "system)"))
    feedback: bool = field(default=True, metadata={
        "unit": "", "symbol": "", "source": "[P] control",
        "doc": "False: walkers ignore the markings (no-feedback control); the markings "
               "are still produced so that they can be measured"})
    spacing: float = field(default=1.0, metadata=_meta(
        "m", "a", "[P]", 0.0, 1e6, lo_open=True,
        doc="lattice spacing, only for Cartesian output (positions_xy, field_to_grid)"))
    step_time: float = field(default=1.0, metadata=_meta(
        "s", "tau", "[P]", 0.0, 1e6, lo_open=True,
        doc="seconds of simulated time per lattice step, only for clocks and durations "
            "outside the model (ROS /clock, MCAP time stamps); no effect on the dynamics"))

    def __post_init__(self) -> None:
        size = self.size
        if (isinstance(size, (str, bytes)) or not hasattr(size, "__len__")
                or len(size) != 2):
            raise ValueError(f"size: expected [W, H] (two integers), got {size!r}")
        self.size = (_check_int("size[0] (W)", size[0], 4, 100_000),
                     _check_int("size[1] (H)", size[1], 4, 100_000))
        if self.saturation is None:
            self.saturation = 0.0
        for f in dataclasses.fields(self):
            m = f.metadata
            if "ilo" in m:
                setattr(self, f.name, _check_int(f.name, getattr(self, f.name),
                                                 m["ilo"], m["ihi"]))
            if "choices" in m:
                v = getattr(self, f.name)
                if v not in m["choices"] or isinstance(v, bool):
                    raise ValueError(f"{f.name}: expected one of "
                                     f"{', '.join(map(repr, m['choices']))}, got {v!r}")
        if not isinstance(self.feedback, (bool, np.bool_)):
            raise ValueError(f"feedback: expected true or false, got {self.feedback!r}")
        self.feedback = bool(self.feedback)
        super().__post_init__()

    def _check_relations(self) -> None:
        W, H = self.size
        if self.boundary == "periodic" and H % 2:
            raise ValueError(f"size: expected an even H for the periodic boundary (offset "
                             f"rows only close into a torus for even H), got {H}")
        if 0 < self.saturation < self.q:
            raise ValueError(f"saturation: expected 0 (off) or >= q ({self.q}) so that "
                             f"the production -q (1 + V/V_max) keeps V >= -V_max, got "
                             f"{self.saturation}")
        if W * H > 10**8:
            raise ValueError(f"size: expected at most 1e8 sites, got {W} x {H}")

    @classmethod
    def from_dict(cls, d) -> "LatticeParams":
        """Build from a scenario's ``lattice:`` mapping; unknown keys -> ValueError."""
        if d is None:
            d = {}
        if not isinstance(d, dict):
            raise ValueError(f"lattice: expected a mapping of parameters, got {d!r}")
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(d) - set(known))
        if unknown:
            raise ValueError(f"unknown parameter(s): {', '.join(map(str, unknown))}; "
                             f"known: {', '.join(known)}")
        return cls(**d)

    @property
    def n_sites(self) -> int:
        return self.size[0] * self.size[1]

    @property
    def density(self) -> float:
        """n = walkers per site."""
        return self.n_walkers / self.n_sites

    @property
    def kappa(self) -> float:
        return kappa(self.view)

    @property
    def theta(self) -> float:
        """Temperature of the choice weights, theta = kappa gamma D (0 = greedy)."""
        return self.kappa * self.gamma * self.D


def d_crit_theory(params: LatticeParams) -> float:
    """Linear-stability estimate D_crit = n q T / gamma (module docstring).

    Without saturation. With saturation V_max the production -q (1 + V/V_max) has
    the mean-field level V_bar = -q n T / (1 + q n T / V_max) and a reduced response
    q (1 + V_bar/V_max) / (1 + q n T / V_max): D_crit = n q T (1 + V_bar/V_max) /
    [gamma (1 + q n T / V_max)].
    """
    n, q, T, g = params.density, params.q, params.T, params.gamma
    if params.saturation > 0:
        vmax = params.saturation
        s = q * n * T / vmax
        vbar = -q * n * T / (1.0 + s)
        return n * q * T * (1.0 + vbar / vmax) / (g * (1.0 + s))
    return n * q * T / g


def linear_growth_factor(params: LatticeParams, nk: int = 24) -> float:
    """Largest |eigenvalue| over wave vectors k != 0 of the lattice mean-field step map.

    The one-step map of this module (choice, decay, deposit) averaged over walkers, for
    heading-resolved densities n_h(r) and the field V(r), linearised about the
    homogeneous state (n_h = n/6, V = V_bar) and Fourier transformed on the triangular
    lattice (nk x nk wave vectors of the Brillouin zone). Per k, with
    phi_d = exp(i k.e_d), m sites in the view and theta = kappa gamma D::

        dn'_h' = conj(phi_h') sum_{h: h'-h in view} [dn_h/m
                 - n/(6 m theta) (phi_h' - (1/m) sum_{s in view(h)} phi_s) dV]
        dV'    = e^{-1/T} (1 - q n/V_max) dV - q (1 + e^{-1/T} V_bar/V_max) sum_h' dn'_h'

    > 1: the homogeneous state is unstable (trails form), < 1: stable. This keeps the
    persistence of the walk and the lattice scale (where the continuum estimate is
    least reliable); its threshold reproduces d_crit_theory (test_lattice).
    """
    theta = params.theta
    if theta <= 0:
        return math.inf
    turns = view_turns(params.view)
    m = turns.size
    n, q = params.density, params.q
    dec = math.exp(-1.0 / params.T)
    vmax = params.saturation
    if vmax > 0:
        vbar = -q * n / (1.0 - dec + q * n * dec / vmax)
        a_vv = dec * (1.0 - q * n / vmax)
        b = q * (1.0 + dec * vbar / vmax)
    else:
        a_vv, b = dec, q
    # reciprocal basis of the unit triangular lattice (a1 = (1, 0), a2 = (1/2, sqrt3/2))
    b1 = 2 * np.pi * np.array([1.0, -1.0 / math.sqrt(3.0)])
    b2 = 2 * np.pi * np.array([0.0, 2.0 / math.sqrt(3.0)])
    f = np.arange(nk) / nk
    f1, f2 = np.meshgrid(f, f)
    k = f1.ravel()[:, None] * b1 + f2.ravel()[:, None] * b2
    k = k[1:]                                   # k = 0: conserved number of walkers
    ph = np.exp(1j * (k @ DIRECTIONS.T))        # (K, 6)
    K = k.shape[0]
    A = np.zeros((K, 7, 7), dtype=np.complex128)
    for h in range(6):
        view = (h + turns) % 6
        mean_ph = ph[:, view].mean(axis=1)
        for hp in view:
            A[:, hp, h] += np.conj(ph[:, hp]) / m
            A[:, hp, 6] += -np.conj(ph[:, hp]) * n / (6 * m * theta) * (ph[:, hp] - mean_ph)
    A[:, 6, :] = -b * A[:, :6, :].sum(axis=1)
    A[:, 6, 6] += a_vv
    return float(np.abs(np.linalg.eigvals(A)).max())


def d_crit_lattice(params: LatticeParams, nk: int = 24, rel_tol: float = 1e-3) -> float:
    """D where linear_growth_factor crosses 1 (bisection in log D around d_crit_theory)."""
    d0 = d_crit_theory(params)
    lo, hi = d0 / 20.0, d0 * 20.0
    if linear_growth_factor(params.replace(D=hi), nk) > 1.0:
        return math.inf
    while hi / lo > 1.0 + rel_tol:
        mid = math.sqrt(lo * hi)
        if linear_growth_factor(params.replace(D=mid), nk) > 1.0:
            lo = mid
        else:
            hi = mid
    return math.sqrt(lo * hi)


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


@njit(cache=True)
def _components(mask, nbr, min_size):
    """Connected components of mask (M,) bool on the lattice graph nbr; sizes >= min_size."""
    M = mask.size
    label = np.full(M, -1, dtype=np.int64)
    stack = np.empty(M, dtype=np.int64)
    sizes = []
    n = 0
    for s0 in range(M):
        if not mask[s0] or label[s0] >= 0:
            continue
        label[s0] = n
        top = 0
        stack[0] = s0
        size = 0
        while top >= 0:
            s = stack[top]
            top -= 1
            size += 1
            for d in range(6):
                j = nbr[s, d]
                if j >= 0 and mask[j] and label[j] < 0:
                    label[j] = n
                    top += 1
                    stack[top] = j
        sizes.append(size)
        n += 1
    count = 0
    for z in sizes:
        if z >= min_size:
            count += 1
    return count, n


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
        n = _check_int("n", n, 0, 10**12)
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


# --------------------------------------------------------------------------- statistics

#: share of sites whose markings form the "top" share statistic
TOP_FRACTION = 0.05
#: a site is "covered" if |V| > q e^{-1}: at least one footprint no older than T
COVER_LEVEL = math.exp(-1.0)
#: a site belongs to a trail if |V| exceeds this multiple of the mean |V| over all sites
TRAIL_FACTOR = 3.0
#: connected trail sets with fewer sites are not counted as segments
MIN_SEGMENT = 10


def trail_statistics(source, visits=None, *, q: float | None = None,
                     boundary: str = "periodic") -> dict:
    """Measures of the trail system of a field V (or of a LatticeModel).

    - ``top5_share``: share of all markings sum|V| held by the 5 % most marked sites
      (uniform use: ~0.05 plus shot noise; one trail: -> 1).
    - ``coverage``: fraction of sites with |V| > q e^{-1} (one footprint of age <= T):
      the part of the surface "covered with markings" ([HMS94]: only partially
      covered when trails exist).
    - ``n_segments``: connected components (six-neighbour lattice graph) of the trail
      set {|V| > 3 <|V|>} with at least 10 sites. Uniform use gives shot-noise peaks
      of a few sites only (Poisson: P(X > 3 mean) is tiny for mean >= 5), a trail is a
      line of sites each marked at several times the average.
    - ``participation``: (sum|V|)^2 / (M sum|V|^2), 1 for uniform, m/M for m equal sites.
    - ``visit_top5_share``: top5 share of the frequency of use (visits), if given.
    """
    if isinstance(source, LatticeModel):
        model = source
        V = model.V.reshape(model.H, model.W)
        visits = model.visits if visits is None else visits
        q = model.params.q if q is None else q
        nbr = model.nbr
    else:
        V = np.asarray(source, dtype=np.float64)
        if V.ndim != 2:
            raise ValueError(f"field: expected a 2-d (H, W) array, got shape {V.shape}")
        if not np.all(np.isfinite(V)):
            raise ValueError("field: expected finite values, got NaN or inf")
        if boundary not in BOUNDARIES:
            raise ValueError(f"boundary: expected one of {BOUNDARIES}, got {boundary!r}")
        q = 1.0 if q is None else q
        nbr = neighbour_table(V.shape[1], V.shape[0], boundary)
    a = np.abs(V).ravel()
    M = a.size
    total = float(a.sum())
    out = {"total_marking": total}
    if total > 0:
        k = max(1, int(round(TOP_FRACTION * M)))
        top = np.partition(a, M - k)[M - k:]
        out["top5_share"] = float(top.sum() / total)
        out["participation"] = float(total * total / (M * float(np.dot(a, a))))
        mask = a > TRAIL_FACTOR * (total / M)
        nseg, _ = _components(mask, nbr, MIN_SEGMENT)
        out["n_segments"] = int(nseg)
        out["trail_area"] = float(mask.mean())
    else:
        out.update(top5_share=0.0, participation=0.0, n_segments=0, trail_area=0.0)
    out["coverage"] = float(np.mean(a > COVER_LEVEL * q)) if q > 0 else 0.0
    out["field_variance"] = float(np.var(V))
    if visits is not None:
        vis = np.asarray(visits, dtype=np.float64).ravel()
        vt = float(vis.sum())
        if vt > 0:
            k = max(1, int(round(TOP_FRACTION * vis.size)))
            out["visit_top5_share"] = float(np.partition(vis, vis.size - k)[vis.size - k:].sum()
                                            / vt)
            out["visited_fraction"] = float(np.mean(vis > 0))
    return out
