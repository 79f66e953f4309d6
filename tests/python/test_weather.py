"""The weather file through the add-on's bindings (no Blender, no pvlib):
what it reads, the mid-hour sun's basic facts, and a broken file's message."""
import os

import numpy as np
import pytest

from pvacc.core import engine

EPW = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data", "chicago.epw")


def test_the_tmy3_file_and_its_mid_hour_sun():
    with engine.Context() as ctx, engine.Weather(ctx, EPW) as w:
        info, h = w.info, w.hours()
        alt, az = w.sun()
    assert info["hours"] == 8760 and info["time_zone"] == -6
    # records whose whole hour is night carry no irradiation (at mid-hour the sun
    # sinks at most 11 deg an hour at 42 N: below -8 deg it was down all hour);
    # twilight hours around it may (the hour starts or ends with the sun up)
    assert np.all(h["ghi"][alt < -8] == 0) and 0.45 < (alt > 0).mean() < 0.55
    # at mid-hour of the hour ending at local noon (11:30 local) on the June
    # solstice, the sun is high in the south-east
    k = np.flatnonzero((h["month"] == 6) & (h["day"] == 21) & (h["hour"] == 12))[0]
    assert 65 < alt[k] < 72 and 150 < az[k] < 180
    # the hour ending at 24:00 is 23:30 of the same day: deep night in Chicago
    assert alt[np.flatnonzero(h["hour"] == 24)].max() < -20


def test_a_broken_file_is_refused_naming_the_line(tmp_path):
    lines = open(EPW).read().splitlines(True)
    lines[60] = ",".join(lines[60].split(",")[:20]) + "\n"   # a record cut short
    bad = tmp_path / "bad.epw"
    bad.write_text("".join(lines))
    with engine.Context() as ctx:
        with pytest.raises(engine.PvaccError, match=r"bad\.epw, line 61: 20 fields, an EPW record has 35"):
            engine.Weather(ctx, str(bad))
