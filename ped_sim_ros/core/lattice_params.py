"""Parameters of the simplified active walker model ([HMS94] Fig. 5, module ``lattice``):
``LatticeParams`` with their bounds and sources, the angle of view's turns and the
constants derived from it (kappa, D_L, the mobility; module ``lattice``'s docstring
derives them), and which parts of a parameter set the paper does not have
(``extensions``)."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ped_sim_ros.core.params import _Validated, _meta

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
    # no "lo" key: _Validated would turn the value into a float; checked by check_int
    return {"unit": unit, "symbol": symbol, "source": source, "ilo": lo, "ihi": hi,
            "doc": doc}


def check_int(name: str, value, lo: int, hi: int) -> int:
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
        self.size = (check_int("size[0] (W)", size[0], 4, 100_000),
                     check_int("size[1] (H)", size[1], 4, 100_000))
        if self.saturation is None:
            self.saturation = 0.0
        for f in dataclasses.fields(self):
            m = f.metadata
            if "ilo" in m:
                setattr(self, f.name, check_int(f.name, getattr(self, f.name),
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
