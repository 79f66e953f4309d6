"""The sun of every hour of a weather file, against NREL SPA (pvlib) at the
times DESIGN.md 6.1 pins: the middle of the hour each record ends with
(stamp - 0.5 h), local standard time of the file's zone, the record's own
year.  A slip of the convention (the hour's end instead of its middle, the
zone's sign, hour 24) moves the sun by degrees and fails this."""
import os

import numpy as np
import pandas as pd
import pvlib
import pytest

from pvacc.core import engine

EPW = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "chicago.epw")


# The file's own LOCATION, and the same records relocated east of UTC and
# south of the equator (the zone's sign and the southern sun's path: the
# conventions, not the climate, are what this checks).
LOCATIONS = {"Chicago (UTC-6)": None,
             "Sydney (UTC+10)": "LOCATION,Sydney,NSW,AUS,TMY3,947680,-33.87,151.21,10.0,40.0\n",
             "Kolkata (UTC+5.5)": "LOCATION,Kolkata,WB,IND,TMY3,428090,22.57,88.36,5.5,9.0\n"}


def _relocated(tmp_path, location):
    if location is None:
        return EPW
    lines = open(EPW).read().splitlines(True)
    lines[0] = location
    path = tmp_path / "relocated.epw"
    path.write_text("".join(lines))
    return str(path)


@pytest.mark.parametrize("site", sorted(LOCATIONS))
def test_every_hour_of_the_weather_file_has_spa_s_sun_at_mid_hour(tmp_path, site):
    with engine.Context() as ctx, engine.Weather(ctx, _relocated(tmp_path, LOCATIONS[site])) as w:
        info, hours = w.info, w.hours()
        alt, az = w.sun()
    stamps = pd.to_datetime(dict(year=hours["year"], month=hours["month"], day=hours["day"]))
    local = stamps + pd.to_timedelta(hours["hour"] - 0.5, unit="h")       # mid-hour, standard time
    times = pd.DatetimeIndex(local - pd.to_timedelta(info["time_zone"], unit="h")).tz_localize("UTC")
    ref = pvlib.solarposition.spa_python(times, info["latitude"], info["longitude"], altitude=0,
                                         delta_t=67.0)
    ref_alt = 90.0 - ref["zenith"].to_numpy()
    up = ref_alt > -1.0
    d_alt = np.abs(alt - ref_alt)[up]
    d_az = (np.abs((az - ref["azimuth"].to_numpy() + 180) % 360 - 180) * np.cos(np.radians(ref_alt)))[up]
    print("%s: %d hours, %d with the sun up: max |d altitude| %.4f deg, max |d azimuth| cos %.4f deg"
          % (info["location"], len(alt), (ref_alt > 0).sum(), d_alt.max(), d_az.max()))
    assert len(alt) == 8760 and (ref_alt > 0).sum() > 4000
    assert d_alt.max() < 0.01 and d_az.max() < 0.01
