"""The reported standard errors are calibrated: over independent seeds, about
95 % of per-point estimates lie within 2 reported sigma of the exact value,
and the RMS error matches the RMS reported sigma (issue 4, item 2).  Uses the
closed-form well and tilted plane of bench/calibration.py; the window is wide
enough for binomial noise (3200 estimates: sd 0.004) but not for a sigma that
is 20 % too small (coverage 0.91).  Where a few rare rays carry all of the
variance (sky importance on an open tilted plane: only slivers of horizon cells
see the black ground), the two Agresti-Coull pseudo-events make the error bar
conservative by up to ~25 %: allowed, up to a coverage of 0.985.  Under a sun
beam the sun's rays are few: their floor, counted at the hemisphere's
resolution, made draft error bars 1.5x too large (rms/sigma 0.68)."""
import math
import os
import sys

import numpy as np
import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))),
                                "bench"))
import calibration  # noqa: E402
from pvacc.core import engine  # noqa: E402


@pytest.fixture(scope="module")
def ctx():
    return engine.Context()


@pytest.mark.parametrize("case", ["well", "plane", "well-sun"])
@pytest.mark.parametrize("sampler", ["cosine", "cosine-stratified", "sky-importance"])
@pytest.mark.parametrize("quality", ["draft", "preview"])
def test_two_sigma_coverage(ctx, case, sampler, quality):
    sky = engine.Sky(ctx, "uniform")
    if case == "well":
        scene, pos, nrm = calibration.well_case(ctx, 1.0)
        exact = np.array([calibration.point_view_factor(x, y, 1.0) for x, y, _ in pos])
    elif case == "plane":
        scene, pos, nrm = calibration.plane_case(ctx, 60)
        exact = np.full(len(pos), (1 + math.cos(math.radians(60))) / 2)
    else:  # CIE 12 and a sun beam: the sun's rays carry their own rare-event floor
        name, scene, pos, nrm, sky, exact = next(c for c in calibration.cases(ctx) if "sun beam" in c[0])
    r = calibration.coverage(ctx, scene, sky, pos, nrm, exact, quality, sampler, seeds=50)
    coverage, ratio = r["cover_p"], r["rms"] / r["sigma"]
    print("%s %s %s: coverage %.3f, rms/sigma %.3f" % (case, sampler, quality, coverage, ratio))
    assert 0.925 <= coverage <= 0.985
    assert 0.75 <= ratio <= 1.15
