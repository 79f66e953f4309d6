"""MAD/G with the texel noise taken out (issue 7).

MAD/G = sum_ij w_i w_j |G_i - G_j| / (W^2 mean) x 100 measures how unevenly a
cell is lit (DESIGN.md, the paper's mismatch metric).  Computed from noisy
texel estimates G_i + e_i it is biased high: a uniformly lit cell reads about
1.1 sigma/mean x 100 %.  For independent Gaussian noise of variance s^2 and a
Gaussian spread of the true values of variance t^2, E|G_i - G_j + e_i - e_j|
= 2 sqrt(t^2 + s^2) / sqrt(pi), so the noise is removed in quadrature:

    MAD_true^2 = MAD_obs^2 - (f 2 s / sqrt(pi) / mean x 100)^2

with f = 1 - sum w^2 / W^2 (the pairs i = j add nothing) and s^2 the area
mean of the texel variances.  Exact for Gaussian spreads, and within a few
per cent of the bias on a linear ramp; on a cell split by a shadow edge into
two levels far apart (where noise only widens each level) it removes little
of the bias, never more than all of it (tests/python/test_mismatch.py).
numpy only."""
import math

import numpy as np


def noise_mad_g(stderr, weights, cells, cell_count, mean):
    """Per cell: what texel noise alone adds to MAD/G (in %), the quadrature
    term above."""
    w = np.asarray(weights, dtype=np.float64)
    c = np.asarray(cells, dtype=np.int64)
    s = np.asarray(stderr, dtype=np.float64)
    total = np.bincount(c, weights=w, minlength=cell_count)
    squares = np.bincount(c, weights=w * w, minlength=cell_count)
    variance = np.bincount(c, weights=w * s * s, minlength=cell_count)
    mean = np.asarray(mean, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = 1 - squares / (total * total)
        noise = f * 2 * np.sqrt(variance / total) / math.sqrt(math.pi) / mean * 100
    return np.where((total > 0) & (mean > 0), noise, 0.0)


def mad_g_noise_corrected(mad_g, stderr, weights, cells, cell_count, mean):
    """Per cell: MAD/G (in %) with the texel noise removed in quadrature,
    never below 0."""
    raw = np.asarray(mad_g, dtype=np.float64)
    noise = noise_mad_g(stderr, weights, cells, cell_count, mean)
    return np.sqrt(np.maximum(raw * raw - noise * noise, 0.0))
