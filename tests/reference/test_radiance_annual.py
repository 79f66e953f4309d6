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
wall moves these by percent.

Four climates: chicago.epw, the same moved south, and two that pvacc was not
developed with, written as EPW from the TMY3 files pvlib ships (Greensboro NC,
36 N, humid subtropical; Sand Point AK, 55 N, a cloudy coast whose winter sun
stays below 12 degrees).  The sky parts are compared after adding to pvacc's
what gendaymtx's own change to the Perez model moves (it raises the
brightness Delta of intermediate skies to 0.2; computed in the run with
pvacc's sky of each such hour: bench/annual_radiance.py delta_floor_shift):
at Sand Point that is 0.9 % of a wall's sky, which alone would exceed the
allowance."""
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import annual_radiance as ar  # noqa: E402

SITES = ("chicago", "southern") + tuple(ar.OTHER_CLIMATES)


@pytest.fixture(scope="module", params=SITES)
def comparison(request, tmp_path_factory):
    site = request.param
    out = str(tmp_path_factory.mktemp("weather") / (site + ".epw"))
    epw = (ar.EPW if site == "chicago" else ar.southern_epw(ar.EPW, out) if site == "southern"
           else ar.tmy3_epw(ar.pvlib_tmy3(ar.OTHER_CLIMATES[site]), out))
    return site, ar.compare(epw)


def test_each_plane_s_year_matches_radiance_part_by_part(comparison):
    site, r = comparison
    pv, rd = r["obstructed"]["pvacc"], r["obstructed"]["radiance"]
    sky = ar.pvacc_as_radiance_sky(r, "obstructed")
    for k, (name, _, _) in enumerate(ar.PLANES):
        allowed = 4 * pv["sigma"][k] + 0.003 * rd["total"][k]
        ours = {"sky": sky[k], "ground": pv["ground"][k], "sun": pv["sun"][k],
                "total": pv["total"][k] + sky[k] - pv["sky"][k]}
        for part in ar.PARTS:
            assert abs(ours[part] - rd[part][k]) <= allowed, (
                "%s, %s, %s: pvacc %.2f, Radiance %.2f kWh/m2 (allowed %.2f)" % (
                    site, name, part, ours[part], rd[part][k], allowed))


def test_open_planes_match_radiance_with_its_sky_model_accounted_for(comparison):
    """The open planes' sky: pvacc's, with gendaymtx's Delta floor added,
    against gendaymtx's (the geometry is trivial here: the sky models are
    what is compared)."""
    site, r = comparison
    pv, rd = r["open"]["pvacc"], r["open"]["radiance"]
    sky = ar.pvacc_as_radiance_sky(r, "open")
    for k, (name, _, _) in enumerate(ar.PLANES):
        allowed = 4 * pv["sigma"][k] + 0.003 * rd["total"][k]
        assert abs(sky[k] - rd["sky"][k]) <= allowed, "%s, open %s: sky %.2f, Radiance %.2f (allowed %.2f)" % (
            site, name, sky[k], rd["sky"][k], allowed)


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
