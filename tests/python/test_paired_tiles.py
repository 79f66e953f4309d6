"""Paired tiles through the Python binding (engine.Job.set_paired_tiles): a
fixed-count bake of the closed-form well floor stays within its error bars of
the exact values, with smaller texel errors than each point on its own at the
same samples per point (the references take more); an
adaptive job refuses the tiles, naming why.  The statistics over seeds are in
tests/c/test_paired.c; the district's figures in docs/performance.md."""
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                                "bench"))
import calibration  # noqa: E402
from pvacc.core import engine  # noqa: E402


def bake(ctx, scene, sky, pos, nrm, factor, seed):
    settings = engine.Settings(samples=256, seed=seed, threads=2)
    n = len(pos)
    job = engine.Job(ctx, scene, sky, pos, nrm, np.full(n, 1.0 / n), np.zeros(n, np.uint32), 1, None, settings)
    job.set_paired_tiles(factor)
    job.run()
    r, cell = job.point_results(), job.cell_results()[0]
    job.close()
    return r["acc"], r["acc_stderr"], cell


def test_paired_tiles_stay_within_their_error_bars():
    ctx = engine.Context()
    sky = engine.Sky(ctx, "uniform")
    scene, pos, nrm = calibration.well_case(ctx, 0.25)
    exact = np.array([calibration.point_view_factor(x, y, 0.25) for x, y, _ in pos])
    errors = {}
    for factor in (0, 4):
        squares, z = [], []
        for seed in (1, 2, 3):
            acc, se, cell = bake(ctx, scene, sky, pos, nrm, factor, seed)
            squares.append(np.mean((acc - exact) ** 2))
            z.append((acc - exact) / se)
            cell_z = (cell["acc_mean"] - exact.mean()) / cell["acc_mean_stderr"]
            assert abs(cell_z) < 4, (factor, seed, cell_z)
        errors[factor] = float(np.sqrt(np.mean(squares)))
        rms_z = float(np.sqrt(np.mean(np.concatenate(z) ** 2)))
        print("factor %d: RMS texel error %.5f, RMS z %.3f" % (factor, errors[factor], rms_z))
        assert 0.8 < rms_z < 1.2
    assert errors[4] < errors[0]  # (0.94x here: the floor's view changes fast near the walls; 0.6x on roofs)


def test_adaptive_jobs_refuse_paired_tiles():
    ctx = engine.Context()
    sky = engine.Sky(ctx, "uniform")
    scene, pos, nrm = calibration.well_case(ctx, 0.25)
    n = len(pos)
    job = engine.Job(ctx, scene, sky, pos, nrm, np.ones(n), np.zeros(n, np.uint32), 1, None,
                     engine.Settings(quality="preview"))
    with pytest.raises(engine.PvaccError, match="fixed sample count"):
        job.set_paired_tiles(4)
    job.close()


def test_bake_options_take_paired_tiles_only_with_a_fixed_count():
    from pvacc.core.options import BakeOptions
    BakeOptions(samples=256, paired_tiles=4).validate()
    with pytest.raises(ValueError, match="paired tiles 4: need a fixed sample count"):
        BakeOptions(quality="final", paired_tiles=4).validate()
    with pytest.raises(ValueError, match="paired tiles 65"):
        BakeOptions(samples=256, paired_tiles=65).validate()
