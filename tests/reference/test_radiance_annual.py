"""A year of light on obstructed planes, against Radiance (rcontrib's daylight
coefficients, rtrace's sun rays, gendaymtx's skies: bench/annual_radiance.py):
a street canyon of two black walls and five planes, under chicago.epw and the
same climate moved to the southern hemisphere (the sun passes the walls from
the other side).  The tools share the suns and the ground's rule, not their
sky models (gendaymtx's differs from pvacc's by up to 0.6 % on open planes,
docs/annual.md), so the totals are held to 4 sigma + 0.3 % and the shading
factors (obstructed / open), which those differences cancel from, to 4 sigma
+ 0.001.  A wall missing from one of the sky, the ground or the suns, a sun
on the wrong side, a shadow an hour or a day off, or a ground seen through a
wall moves these by percent."""
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import annual_radiance as ar  # noqa: E402

SITES = ("chicago", "southern")


@pytest.fixture(scope="module", params=SITES)
def comparison(request, tmp_path_factory):
    epw = ar.EPW if request.param == "chicago" else ar.southern_epw(
        ar.EPW, str(tmp_path_factory.mktemp("weather") / "southern.epw"))
    return request.param, ar.compare(epw)


def test_each_plane_s_year_matches_radiance_part_by_part(comparison):
    site, r = comparison
    pv, rd = r["obstructed"]["pvacc"], r["obstructed"]["radiance"]
    for k, (name, _, _) in enumerate(ar.PLANES):
        allowed = 4 * pv["sigma"][k] + 0.003 * rd["total"][k]
        for part in ar.PARTS:
            assert abs(pv[part][k] - rd[part][k]) <= allowed, (
                "%s, %s, %s: pvacc %.2f, Radiance %.2f kWh/m2 (allowed %.2f)" % (
                    site, name, part, pv[part][k], rd[part][k], allowed))


def test_the_walls_shading_factors_match_radiance(comparison):
    site, r = comparison
    po, pb = r["open"]["pvacc"], r["obstructed"]["pvacc"]
    fp, fr = ar.shading_factor(r, "pvacc", "total"), ar.shading_factor(r, "radiance", "total")
    for k, (name, _, _) in enumerate(ar.PLANES):
        sigma = (pb["sigma"][k] + fp[k] * po["sigma"][k]) / po["total"][k]
        assert 0.3 < fr[k] < 0.99, "%s, %s: the walls must shade the plane in part (%.3f)" % (site, name, fr[k])
        assert abs(fp[k] - fr[k]) <= 4 * sigma + 0.001, "%s, %s: shading factor %.4f, Radiance %.4f" % (
            site, name, fp[k], fr[k])


def test_the_hourly_sun_is_shaded_in_the_same_hours(comparison):
    site, r = comparison
    differ, shaded, lit = ar.sun_hour_disagreements(r)
    for k, (name, _, _) in enumerate(ar.PLANES):
        assert shaded[k] > 0, "%s, %s: no shaded hour; the case tests nothing" % (site, name)
        assert differ[k] <= 2 + 0.005 * lit[k], "%s, %s: %d of %d lit hours shaded by one tool only" % (
            site, name, differ[k], lit[k])
    # and the hours' light itself: within the sun pass's noise of the centre ray's
    d = r["obstructed"]["pvacc"]["sun_hourly"] - r["obstructed"]["radiance"]["sun_hourly"]
    assert np.sqrt(np.mean(d ** 2)) < 15, "%s: hourly sun RMS difference %.1f W/m2" % (site, np.sqrt(np.mean(d ** 2)))
