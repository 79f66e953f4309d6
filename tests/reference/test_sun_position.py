"""The sun's position against NREL SPA as pvlib implements it (an
independent reference, run in its own venv: tools/run_reference_tests.sh):
geometric (no refraction) altitude and azimuth within 0.01 degree over
1976-2030 (TMY files mix those years) at four latitudes, every 7th hour."""
import numpy as np
import pandas as pd
import pvlib
import pytest

from pvacc.core import engine

SITES = [("Chicago", 41.98, -87.92), ("Cape Town", -33.9, 18.4), ("Reykjavik", 64.1, -21.9),
         ("Singapore", 1.3, 103.8), ("Tromso (midnight sun)", 69.65, 18.96)]


@pytest.mark.parametrize("name, lat, lon", SITES, ids=[s[0] for s in SITES])
def test_sun_position_matches_spa_within_a_hundredth_of_a_degree(name, lat, lon):
    times = pd.date_range("1976-01-01 00:30", "2030-12-31 23:30", freq="7h", tz="UTC")
    ref = pvlib.solarposition.spa_python(times, lat, lon, altitude=0, delta_t=67.0)
    hours = times.hour + times.minute / 60.0
    ours = np.array([engine.sun_position(t.year, t.month, t.day, h, lat, lon)
                     for t, h in zip(times, hours)])
    ref_alt = 90.0 - ref["zenith"].to_numpy()
    up = ref_alt > -1.0       # the hours that matter, with a margin below the horizon
    d_alt = np.abs(ours[:, 0] - ref_alt)[up]
    d_az = np.abs((ours[:, 1] - ref["azimuth"].to_numpy() + 180) % 360 - 180)
    d_az = (d_az * np.cos(np.radians(ref_alt)))[up]   # as an angle on the sky
    print("%-22s %6d hours: max |d altitude| %.4f deg, max |d azimuth| cos(alt) %.4f deg"
          % (name, up.sum(), d_alt.max(), d_az.max()))
    assert d_alt.max() < 0.01 and d_az.max() < 0.01
