"""The add-on end to end against Radiance (bench/blender_radiance.py): the
street canyon saved as a .blend with a two-cell PV panel, baked by the
headless command line at --quality final, each cell's mean Acc against
Radiance's mean over the cell's area under the same CIE sky, and each
cell's year under chicago.epw (--weather) against Radiance's.  A transform
lost in the export (the scaled wall), cells swapped or mixed, a texel
weighted by the wrong area or a normal turned moves a cell by 0.005-0.05,
against a final cell sigma of about 0.0004."""
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import blender_radiance as br  # noqa: E402

# Radiance's error in a cell mean (docs/blender_radiance.md): below 1e-4 of bias at its rays, and its noise
RADIANCE_ERROR = 0.001


@pytest.fixture(scope="module")
def comparison():
    return br.compare()


def test_each_cell_of_the_baked_panel_matches_radiance(comparison):
    for r in comparison:
        for cell in (0, 1):
            pv, sigma = r["pvacc"][3][cell], r["sigma"][3][cell]
            assert abs(pv - r["radiance"][cell]) <= 4 * sigma + RADIANCE_ERROR, (
                "sky %s, cell %d: pvacc %.5f +- %.5f, Radiance %.5f" % (
                    r["sky"], cell + 1, pv, sigma, r["radiance"][cell]))


def test_the_bake_models_the_whole_panel_and_the_walls_matter(comparison):
    for r in comparison:
        assert r["area"] == pytest.approx([1.0, 1.0], rel=1e-6), r["area"]
        assert min(r["points"]) >= 400, r["points"]   # 20 x 20 texels of 0.05 m a cell
        # the east wall shades the east cell more in the morning sun's skies: they differ beyond noise
    low_east = [r for r in comparison if r["sky"][1] < 20][0]
    assert low_east["radiance"][0] - low_east["radiance"][1] > 0.01
    assert np.all(np.array([r["radiance"] for r in comparison]) < 0.9)   # the walls take a real share


def test_each_cell_s_year_under_a_weather_file_matches_radiance():
    """The --weather bake's irradiation_kwh_m2 of each cell, against Radiance's
    mean over the cell: within 4 sigma + 0.3 % (docs/annual.md: gendaymtx's
    sky differs from pvacc's by 0.13 % on an open south 30 degree plane)."""
    r = br.compare_annual()
    for cell in (0, 1):
        pv, sigma, rd = r["pvacc"][3][cell], r["sigma"][3][cell], r["radiance"][cell]
        assert abs(pv - rd) <= 4 * sigma + 0.003 * rd, "cell %d: pvacc %.2f +- %.2f, Radiance %.2f kWh/m2" % (
            cell + 1, pv, sigma, rd)
        assert rd < 0.7 * r["open"][3][cell]   # the walls take a real share of the year
