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


def point_targets(weights, cells, cell_count, texel_target, cell_target):
    """Per-point target standard errors that meet both targets: a cell mean
    sum_i w_i x_i / W has variance sum_i w_i^2 s_i^2 / W^2, so points at
    s_i <= cell_target * W / sqrt(sum_i w_i^2) give a cell error <= cell_target.
    Cells with many texels are bound by the texel target, cells with few (small
    cells, coarse texels) by the cell target."""
    w = np.asarray(weights, dtype=np.float64)
    c = np.asarray(cells, dtype=np.int64)
    total = np.bincount(c, weights=w, minlength=cell_count)
    squares = np.bincount(c, weights=w * w, minlength=cell_count)
    with np.errstate(divide="ignore", invalid="ignore"):
        per_cell = np.where(squares > 0, cell_target * total / np.sqrt(squares), texel_target)
    return np.minimum(texel_target, per_cell[c])
