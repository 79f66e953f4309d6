"""Quality presets: each is a promise about the error, not a sample count.

A preset sets the target standard error of Acc at every texel and of every
cell mean; the engine's two-stage adaptive sampling then spends, per texel,
what that texel needs (an unshaded texel under the uniform dome needs only
enough samples to resolve 1/N; a texel deep in a recess needs thousands), up
to a cap.  The achieved standard errors are reported per texel and per cell.
Measured prices and errors of each preset: docs/accuracy.md.  No bpy."""
import numpy as np

QUALITY_PRESETS = {
    # target_stderr: per texel; cell_target_stderr: per cell mean (area-weighted).
    "draft": dict(target_stderr=0.02, cell_target_stderr=0.005, min_samples=32, max_samples=512),
    "preview": dict(target_stderr=0.01, cell_target_stderr=0.002, min_samples=64, max_samples=2048),
    "final": dict(target_stderr=0.003, cell_target_stderr=0.0005, min_samples=128, max_samples=8192),
    # for validation: a tenth of final's error per texel
    "reference": dict(target_stderr=0.0003, cell_target_stderr=0.00005, min_samples=256,
                      max_samples=1 << 20),
}


# The add-on's cap on what a cell's extremes cost: at most half of its main
# pass (pvacc_job_set_extreme_budget).  Cells of thousands of texels keep the
# full 16x refinement; a 1 x 1.7 m module of 0.1 m texels, a third of whose
# texels can hold its minimum or maximum, gets 1x (extremes as precise as one
# texel), which made a district bake 2.7x faster (docs/performance.md).
EXTREME_BUDGET = 0.5

# Batches behind each texel's estimate (pvacc_job_set_batches): 16 unless
# the user asks for fewer.  Fewer, larger nets cut the variance at the same
# rays where visibility has edges (8 batches: 1.3-1.4x on the well, the
# dwelling's roof, a courtyard), and on flat faces the pooled error bars keep
# their tails (the dwelling, 8 batches: 5-9 texels beyond 4 combined sigma,
# normal 6.0).  But pooling lends a texel its neighbours' degrees of freedom
# only where their variances agree: on blend_fixtures/curved.blend (final,
# uniform sky) the prior's weight came out at 0.56 degrees of freedom, and
# with 8 batches 13 of 12257 texels missed by more than 4 combined sigma
# (normal 0.8; 16 batches: 2).  So 8 is the user's choice (--batches 8), not
# the default, until the batch count can follow the pooling.
DEFAULT_BATCHES = 16

# The presets' paired tiles (pvacc_job_set_paired_tiles): each tile of up to
# 16 neighbouring texels has a reference that takes (1 + F) x the samples its
# members share, the others pair with it.  At F = 4 the presets spend 0.71 /
# 0.81 / 0.86x the rays of a fixed count of the same RMS texel error on the
# dwelling (without tiles 0.96 / 1.38 / 1.60x; docs/tails.md), keep their
# tails (4-sigma misses at the normal rate) and every cell within its target
# (the tiles' covariance is bounded per cell, pvacc_job_set_cell_targets).  On
# the district's sample at final (stop 35), F = 2 / 8 traced 1.25x / 0.85x the
# rays x error^2 of F = 4, but F = 8 let 2 % of the cells exceed their target
# (by up to 6 %).  Noise is correlated within a tile: --paired-tiles 0 turns
# them off.  Fixed sample counts keep one count per texel (no tiles).  Weather
# bakes pair too: a member's cell tally adds its tile's shift bin by bin, so
# the hours' split stays exact (docs/annual.md: 1.5-2x faster at the presets).
PAIR_FACTOR = 4


def pair_factor(requested, adaptive):
    """The paired tiles' reference factor a bake runs with: requested when it
    is >= 0 (0: off), else (-1, the default) PAIR_FACTOR for an adaptive
    preset, under one sky or a weather file's, and off for fixed counts."""
    if requested >= 0:
        return int(requested)
    return PAIR_FACTOR if adaptive else 0


def batch_count(requested=0):
    """The batches the add-on bakes with: requested, else DEFAULT_BATCHES
    (pooled error bars or not: the pooling cannot be relied on to make up the
    degrees of freedom that fewer batches lose)."""
    return int(requested) or DEFAULT_BATCHES


def point_targets(weights, cells, cell_count, texel_target, cell_target, texel_groups=None):
    """Per-point target standard errors that meet both targets: a cell mean
    sum_i w_i x_i / W has variance sum_i w_i^2 s_i^2 / W^2, so points at
    s_i <= cell_target * W / sqrt(sum_i w_i^2) give a cell error <= cell_target.
    Cells with many texels are bound by the texel target, cells with few (small
    cells, coarse texels) by the cell target.  A texel's value is the area mean
    of its points (fragments, texel_groups gives each point's texel): the same
    rule over a texel's points meets the texel target on the texel's value, so
    a texel cut by a face edge into two halves costs what a whole one does."""
    w = np.asarray(weights, dtype=np.float64)
    c = np.asarray(cells, dtype=np.int64)
    total = np.bincount(c, weights=w, minlength=cell_count)
    squares = np.bincount(c, weights=w * w, minlength=cell_count)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_cell = np.where(squares > 0, cell_target * total / np.sqrt(squares), texel_target)
    per_texel = np.full(len(w), float(texel_target))
    if texel_groups is not None and len(w):
        _, g = np.unique(np.asarray(texel_groups), return_inverse=True)
        t_total = np.bincount(g, weights=w)
        t_squares = np.bincount(g, weights=w * w)
        with np.errstate(divide="ignore", invalid="ignore"):
            relax = np.where(t_squares > 0, t_total / np.sqrt(t_squares), 1.0)
        per_texel = texel_target * relax[g]
    return np.minimum(per_texel, per_cell[c])
