"""MAD/G with the texel noise removed (addon/pvacc/core/mismatch.py, issue 7).

Synthetic cells of 2000 equal texels with a known field of true values, plus
Gaussian noise of a known sigma, averaged over 20 draws: the corrected MAD/G
must sit near the noise-free value where the raw one is biased high.  Then a
real bake: the floor of a 1 m well at 16 and 64 samples per point against the
closed form's own MAD/G."""
import math
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
from pvacc.core import engine, mismatch  # noqa: E402


def mad_g(values, weights):
    """sum_ij w_i w_j |G_i - G_j| / (W^2 mean) x 100, written again here."""
    o = np.argsort(values)
    g, w = values[o], weights[o]
    total = w.sum()
    below = np.cumsum(w) - w
    above = total - below - w
    return 2 * np.sum(w * g * (below - above)) / (total * np.sum(w * g)) * 100


N = 2000
X = (np.arange(N) + 0.5) / N
FIELDS = {"uniform": np.full(N, 0.8), "ramp": 0.5 + 0.4 * X,
          "gaussian": 0.7 + 0.05 * np.random.default_rng(7).standard_normal(N),
          "shadow edge": np.where(X < 0.3, 0.35, 0.9)}


@pytest.mark.parametrize("sigma", [0.01, 0.03])
@pytest.mark.parametrize("field", sorted(FIELDS))
def test_noise_is_removed(field, sigma):
    g = FIELDS[field]
    w = np.ones(N)
    rng = np.random.default_rng(11)
    raw, corrected = [], []
    for _ in range(20):
        obs = g + sigma * rng.standard_normal(N)
        r = mad_g(obs, w)
        raw.append(r)
        corrected.append(mismatch.mad_g_noise_corrected([r], np.full(N, sigma), w, np.zeros(N, int), 1,
                                                         [obs.mean()])[0])
    truth, raw, corrected = mad_g(g, w), float(np.mean(raw)), float(np.mean(corrected))
    print("%s, sigma %.2f: true %.3f %%, raw %.3f %%, corrected %.3f %%" % (field, sigma, truth, raw, corrected))
    # the noise alone: 2 sigma / sqrt(pi) / mean x 100 (1.4 % at 0.01, 4.2 % at 0.03 here)
    bias = raw - truth
    assert bias > 0.05
    if field == "shadow edge":
        # two levels far apart: noise moves few pairs' order, the bias is small
        # and the quadrature rule removes only part of it; never more than all
        assert truth - 0.1 * bias <= corrected <= raw
    elif field == "uniform":
        assert corrected < 0.1 * raw
    else:  # smooth and Gaussian spreads: the rule is exact or nearly so
        assert abs(corrected - truth) < 0.2 * bias


def test_a_well_floor_at_few_samples_reads_its_closed_form():
    import calibration
    ctx = engine.Context()
    scene, _, _ = calibration.well_case(ctx, 1.0)
    m = 32
    c = (np.arange(m) + 0.5) / m
    xx, yy = np.meshgrid(c, c, indexing="ij")
    pos = np.stack([xx.ravel(), yy.ravel(), np.zeros(m * m)], axis=1)
    nrm = np.tile([0, 0, 1.0], (m * m, 1))
    truth = mad_g(np.array([calibration.point_view_factor(a, b, 1.0) for a, b, _ in pos]), np.ones(m * m))
    sky = engine.Sky(ctx, "uniform")
    for samples in (16, 64):
        job = engine.Job(ctx, scene, sky, pos, nrm, settings=engine.Settings(samples=samples, seed=5,
                                                                              sampler="cosine"))
        job.run()
        r, cell = job.point_results(), job.cell_results()[0]
        job.close()
        corrected = mismatch.mad_g_noise_corrected([cell["mad_g"]], r["acc_stderr"], np.ones(m * m),
                                                   np.zeros(m * m, int), 1, [cell["acc_mean"]])[0]
        print("well floor, %d samples: closed form %.2f %%, raw %.2f %%, corrected %.2f %%"
              % (samples, truth, cell["mad_g"], corrected))
        assert cell["mad_g"] > 2 * truth          # the raw value is mostly noise
        assert abs(corrected - truth) < 0.3 * truth
    scene.close(), sky.close(), ctx.close()
