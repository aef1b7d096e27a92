"""Trail potential V_tr of the active walker model, [HMS94] diffgl, intdar, prod.

Model
-----
Each walker leaves footprints that decay with the durability T (diffgl)::

    dV_tr(r, t)/dt = -V_tr(r, t)/T + sum_b Q_b(r, t),
    Q_a(r, t)      = -q V_a{b[r - r_a(t)]},   V_a(b) = V0 exp(-b/sigma)          (prod)

with b the semi-minor axis of the ellipse of Eq7 stretched along the walker's own step
s_a = v_a * step_time (the same shape as its repulsive potential, ``forces.ellipse_b``,
opposite sign). The paper's discretisation of intdar is used literally::

    V_tr(r, t) = dt * sum_{n >= 1} Q(r, t - n dt) exp(-n dt / T)

so the field a walker feels at time t holds the footprints of all earlier steps but not
the one it is making now. The trail force -grad V_tr joins the equation of motion through
V_tot = V_B + V_int + V_tr: ``attach(sim)`` adds it to ``sim.extra_forces``
(``TrailParams.coupling = "force"``, the default).

Direction coupling (``coupling = "direction"``, [HKM97], [HSKM97])
------------------------------------------------------------------
The later active walker model lets trails turn the desired direction instead of pulling::

    e_a = [e_a^0 + kappa grad G_vis(r_a)] / |e_a^0 + kappa grad G_vis(r_a)|
    G_vis(r) = sum_r' e^{-|r - r'|/sigma_vis} G(r') / sum_r' e^{-|r - r'|/sigma_vis}
    G(r) = -V_tr(r) / (q T V0)

e_a^0 is the core's desired direction (route field), G the ground structure in units of
the steady depth under one walker standing still for ever (the OccupancyGrid scale, so
q cancels: only kappa = ``attractiveness`` (m) and sigma_vis = ``visibility`` (m) set
the coupling), G_vis what a walker sees of it within its visibility range. There is no
trail force, so the speed stays v0 and no pit can trap anyone. G_vis is one FFT
convolution of the grid (kernel cut at 5 sigma_vis, normalised by its sum, zero ground
outside the grid, wrapped in x for periodic worlds), recomputed every ``view_interval``
seconds; its gradient is interpolated like the force's. ``sideways`` keeps only the part
of the gradient across e_a^0 (a [P] variant: trails turn walkers by less than 90 degrees,
never back). ``saturation`` G_max makes production I (1 - G/G_max) as in HKM97. ``attach`` registers the turn
in ``sim.direction_hooks`` (called at the end of ``Simulation.desired_directions``).
``attractiveness = 0`` is the plain model bit for bit.

Discretisation
--------------
* Grid: square cells of side ``resolution`` covering the bounds, origin = (xmin, ymin),
  cell (row, col) has its centre at origin + ((col + 0.5) res, (row + 0.5) res); row 0 is
  the bottom row (y = ymin), the nav_msgs/OccupancyGrid convention, so
  ``field().ravel()`` is the OccupancyGrid data order.
* Production: each walker's stamp is evaluated at the cell centres where b <= ``cutoff``
  (default 1.5 m = 5 sigma, where V_a has fallen to e^-5 = 0.7 % of V0). The mass the
  truncation loses, ``stamp_mass_lost``, is 4.0 % for a standing walker and 1.6 % for a
  walking one (s = 2.7 m). exp(-b/sigma) is ``forces.exp_neg``, (Taylor_7(x/32))^32,
  x = b/sigma <= ``POLY_MAX``: relative error < 1e-7, branch-free, so each row of the
  stamp runs in SIMD lanes (30 % faster than a table, 2x faster than calling exp).
* Time: the production Q(t_m) of step m is booked after the forces of step m were
  evaluated (the positions are snapshotted in the force hook), then the field decays by
  exp(-dt/T): after step m+1 the field is exp(-dt/T) [V_tr(t_m) + dt Q(t_m)] =
  V_tr(t_{m+1}), the discrete sum above, exactly.
* ``stride`` k > 1 uses the same sum with the trail time step k*dt: walker ``id`` stamps
  in step m when (m + id) % k == 0, with weight k*dt. The cost of production drops by k;
  k = 1 is the paper's scheme.
* Decay without a pass over the grid: the field is ``scale * raw``; a decay multiplies
  ``scale`` by exp(-dt/T) and a deposit adds w/scale to ``raw``. float64 keeps its 53-bit
  relative precision at any scale, so this changes nothing but the rounding (~1e-16
  relative). When ``scale`` falls below ``RENORM_BELOW`` (1e-100, after 230 T of
  simulated time) ``raw`` is multiplied by ``scale`` once and ``scale`` reset to 1, long
  before ``raw`` could overflow.
* Force: each stamp also adds its exact gradient, w grad e^{-b/sigma} = -(w/sigma)
  e^{-b/sigma} A (r d2 + t d1) / (4 b d1 d2), to two more grids (``graw_x``,
  ``graw_y``, same scale as ``raw``). At a walker the four cell-centre gradients
  around it are carried to it along their own log-gradient, G_c exp(g_c . (p - r_c)),
  g_c = G_c / V_c (exact where the field is locally exponential, as a footprint is
  away from its ridge; exponent cut at +-``EXTRAPOLATION_CLIP``), and weighted
  bilinearly; no force outside the grid. O(N) per step. Against the analytic
  gradient of the same footprints at the defaults (0.25 m, sigma = 0.3 m): median
  error 1.7 %, direction 0.24 deg for sparse footprints, 7.5 % / 0.1 deg beside a
  trail of 30 walkers, whose footprints' ridges (where the exact gradient flips)
  are denser than the grid (test/test_trail_force_accuracy.py; central differences of
  the cell values, used before: 20 % and 22 %). The gradient grids cost 30 % more
  production (bench, one thread). The lookup reads the four corners of the three
  grids by 2-d index (no row views, whose reference counts numba updates) and carries
  them without a branch or a libm call: 108 -> 44 ns per walker (one thread, warm
  cache; in a step, where the grids come from memory, about 70-100 ns). The direction
  coupling still differentiates G_vis (smooth) by central differences (``trail_lookup.grad_at``).
* Cost. A stamp evaluates b, grad b and exp(-b/sigma) at every cell of its ellipse,
  about 120 cells at the defaults (3 square roots and a division each, in SIMD lanes,
  the rows padded to whole lanes): 0.7-0.9 us per walker and step on one core,
  5-7 ns per cell, of which the divider is about a fifth (measured without it). This,
  not the decay (one multiplication, above) or the lookup, is the trail's cost;
  ``stride`` divides it (docs/performance.md has the figures and the accuracy of
  each stride).
* Parallel production without races: the walkers that stamp are sorted into bands of
  rows (columns when the grid is wider than tall) at least as wide as the largest stamp;
  a stamp that starts in band j stays inside bands j and j+1, so all even bands are
  stamped in parallel, then all odd bands. The order of additions per cell is the same
  with one thread or many: parallel and serial results are identical.

OccupancyGrid mapping (``to_occupancy``)
----------------------------------------
value = round(100 * min(1, -V_tr / V_ref)), int8 0..100, never -1; V_ref is fixed by the
parameters (``TrailParams.reference``: ``occupancy_ref``, else q T V0, the steady state
under one walker standing still for ever). The same V_tr gives the same value in every
frame.

Where the code is: this module holds the field (``TrailField``: grids, decay,
renormalisation, occupancy); its kernels follow the discretisation above and share its
grid convention: ``trail_stamp`` (footprints and their gradients, production bands),
``trail_lookup`` (the force, the direction turn, values at points) and
``trail_visibility`` (G_vis of the direction coupling).
"""
from __future__ import annotations

import math

import numpy as np

from .params import TrailParams
from .trail_lookup import TRAIL_FORCE, turn, values_at
from .trail_stamp import PARALLEL_MIN_WALKERS, POLY_MAX, PRODUCTION
from .trail_visibility import smooth_visibility

#: ``raw`` is rescaled into the field when the global decay factor drops below this.
RENORM_BELOW = 1e-100


# --------------------------------------------------------------------------- field
class TrailField:
    """The trail potential V_tr on a grid over ``bounds`` (see the module docstring).

    ``attach(sim)`` makes it part of a ``core.sim.Simulation``: the force -grad V_tr is
    added to every walker's acceleration and each step's footprints are produced and
    decayed. Without a simulation, ``produce`` / ``decay`` / ``add_force`` drive it.
    Parameters may change at run time through ``set_params``.
    """

    def __init__(self, params: TrailParams, bounds, periodic_x: bool = False,
                 parallel: bool = True):
        if not isinstance(params, TrailParams):
            raise ValueError(f"params: expected a TrailParams, got {type(params).__name__}")
        b = tuple(float(v) for v in bounds)
        if len(b) != 4 or not all(math.isfinite(v) for v in b) or not (
                b[2] > b[0] and b[3] > b[1]):
            raise ValueError(f"bounds: expected (xmin, ymin, xmax, ymax) with xmin < xmax "
                             f"and ymin < ymax, got {bounds}")
        self.bounds = b
        self.periodic_x = bool(periodic_x)
        self.parallel = bool(parallel)
        self.params = params
        self._spos = np.empty((0, 2))
        self._svel = np.empty((0, 2))
        self._sid = np.empty(0, np.int64)
        self._sn = 0
        self._build()

    # ------------------------------------------------------------ grid and params
    def _build(self) -> None:
        p = self.params
        res = p.resolution
        xmin, ymin, xmax, ymax = self.bounds
        lx, ly = xmax - xmin, ymax - ymin
        W = int(math.ceil(lx / res - 1e-9))
        H = int(math.ceil(ly / res - 1e-9))
        if self.periodic_x and abs(W * res - lx) > 1e-6 * res:
            raise ValueError(f"trail.resolution: expected a divisor of the periodic width "
                             f"{lx} m, got {res}")
        if H * W > 50_000_000:
            raise ValueError(f"trail.resolution: {res} m gives a {H}x{W} grid over the "
                             f"bounds; expected at most 5e7 cells")
        self.origin = (xmin, ymin)
        self.resolution = res
        self.shape = (H, W)
        self.raw = np.zeros((H, W))
        #: the exact gradient of the stamped footprints, d raw/dx and d raw/dy at the
        #: cell centres (same scale as raw), from which the force is interpolated
        self.graw_x = np.zeros((H, W))
        self.graw_y = np.zeros((H, W))
        self.usage = np.zeros((H, W), np.int64)
        self.scale = 1.0
        self.renormalisations = 0
        self._snap_step = None
        self._view = None             # G_vis (direction coupling), None = stale
        self._view_time = -math.inf

    def set_params(self, params: TrailParams) -> bool:
        """Adopt new parameters (ROS parameter change). A new ``resolution`` rebuilds the
        grid and clears the trails (returns True); everything else keeps the field."""
        if not isinstance(params, TrailParams):
            raise ValueError(f"params: expected a TrailParams, got {type(params).__name__}")
        regrid = params.resolution != self.params.resolution
        self.params = params
        self._view = None
        if regrid:
            self._build()
        return regrid

    @property
    def reference(self) -> float:
        """V_ref of the OccupancyGrid mapping (``TrailParams.reference``)."""
        return self.params.reference

    def clear(self) -> None:
        """Erase all trails and the usage counts (the 'clear trails' service)."""
        self.raw[:] = 0.0
        self.graw_x[:] = 0.0
        self.graw_y[:] = 0.0
        self.usage[:] = 0
        self.scale = 1.0
        self._snap_step = None
        self._view = None

    # ------------------------------------------------------------ dynamics
    def _run_production(self, pos, vel, ids, n, dt, step_time, step_index, cpos, nc):
        p = self.params
        if p.q == 0.0:
            n = 0                     # nothing to stamp (q = 0: the plain model)
        if n == 0 and nc == 0:
            return 0
        H, W = self.shape
        axis = 1 if (W > H and not self.periodic_x) else 0
        w = -p.q * p.V0 * dt * p.stride / self.scale
        stamping = n // p.stride
        kern = PRODUCTION[0] if (self.parallel and stamping >= PARALLEL_MIN_WALKERS) \
            else PRODUCTION[1]
        x0, y0 = self.origin
        return kern(self.raw, self.graw_x, self.graw_y, self.usage, x0, y0, self.resolution,
                    self.periodic_x,
                    pos, vel, ids, n, step_time, p.cutoff, w, 1.0 / p.sigma,
                    p.cutoff / p.sigma <= POLY_MAX, p.stride, int(step_index), axis,
                    cpos, nc, self._saturation_factor())

    def _saturation_factor(self) -> float:
        """sat of ``trail_stamp.stamp_one``: scale / (q T V0 G_max), 0 without saturation."""
        p = self.params
        ref = p.q * p.T * p.V0
        if p.saturation <= 0.0 or ref <= 0.0:
            return 0.0
        return self.scale / (ref * p.saturation)

    def produce(self, pos, vel, n: int | None = None, dt: float = 0.05,
                step_time: float = 2.0, ids=None, step_index: int = 0) -> int:
        """Add the footprints of one step, dt * Q(r) = -dt q sum_a V_a{b[r - r_a]} (prod),
        s_a = v_a * step_time. With ``stride`` k only walkers with
        (step_index + id) % k == 0 stamp, with weight k*dt. Returns how many stamped."""
        pos = np.ascontiguousarray(np.asarray(pos, np.float64).reshape(-1, 2))
        vel = np.ascontiguousarray(np.asarray(vel, np.float64).reshape(-1, 2))
        n = len(pos) if n is None else int(n)
        if len(vel) < n:
            raise ValueError(f"vel: expected {n} rows like pos, got {len(vel)}")
        if not (np.all(np.isfinite(pos[:n])) and np.all(np.isfinite(vel[:n]))):
            raise ValueError("pos, vel: expected finite numbers")
        ids = np.arange(n, dtype=np.int64) if ids is None else \
            np.ascontiguousarray(ids, np.int64)
        return self._run_production(pos, vel, ids, n, dt, step_time, step_index,
                                    np.zeros((0, 2)), 0)

    def decay(self, dt: float) -> None:
        """V_tr *= exp(-dt/T) (diffgl), as one multiplication of the global scale."""
        self.scale *= math.exp(-dt / self.params.T)
        if self.scale < RENORM_BELOW:
            self.renormalise()

    def renormalise(self) -> None:
        """Fold the global scale into the grid (one pass); the field is unchanged."""
        self.raw *= self.scale
        self.graw_x *= self.scale
        self.graw_y *= self.scale
        self.scale = 1.0
        self.renormalisations += 1

    def add_force(self, pos, n: int, acc) -> None:
        """acc[:n] -= grad V_tr at pos[:n] (bilinear between cell-centre gradients)."""
        n = int(n)
        if n <= 0:
            return
        kern = TRAIL_FORCE[0] if (self.parallel and n >= 4000) else TRAIL_FORCE[1]
        x0, y0 = self.origin
        kern(self.raw, self.graw_x, self.graw_y, self.scale, x0, y0, self.resolution,
             self.periodic_x, pos, n, acc)

    # ------------------------------------------------------------ direction coupling
    def ground_structure(self) -> np.ndarray:
        """G = -V_tr / (q T V0) (dimensionless; 1 = the steady depth under one walker
        standing still for ever); zeros when q = 0."""
        p = self.params
        ref = p.q * p.T * p.V0
        if ref <= 0.0:
            return np.zeros(self.shape)
        return self.raw * (-self.scale / ref)

    def seen_structure(self) -> np.ndarray:
        """G_vis: the ground structure as seen within the visibility range ([HKM97]),
        computed now from the current field."""
        return smooth_visibility(self.ground_structure(), self.resolution,
                                 self.params.visibility, self.periodic_x)

    def refresh_view(self, now: float | None = None) -> None:
        """Recompute the G_vis that ``turn_directions`` uses (stamped with ``now``)."""
        self._view = np.ascontiguousarray(self.seen_structure())
        self._view_time = -math.inf if now is None else float(now)

    def turn_directions(self, pos, n: int, edes) -> None:
        """edes[:n] <- [edes + kappa grad G_vis] / |...| in place (direction coupling);
        uses the last ``refresh_view`` (computed now if there is none)."""
        n = int(n)
        kappa = self.params.attractiveness
        if n <= 0 or kappa == 0.0 or self.params.q == 0.0:
            return
        if self._view is None:
            self.refresh_view()
        x0, y0 = self.origin
        turn(self._view, x0, y0, self.resolution, self.periodic_x,
              np.ascontiguousarray(pos, np.float64), n, kappa, self.params.sideways, edes)

    def _direction_hook(self, sim, edes) -> None:
        p = self.params
        if not p.enabled or p.coupling != "direction" or p.attractiveness == 0.0 \
                or p.q == 0.0:
            return
        if self._view is None or sim.time - self._view_time >= p.view_interval - 1e-9:
            self.refresh_view(sim.time)
        self.turn_directions(sim.state.raw("pos"), sim.state.n, edes)

    # ------------------------------------------------------------ simulation hooks
    def attach(self, sim) -> "TrailField":
        """Join ``sim``'s equation of motion: the force -grad V_tr (``sim.extra_forces``;
        coupling "force") or the turn of the desired directions (``sim.direction_hooks``;
        coupling "direction") and, after each step, production + decay + usage (``sim.post_step``). The
        trail follows ``self.params.enabled`` at every step (off: no force, frozen field).
        A periodic world (``sim.periodic_x``) makes the grid wrap in x too (the grid is
        rebuilt, empty, if the field was built for the other topology).
        """
        if tuple(float(v) for v in sim.bounds) != self.bounds:
            raise ValueError(f"trail: bounds {self.bounds} differ from the simulation's "
                             f"{tuple(sim.bounds)}")
        periodic = bool(sim.periodic_x)
        if periodic != self.periodic_x:
            # adopt the world's topology (x wraps in a periodic corridor); new grid
            self.periodic_x = periodic
            self._build()
        if self._force_hook in sim.extra_forces:
            return self
        sim.extra_forces.append(self._force_hook)
        sim.post_step.append(self._post_hook)
        sim.direction_hooks.append(self._direction_hook)
        return self

    def detach(self, sim) -> None:
        if self._force_hook in sim.extra_forces:
            sim.extra_forces.remove(self._force_hook)
        if self._post_hook in sim.post_step:
            sim.post_step.remove(self._post_hook)
        if self._direction_hook in sim.direction_hooks:
            sim.direction_hooks.remove(self._direction_hook)

    @classmethod
    def for_sim(cls, sim, params: TrailParams) -> "TrailField":
        """A field over ``sim``'s world, attached to it."""
        return cls(params, sim.bounds, periodic_x=sim.periodic_x,
                   parallel=sim.parallel).attach(sim)

    def _force_hook(self, sim, acc) -> None:
        if not self.params.enabled:
            return
        st = sim.state
        n = st.n
        if self.params.coupling == "force":
            self.add_force(st.raw("pos"), n, acc)
        # this step's state, whose footprints are booked after the step (intdar, n >= 1)
        if len(self._spos) < n:
            cap = max(2 * len(self._spos), n, 64)
            self._spos = np.empty((cap, 2))
            self._svel = np.empty((cap, 2))
            self._sid = np.empty(cap, np.int64)
        self._spos[:n] = st.pos
        # the footprint has the shape of the walker's own ellipse (prod), axis as in Eq7
        axis = getattr(sim, "axis_velocity", None)
        self._svel[:n] = st.vel if axis is None else axis[:n]
        self._sid[:n] = st.id
        self._sn = n
        self._snap_step = sim.steps

    def _post_hook(self, sim) -> None:
        if not self.params.enabled:
            return
        fresh = self._snap_step is not None and self._snap_step == sim.steps - 1
        ns = self._sn if fresh else 0
        self._snap_step = None
        st = sim.state
        self._run_production(self._spos, self._svel, self._sid, ns, sim.params.dt,
                             sim.params.step_time, sim.steps - 1, st.raw("pos"), st.n)
        self.decay(sim.params.dt)

    # ------------------------------------------------------------ publishing
    def copy_field(self, other: "TrailField") -> None:
        """Take over ``other``'s trails (potential and its gradient) on the same grid."""
        if other.shape != self.shape or other.resolution != self.resolution:
            raise ValueError(f"other: expected a field on the same {self.shape} grid of "
                             f"{self.resolution} m, got {other.shape} of {other.resolution} m")
        for name in ("raw", "graw_x", "graw_y"):
            getattr(self, name)[:] = getattr(other, name) * other.scale
        self.scale = 1.0

    def field(self) -> np.ndarray:
        """V_tr (m^2/s^2) as float32 (H, W), row 0 = bottom (y = origin y)."""
        return (self.raw * self.scale).astype(np.float32)

    def field64(self) -> np.ndarray:
        """V_tr as a float64 copy (same layout as ``field``)."""
        return self.raw * self.scale

    def to_occupancy(self, reference: float | None = None) -> np.ndarray:
        """int8 (H, W) in 0..100: round(100 min(1, -V_tr / V_ref)); never -1.

        V_ref = ``reference`` or the parameters' fixed ``TrailParams.reference``, so the
        same V_tr maps to the same value in every frame.
        """
        ref = self.reference if reference is None else float(reference)
        if not (ref > 0):
            raise ValueError(f"reference: expected a strength > 0 m^2/s^2, got {reference}")
        if math.isinf(ref):
            return np.zeros(self.shape, np.int8)
        depth = self.raw * (-self.scale / ref)
        np.clip(depth, 0.0, 1.0, out=depth)
        return np.rint(depth * 100.0).astype(np.int8)

    def values_at(self, points) -> np.ndarray:
        """V_tr interpolated bilinearly between cell centres (NaN outside the grid)."""
        pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 2))
        out = np.empty(len(pts))
        values_at(self.raw, self.origin[0], self.origin[1], self.resolution,
                   self.periodic_x, pts, out)
        return out * self.scale

    def gradient_at(self, points) -> np.ndarray:
        """grad V_tr at the points, (k, 2), as the force uses it (zero outside)."""
        pts = np.ascontiguousarray(np.asarray(points, np.float64).reshape(-1, 2))
        acc = np.zeros((len(pts), 2))
        self.add_force(pts, len(pts), acc)
        return -acc

    def cell_centres(self) -> tuple[np.ndarray, np.ndarray]:
        """x of the columns' centres (W,), y of the rows' centres (H,)."""
        H, W = self.shape
        x0, y0 = self.origin
        r = self.resolution
        return x0 + (np.arange(W) + 0.5) * r, y0 + (np.arange(H) + 0.5) * r

    def steady_depth(self, dt: float) -> float:
        """-V_tr at the cell under a walker standing still for ever, per unit V_a(b):
        dt sum_{n>=1} e^{-n dt/T} = dt / (e^{dt/T} - 1) (-> T for dt << T), times q V0."""
        p = self.params
        return p.q * p.V0 * dt / math.expm1(dt / p.T)
