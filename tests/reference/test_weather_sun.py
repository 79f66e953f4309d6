"""The sun of every hour of a weather file, against NREL SPA (pvlib) at the
times DESIGN.md 6.1 pins: the middle of the hour each record ends with
(stamp - 0.5 h), local standard time of the file's zone, the record's own
year.  A slip of the convention (the hour's end instead of its middle, the
zone's sign, hour 24) moves the sun by degrees and fails this."""
import os

import numpy as np
import pandas as pd
import pvlib

from pvacc.core import engine

EPW = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "chicago.epw")


def test_every_hour_of_the_weather_file_has_spa_s_sun_at_mid_hour():
    with engine.Context() as ctx, engine.Weather(ctx, EPW) as w:
        info, hours = w.info, w.hours()
        alt, az = w.sun()
    zone = "Etc/GMT%+d" % -int(info["time_zone"])          # POSIX signs: UTC-6 is Etc/GMT+6
    stamps = pd.to_datetime(dict(year=hours["year"], month=hours["month"], day=hours["day"]))
    times = pd.DatetimeIndex(stamps + pd.to_timedelta(hours["hour"] - 0.5, unit="h")).tz_localize(zone)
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
