"""What walkers see of the trails in the direction coupling of [HKM97]: the ground
structure smoothed by the visibility exp(-|r - r'|/sigma_vis), G_vis, by FFT."""
from __future__ import annotations

import math

import numpy as np


def visibility_kernel(resolution: float, visibility: float) -> np.ndarray:
    """exp(-|d|/sigma_vis) at cell offsets d up to 5 sigma_vis (square (2R+1)^2 array,
    centre = offset 0), normalised to sum 1 ([HKM97] visibility; the cut loses
    (1 + 5) e^-5 = 4 % of the continuous weight, which the normalisation restores)."""
    R = max(int(math.ceil(5.0 * visibility / resolution)), 1)
    d = np.arange(-R, R + 1) * resolution
    k = np.exp(-np.hypot(d[:, None], d[None, :]) / visibility)
    return k / k.sum()


def smooth_visibility(g: np.ndarray, resolution: float, visibility: float,
                      periodic_x: bool = False) -> np.ndarray:
    """G_vis = the grid g convolved with ``visibility_kernel`` (zero outside the grid;
    wrapped in x when ``periodic_x``), by FFT."""
    H, W = g.shape
    k = visibility_kernel(resolution, visibility)
    R = k.shape[0] // 2
    Ny = H + 2 * R
    if periodic_x:
        Nx = W
        kk = np.zeros((Ny, Nx))
        cols = np.arange(-R, R + 1) % Nx
        for j, c in enumerate(cols):
            kk[: 2 * R + 1, c] += k[:, j]
        # offsets -R..R in y sit at rows 0..2R (shifted by R), in x at their own column
        out = np.fft.irfft2(np.fft.rfft2(np.pad(g, ((0, 2 * R), (0, 0)))) *
                            np.fft.rfft2(kk), s=(Ny, Nx))
        return out[R:R + H, :]
    Nx = W + 2 * R
    kk = np.zeros((Ny, Nx))
    kk[: 2 * R + 1, : 2 * R + 1] = k
    out = np.fft.irfft2(np.fft.rfft2(g, s=(Ny, Nx)) * np.fft.rfft2(kk), s=(Ny, Nx))
    return out[R:R + H, R:R + W]
