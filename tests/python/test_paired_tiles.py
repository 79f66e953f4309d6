"""Paired tiles through the Python binding (engine.Job.set_paired_tiles): a
fixed-count bake of the closed-form well floor stays within its error bars of
the exact values, with smaller texel errors than each point on its own at the
same samples per point (the references take more); an adaptive bake does too,
and its cells' error bars stay within their targets (set_cell_targets); points
flagged to stay on their own (set_point_pairing) add no covariance; bad
values are named.  The statistics over seeds are in tests/c/test_paired.c; the
district's figures in docs/performance.md."""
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


def adaptive_bake(ctx, scene, sky, pos, nrm, seed, cell_target, may_pair=None):
    n = len(pos)
    cells = (pos[:, 0] > 0.5).astype(np.uint32)   # two cells: the floor's halves
    job = engine.Job(ctx, scene, sky, pos, nrm, np.full(n, 1.0 / n), cells, 2, None,
                     engine.Settings(quality="preview", seed=seed, threads=2))
    job.set_paired_tiles(4)
    job.set_cell_targets([cell_target, cell_target])
    if may_pair is not None:
        job.set_point_pairing(may_pair)
    job.run()
    r, c = job.point_results(), job.cell_results()
    job.close()
    return r["acc"], r["acc_stderr"], c, cells


def test_adaptive_paired_tiles_keep_both_targets():
    ctx = engine.Context()
    sky = engine.Sky(ctx, "uniform")
    scene, pos, nrm = calibration.well_case(ctx, 0.25)
    exact = np.array([calibration.point_view_factor(x, y, 0.25) for x, y, _ in pos])
    z = []
    for seed in (1, 2, 3):
        acc, se, cells, which = adaptive_bake(ctx, scene, sky, pos, nrm, seed, 0.004)
        z.append((acc - exact) / se)
        for c in (0, 1):
            cell_exact = exact[which == c].mean()
            assert cells[c]["acc_mean_stderr"] <= 0.004, (seed, c, cells[c]["acc_mean_stderr"])
            assert abs(cells[c]["acc_mean"] - cell_exact) < 4 * cells[c]["acc_mean_stderr"], (seed, c)
    rms_z = float(np.sqrt(np.mean(np.concatenate(z) ** 2)))
    print("adaptive, paired: RMS z %.3f" % rms_z)
    assert 0.8 < rms_z < 1.2


def test_points_on_their_own_add_no_covariance():
    ctx = engine.Context()
    sky = engine.Sky(ctx, "uniform")
    scene, pos, nrm = calibration.well_case(ctx, 0.25)
    n = len(pos)
    for may_pair, target in ((np.zeros(n, bool), 0.004), (None, 1e-6)):  # flagged; a target with no room
        acc, se, cells, which = adaptive_bake(ctx, scene, sky, pos, nrm, 5, target, may_pair)
        for c in (0, 1):
            own = np.sqrt(np.sum((se[which == c] / n) ** 2)) / np.mean(which == c)
            assert cells[c]["acc_mean_stderr"] == pytest.approx(own, rel=1e-9)


def test_cell_targets_and_pairing_flags_are_checked():
    ctx = engine.Context()
    sky = engine.Sky(ctx, "uniform")
    scene, pos, nrm = calibration.well_case(ctx, 0.25)
    n = len(pos)
    job = engine.Job(ctx, scene, sky, pos, nrm, np.ones(n), np.zeros(n, np.uint32), 1, None,
                     engine.Settings(quality="preview"))
    job.set_paired_tiles(4)
    with pytest.raises(engine.PvaccError, match="cell 0: target standard error -1"):
        job.set_cell_targets([-1.0])
    with pytest.raises(ValueError, match="cell targets: shape"):
        job.set_cell_targets([0.1, 0.1])
    with pytest.raises(ValueError, match="point pairing: shape"):
        job.set_point_pairing(np.ones(n + 1, bool))
    job.close()


def test_bake_options_take_paired_tiles():
    from pvacc.core.options import BakeOptions
    BakeOptions(samples=256, paired_tiles=4).validate()
    BakeOptions(quality="final", paired_tiles=4).validate()
    assert BakeOptions(quality="final", paired_tiles=4, weather="x.epw").pair_factor() == 4   # weather pairs too
    with pytest.raises(ValueError, match="paired tiles 65"):
        BakeOptions(samples=256, paired_tiles=65).validate()
    with pytest.raises(ValueError, match="paired tiles -2"):
        BakeOptions(paired_tiles=-2).validate()


def test_paired_tiles_default_to_the_presets_only():
    """The default (-1): quality.PAIR_FACTOR under an adaptive preset, one sky or a weather file's (a
    member's cell tally adds its tile's shift), off with a fixed count; an explicit factor, 0 included,
    always stands."""
    from pvacc.core.options import BakeOptions
    from pvacc.core.quality import PAIR_FACTOR
    assert PAIR_FACTOR == 4
    assert BakeOptions(quality="final").validate().pair_factor() == PAIR_FACTOR
    assert BakeOptions(quality="draft", paired_tiles=0).validate().pair_factor() == 0
    assert BakeOptions(quality="draft", paired_tiles=8).validate().pair_factor() == 8
    assert BakeOptions(samples=256).validate().pair_factor() == 0
    assert BakeOptions(samples=256, paired_tiles=2).validate().pair_factor() == 2
    assert BakeOptions(quality="final", weather="x.epw").pair_factor() == PAIR_FACTOR
    assert BakeOptions(quality="final", weather="x.epw", paired_tiles=0).pair_factor() == 0
    assert BakeOptions(samples=256, weather="x.epw").pair_factor() == 0
