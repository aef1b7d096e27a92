"""Linear stability of the lattice model ([HMS94] Fig. 5, module ``lattice``): the
critical diffusion constant D_crit = n q T / gamma of the continuum model, with the
saturation correction, and the lattice's own growth factor and D_crit, which check the
derivation in ``lattice``'s module docstring."""
from __future__ import annotations

import math

import numpy as np

from .lattice import DIRECTIONS
from .lattice_params import LatticeParams, view_turns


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
