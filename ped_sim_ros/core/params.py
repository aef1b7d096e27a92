"""Model parameters: one dataclass per model, every field with unit, symbol and source.

Sources
-------
[HMS94] Helbing, Molnar, Schweitzer, "Computer simulations of pedestrian dynamics and
        trail formation" (1994), the paper this package implements (equation labels as
        in its .tex: Eq1, Eq3-Eq9, diffgl, intdar, prod, frank1, frank2).
[HM95]  Helbing, Molnar, "Social force model for pedestrian dynamics",
        Phys. Rev. E 51, 4282 (1995): the parameter values of the elliptical
        specification (V0, sigma, U0, R, tau, 2phi, c, 1.3 v0, N(1.34, 0.26^2)).
        The seed paper gives no numbers; all implementations of HM95 we read agree on
        these values (docs/physics.md, Parameters).
[P]     Our own choice, with the reason next to it.
[S]     The default set chosen by the search of issue 14 (``studies.default_search``,
        docs/results.md "One parameter set"): the [HM95] values except step_time 0.8 s,
        V0 = 2.5 m^2/s^2, c = 0.3, R = 0.1 m, with fluctuations 0.1 m/s^1.5; of the 136
        sets judged (141 judgements in three stages) it meets the most criteria (all
        but roundabouts) with the largest margin. ``PRESETS["hm95"]`` keeps the published values.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


def check_range(name: str, value: float, lo: float | None, hi: float | None,
                 lo_open: bool = False) -> None:
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise ValueError(f"{name}: expected a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name}: expected a finite number, got {value!r}")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        op = ">" if lo_open else ">="
        raise ValueError(f"{name}: expected {op} {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise ValueError(f"{name}: expected <= {hi}, got {value!r}")


def _meta(unit: str, symbol: str, source: str, lo=None, hi=None, lo_open=False, doc=""):
    return {"unit": unit, "symbol": symbol, "source": source, "lo": lo, "hi": hi,
            "lo_open": lo_open, "doc": doc}


class _Validated:
    """Mixin: range-checks every field from its metadata; ``replace`` keeps validation."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            m = f.metadata
            if "lo" in m:
                check_range(f.name, getattr(self, f.name), m["lo"], m["hi"], m["lo_open"])
                setattr(self, f.name, float(getattr(self, f.name)))
        self._check_relations()

    def _check_relations(self) -> None:
        pass

    def replace(self, **changes):
        unknown = set(changes) - {f.name for f in dataclasses.fields(self)}
        if unknown:
            raise ValueError(f"unknown parameter(s): {', '.join(sorted(unknown))}; "
                             f"known: {', '.join(f.name for f in dataclasses.fields(self))}")
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> dict:
        return dataclasses.asdict(self)


#: The two axes of the ellipse of Eq7 (``SocialForceParams.ellipse_axis``).
ELLIPSE_AXES = ("velocity", "desired")


@dataclass
class SocialForceParams(_Validated):
    """Elliptical specification of the social force model, [HMS94] Eq1-Eq9; values [HM95]
    except the four of the default set [S] (module docstring).

    dv/dt = (v0 e - v)/tau - grad_r [V_B + V_int] + fluctuations,     (Eq1, Eq3, Eq8)
    V_B(d) = U0 exp(-d/R),  V_beta(b) = V0 exp(-b/sigma),                (Eq4, Eq5)
    2b = sqrt((|r| + |r - s e_beta|)^2 - s^2),  s = v_beta * step_time. (Eq7)
    """

    tau: float = field(default=0.5, metadata=_meta(
        "s", "tau_alpha", "[HM95]", 0.01, 100.0, doc="relaxation time of the driving term (Eq3)"))
    V0: float = field(default=2.5, metadata=_meta(
        "m^2/s^2", "V^0_alpha_beta", "[S] (HM95: 2.1)", 0.0, 1e3,
        doc="strength of the pedestrian repulsion potential (Eq5, Eq6)"))
    sigma: float = field(default=0.3, metadata=_meta(
        "m", "sigma", "[HM95]", 0.0, 10.0, lo_open=True,
        doc="range of the pedestrian repulsion potential V(b) = V0 exp(-b/sigma)"))
    U0: float = field(default=10.0, metadata=_meta(
        "m^2/s^2", "U^0_alpha_B", "[HM95]", 0.0, 1e4,
        doc="strength of the border repulsion potential (Eq4)"))
    R: float = field(default=0.1, metadata=_meta(
        "m", "R", "[S] (HM95: 0.2)", 0.0, 10.0, lo_open=True,
        doc="range of the border repulsion U(d) = U0 exp(-d/R)"))
    step_time: float = field(default=0.8, metadata=_meta(
        "s", "Delta t (Eq7)", "[S] (HM95: 2 s; 0.4 s in later implementations)", 0.0, 10.0,
        doc="time of one step in the ellipse of Eq7: s_beta = v_beta * step_time. Not the "
            "integration step. Scenarios may override it (docs/results.md)"))
    phi_deg: float = field(default=100.0, metadata=_meta(
        "deg", "phi (2phi = 200 deg)", "[HM95]", 0.0, 180.0,
        doc="half angle of the field of view; forces from outside it are weighted by c"))
    c: float = field(default=0.3, metadata=_meta(
        "1", "c", "[S] (HM95: 0.5)", 0.0, 1.0, doc="weight of influences from behind"))
    max_speed_factor: float = field(default=1.3, metadata=_meta(
        "1", "v_max / v0", "[HM95]", 1.0, 10.0, doc="speed cap v_max = 1.3 v0"))
    speed_mean: float = field(default=1.34, metadata=_meta(
        "m/s", "<v0>", "[HM95], Weidmann 1993", 0.0, 10.0,
        doc="mean of the normal distribution of desired speeds (Eq2)"))
    speed_std: float = field(default=0.26, metadata=_meta(
        "m/s", "sqrt(sigma) of Eq2", "[HM95]", 0.0, 10.0,
        doc="standard deviation of desired speeds"))
    speed_min: float = field(default=0.5, metadata=_meta(
        "m/s", "", "[P] truncation: 3.1 sd below the mean, 0.1 % of draws", 0.0, 10.0,
        doc="desired speeds are drawn from N(mean, std^2) truncated to [speed_min, speed_max]"))
    speed_max: float = field(default=2.2, metadata=_meta(
        "m/s", "", "[P] truncation: 3.3 sd above the mean", 0.0, 10.0, lo_open=True,
        doc="upper truncation of desired speeds"))
    noise: float = field(default=0.1, metadata=_meta(
        "m/s^(3/2)", "sqrt(2 D_v)", "[P] sized in docs/physics.md (Fluctuations), kept by "
        "[S]: no published value; a free walker's velocity then varies by noise "
        "sqrt(tau/2) = 0.05 m/s per axis, a fifth of the spread of desired speeds "
        "(0.26 m/s, [HM95])",
        0.0, 100.0,
        doc="strength of the white-noise fluctuation term of Eq1: dv += noise*sqrt(dt)*N(0,1) "
            "per axis, from the run's seeded generator; breaks exact ties such as two "
            "walkers meeting head-on"))
    cutoff: float = field(default=2.0, metadata=_meta(
        "m", "b_c", "[P] e^{-b_c/sigma} = 0.13 % of V0/sigma at 2 m "
        "(forces.cutoff_force_error)", 0.1, 20.0,
        doc="pairs with semi-minor axis b > cutoff do not interact; the neglected force per "
            "pair is at most V0/sigma * exp(-cutoff/sigma) * A/cutoff, A the semi-major "
            "axis of the partner's ellipse at b = cutoff"))
    wall_cutoff: float = field(default=1.5, metadata=_meta(
        "m", "d_c", "[P] U0/R exp(-1.5/R) = 3e-5 m/s^2 (R = 0.1 m; 0.028 at HM95's 0.2 m)",
        0.1, 20.0,
        doc="borders farther than this exert no force"))
    ellipse_axis: str = field(default="velocity", metadata={
        "unit": "", "symbol": "e_beta (Eq7)", "choices": ELLIPSE_AXES,
        "source": "desired: [HMS94] Eq7 and [HM95] as written (v_beta Delta t e_beta, "
                  "e_beta the desired direction); velocity: [P] the paper's text "
                  "('directed into the direction of motion'), later implementations",
        "doc": "axis of beta's ellipse in Eq7: 'velocity' s = v_beta step_time (where beta "
               "goes), 'desired' s = |v_beta| step_time e_beta (where beta wants to go; "
               "the paper's formula)"})
    dt: float = field(default=0.05, metadata=_meta(
        "s", "Delta t (integration)", "[P] stability test in test/test_core.py", 0.001, 0.5,
        doc="integration step of the semi-implicit Euler scheme"))

    def _check_relations(self) -> None:
        if not isinstance(self.ellipse_axis, str) or self.ellipse_axis not in ELLIPSE_AXES:
            raise ValueError(f"ellipse_axis: expected one of "
                             f"{', '.join(map(repr, ELLIPSE_AXES))}, got {self.ellipse_axis!r}")
        if self.speed_min > self.speed_max:
            raise ValueError(f"speed_min: expected <= speed_max ({self.speed_max}), "
                             f"got {self.speed_min}")

    @property
    def cos_phi(self) -> float:
        return math.cos(math.radians(self.phi_deg))

    @classmethod
    def preset(cls, name: str, **overrides) -> "SocialForceParams":
        """A named parameter set (``PRESETS``), optionally with some fields changed."""
        if name not in PRESETS:
            raise ValueError(f"preset: expected one of {', '.join(PRESETS)}, got {name!r}")
        return cls(**{**PRESETS[name], **overrides})


#: The published values of the elliptical specification [HM95] (docs/physics.md, table
#: of parameters) with the paper's own Eq7 (the ellipse along the desired direction) and
#: no fluctuations (neither paper gives their strength), spelled out so that the name
#: keeps its meaning whatever the defaults become.
HM95 = {"tau": 0.5, "V0": 2.1, "sigma": 0.3, "U0": 10.0, "R": 0.2, "step_time": 2.0,
        "phi_deg": 100.0, "c": 0.5, "ellipse_axis": "desired", "noise": 0.0}

#: Named social force parameter sets, the one source of them (docs/results.md, "One
#: parameter set"); the defaults themselves are the search's choice [S]:
#:  hm95        the published values of [HM95] (ellipse step time 2 s, Eq7 as written);
#:  hm95_step04 [HM95] with the 0.4 s step time of later implementations
#:              (svenkreiss/socialforce, PySocialForce) and their ellipse along the
#:              velocity: lanes, door oscillations and roundabouts, but speeds far above
#:              Weidmann's at density (+88 % at 1.5 /m^2);
#:  calibrated  the best single set of the first parameter study: [HM95] with step time
#:              0.8 s, V0 = 2.5 m^2/s^2, c = 0.3, R = 0.1 m, ellipse along the velocity,
#:              no fluctuations: the default set without fluctuations (so two walkers
#:              meeting exactly head-on deadlock).
#: The defaults give no roundabouts; hm95_step04 does, most reliably of the sets tried
#: (8 seeds: correlation time of Omega / dwell median 1.29), config/crossing.yaml uses it.
PRESETS = {
    "hm95": HM95,
    "hm95_step04": {**HM95, "step_time": 0.4, "ellipse_axis": "velocity"},
    "calibrated": {**HM95, "step_time": 0.8, "V0": 2.5, "c": 0.3, "R": 0.1,
                   "ellipse_axis": "velocity"},
}


@dataclass
class TrailParams(_Validated):
    """Trail potential of the active walker extension, [HMS94] diffgl, intdar, prod.

    dV_tr/dt = -V_tr/T + sum_b Q_b,   Q_a(r) = -q V_a{b[r - r_a]}.
    """

    enabled: bool = False
    q: float = field(default=0.0, metadata=_meta(
        "1/s", "q", "[HMS94] prod; value free (the paper gives none)", 0.0, 1e4,
        doc="strength of the attraction of new markings (advantage of existing trails)"))
    T: float = field(default=100.0, metadata=_meta(
        "s", "T", "[HMS94] diffgl; value free", 0.0, 1e7, lo_open=True,
        doc="durability of the markings (decay rate 1/T)"))
    resolution: float = field(default=0.25, metadata=_meta(
        "m", "", "[P]", 0.01, 10.0, doc="cell size of the trail grid"))
    V0: float = field(default=2.1, metadata=_meta(
        "m^2/s^2", "V_a(0)", "[HMS94] same shape as the repulsion (prod)", 0.0, 1e3,
        doc="amplitude of the footprint shape V_a(b) = V0 exp(-b/sigma)"))
    sigma: float = field(default=0.3, metadata=_meta(
        "m", "sigma", "[HMS94] same shape as the repulsion (prod)", 0.0, 10.0, lo_open=True,
        doc="range of the footprint shape"))
    cutoff: float = field(default=1.5, metadata=_meta(
        "m", "b_tr", "[P] 5 sigma: the stamp is cut where V_a(b) < 0.7 % of V0; mass lost "
        "4.0 % (standing walker) .. 1.6 % (walking, s = 2.7 m), docs/trails.md", 0.0, 50.0,
        lo_open=True,
        doc="footprints are stamped only where b <= cutoff (truncation of Q_a)"))
    stride: int = field(default=1, metadata=_meta(
        "steps", "Delta t_tr / Delta t", "[P] 1 = the paper's discretised sum with the "
        "integration step", 1, 1000,
        doc="trail time step in integration steps: each walker stamps every stride-th step "
            "(staggered by id) with weight stride*dt; the discretised sum of intdar with "
            "Delta t = stride*dt. Larger values cut the production cost by stride"))
    occupancy_ref: float = field(default=0.0, metadata=_meta(
        "m^2/s^2", "V_ref", "[P] 0 = q T V0, the steady state of one walker standing still "
        "(prod, diffgl)", 0.0, 1e12,
        doc="reference strength of the OccupancyGrid mapping: "
            "value = round(100 min(1, -V_tr / V_ref)); fixed, never a per-frame rescale"))
    coupling: str = field(default="force", metadata={
        "unit": "", "symbol": "", "choices": ("force", "direction"),
        "source": "force: [HMS94] V_tot = V_B + V_int + V_tr; direction: [HKM97, HSKM97] "
                  "e_a ~ e_a^0 + grad V_tr (later formulation)",
        "doc": "how trails act on walkers: 'force' adds -grad V_tr to the acceleration "
               "(HMS94); 'direction' turns the desired direction, e_a = [e_a^0 + "
               "attractiveness * grad G_vis] / |...|, G_vis = visibility-smoothed "
               "-V_tr / (q T V0) (HKM97), no trail force"})
    attractiveness: float = field(default=0.0, metadata=_meta(
        "m", "kappa", "[HKM97] relative attractiveness of trails; value free [P] "
        "(docs/trails.md, direction coupling)", 0.0, 1e6,
        doc="coupling='direction' only: weight of the gradient of the seen ground "
            "structure G_vis (dimensionless, 1 = a spot where one walker stood for ever) "
            "in the desired direction; 0 = the plain model"))
    visibility: float = field(default=3.0, metadata=_meta(
        "m", "sigma_vis", "[HKM97] visibility exp(-|r - r'|/sigma); value free [P]",
        0.0, 100.0, lo_open=True,
        doc="coupling='direction' only: range over which walkers see trails, "
            "G_vis(r) = sum_r' e^{-|r - r'|/sigma_vis} G(r') / sum_r' e^{-|r - r'|/sigma_vis}"))
    sideways: bool = field(default=False, metadata={
        "unit": "", "symbol": "", "source": "[P] (docs/trails.md: with the full gradient "
        "walkers circle the maxima of G_vis next to the entries once kappa |grad G_vis| > 1)",
        "doc": "coupling='direction' only: use only the part of grad G_vis across e_a^0, "
               "so trails turn walkers by less than 90 degrees and never turn them back"})
    saturation: float = field(default=0.0, metadata=_meta(
        "1", "G_max", "[HKM97] saturation I (1 - G/G_max) of the ground structure; value "
        "free [P]", 0.0, 1e12,
        doc="if > 0, footprints are weighted by max(1 - G/G_max, 0), G = -V_tr / (q T V0), "
            "so the ground structure saturates at G_max (any coupling); 0 = off "
            "(the paper's linear production)"))
    view_interval: float = field(default=1.0, metadata=_meta(
        "s", "", "[P] trails change on the time scale T >> 1 s", 0.0, 1e6,
        doc="coupling='direction' only: G_vis is recomputed (one FFT convolution of the "
            "grid) at most this often; 0 = every step"))

    def __post_init__(self) -> None:
        self.enabled = bool(self.enabled)
        self.sideways = bool(self.sideways)
        choices = self.__dataclass_fields__["coupling"].metadata["choices"]
        if not isinstance(self.coupling, str) or self.coupling not in choices:
            raise ValueError(f"coupling: expected one of {', '.join(map(repr, choices))}, "
                             f"got {self.coupling!r}")
        st = self.stride
        if isinstance(st, bool) or not isinstance(st, (int, float)) or \
                not math.isfinite(st) or st != int(st):
            raise ValueError(f"stride: expected an integer >= 1, got {st!r}")
        super().__post_init__()
        self.stride = int(self.stride)

    def extensions(self) -> list[str]:
        """What this trail model takes from beyond [HMS94] (one line each; empty: the
        paper's own active walker model, -grad V_tr added to the force)."""
        if not self.enabled:
            return []
        out = []
        if self.coupling == "direction":
            out.append("coupling direction: the later formulation of [HKM97] (trails turn "
                       "the desired direction), not [HMS94]'s trail force")
            if self.sideways:
                out.append("sideways: true: ours, not in [HKM97] (only the part of grad "
                           "G_vis across e_a^0; sideways: false is [HKM97]'s gradient)")
        if self.saturation > 0:
            out.append(f"saturation G_max = {self.saturation:g}: [HKM97]; [HMS94]'s "
                       "production is linear (saturation: 0)")
        return out

    @property
    def reference(self) -> float:
        """V_ref of the OccupancyGrid mapping (m^2/s^2): ``occupancy_ref`` or q T V0;
        inf when both are zero (no production: the field stays 0, every cell maps to 0)."""
        if self.occupancy_ref > 0:
            return self.occupancy_ref
        ref = self.q * self.T * self.V0
        return ref if ref > 0 else math.inf
