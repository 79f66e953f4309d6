"""Open planes under climates pvacc was not developed with (issue 8: "expect
the results to be checked on other climates"): NREL's TMY3 files of
Greensboro NC (36 N) and Sand Point AK (55 N, cloudy, a winter sun below 12
degrees) that pvlib ships, written as EPW (bench/annual_radiance.py
tmy3_epw).  Each plane's bake (one cumulative sky, the year and June) against
the deterministic quadrature of the same model hour by hour
(bench/annual_planes.py), to DESIGN.md 6.1's 4 sigma + 0.3 %; its months and
hours from the cell tallies and the sun pass.  A map row that misplaced a
horizon band, a sun an hour off or a month's hours in the wrong place moves
these by percent."""
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "bench"))
import annual_planes as ap  # noqa: E402
import annual_radiance as ar  # noqa: E402


@pytest.fixture(scope="module", params=sorted(ar.OTHER_CLIMATES))
def climate(request, tmp_path_factory):
    epw = ar.tmy3_epw(ar.pvlib_tmy3(ar.OTHER_CLIMATES[request.param]),
                      str(tmp_path_factory.mktemp("weather") / (request.param + ".epw")))
    return request.param, ap.compare(epw, samples=4096, seed=5)


def test_each_plane_matches_the_hour_by_hour_quadrature(climate):
    site, r = climate
    for period, p in r["periods"].items():
        for k, (plane, _, _) in enumerate(ap.PLANES):
            allowed = 4 * p["sigma"][k] + 0.003 * p["quadrature"][k]
            assert abs(p["bake"][k] - p["quadrature"][k]) <= allowed, (
                "%s, %s, %s: bake %.2f, quadrature %.2f kWh/m2 (allowed %.2f)" % (
                    site, period, plane, p["bake"][k], p["quadrature"][k], allowed))


def test_the_hours_add_up_to_the_period_and_follow_the_quadrature(climate):
    site, r = climate
    for period, p in r["periods"].items():
        # the series is the bake's total split by hour (exactly, but for the sun pass's own draw)
        assert np.all(np.abs(p["series"] - p["bake"]) <= 4 * p["sigma"] + 1e-3 * p["bake"]), (site, period)
        assert np.all(p["month_dev"] < 0.01), "%s, %s: a month off by %s" % (site, period, p["month_dev"])
        # an hour's light is within a few W/m2 of the quadrature's (RMS over the period)
        assert np.all(p["hour_rms"] < 5), "%s, %s: hourly RMS %s W/m2" % (site, period, p["hour_rms"])
