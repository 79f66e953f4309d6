"""Acc under the CIE General Skies on obstructed planes, against Radiance
(bench/cie_radiance.py): the street canyon's five planes under all 15 sky
types with the sun high in the south-west, and the types that brighten
towards the sun most with it low in the east.  Radiance's sky is ISO 15469's
formula in its own function language, so the sky model, the walls' shading
and E_ref are all computed apart from pvacc.  A sun mirrored (azimuth
conventions), a gradation or indicatrix term lost, or the walls missing a
part of the sky move these values by 5-50 sigma."""
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import cie_radiance as cr  # noqa: E402

# Radiance's own error at 65536 ambient rays (docs/cie_radiance.md): under the uniform sky, where
# pvacc's sigma is near 0, its runs agree with pvacc within 0.0003, and its run at 4x the rays moves
# values by up to 0.0015
RADIANCE_NOISE = 0.002


@pytest.fixture(scope="module")
def comparison():
    high, low = cr.SUNS
    r = cr.compare(suns=(high,))
    r.update(cr.compare(kinds=(7, 12, 15), suns=(low,)))
    return r


def test_acc_of_every_plane_under_every_sky_type_matches_radiance(comparison):
    for (kind, alt, az), v in comparison.items():
        pv, rd = v["pvacc"], v["radiance"]
        for variant in ("obstructed", "open"):
            for k, (name, _, _) in enumerate(cr.PLANES):
                allowed = 4 * pv[variant + "_sigma"][k] + RADIANCE_NOISE
                assert abs(pv[variant][k] - rd[variant][k]) <= allowed, (
                    "type %d, sun %g/%g, %s (%s): pvacc %.5f +- %.5f, Radiance %.5f" % (
                        kind, alt, az, name, variant, pv[variant][k], pv[variant + "_sigma"][k], rd[variant][k]))


def test_the_differences_are_noise_not_a_bias(comparison):
    z = np.concatenate([(v["pvacc"]["obstructed"] - v["radiance"]["obstructed"]) /
                        np.hypot(v["pvacc"]["obstructed_sigma"], RADIANCE_NOISE / 2) for v in comparison.values()])
    assert np.sqrt(np.mean(z ** 2)) < 1.5, "RMS z %.2f over %d values" % (np.sqrt(np.mean(z ** 2)), len(z))
    assert abs(np.mean(z)) < 4 / np.sqrt(len(z)), "mean z %.2f over %d values" % (np.mean(z), len(z))


def test_the_walls_and_the_sun_matter_here(comparison):
    """The case must be one that the mistakes above would fail: the walls
    take a real share of each plane's light, and the sun's place changes Acc."""
    for (kind, alt, az), v in comparison.items():
        rd = v["radiance"]
        assert np.all(rd["obstructed"] < 0.97 * rd["open"]), (kind, alt, az)
    by_type = {kind: v["radiance"]["obstructed"] for (kind, alt, az), v in comparison.items() if alt > 20}
    assert np.max(np.abs(by_type[12] - by_type[5])) > 0.02   # a clear sky's sun against a uniform sky
