"""The weather period's arithmetic without Blender: periods, the hourly split
of cell tallies, monthly sums, time stamps, and a weather sky's totals."""
import io
import os

import numpy as np
import pytest

from pvacc.core import charts, engine, irradiation

HERE = os.path.dirname(os.path.abspath(__file__))
EPW = os.path.join(os.path.dirname(HERE), "data", "chicago.epw")


def test_periods():
    assert irradiation.parse_period("annual") == ("annual", None)
    assert irradiation.parse_period(" Month:7 ") == ("month", 7)
    for bad in ("month:0", "month:13", "month:x", "year", ""):
        with pytest.raises(ValueError, match="period"):
            irradiation.parse_period(bad)
    months = np.repeat(np.arange(1, 13), 10)
    assert irradiation.period_records(months, "annual") == (0, 120)
    assert irradiation.period_records(months, "month:3") == (20, 10)
    with pytest.raises(ValueError, match="not contiguous"):
        irradiation.period_records(np.array([1, 2, 1]), "month:1")
    with pytest.raises(ValueError, match="no records in Feb"):
        irradiation.period_records(np.array([1, 1, 3]), "month:2")


def test_timestamps_end_of_hour_with_offset():
    stamps = irradiation.timestamps([1999, 1999, 2001], [12, 6, 2], [31, 30, 28], [24, 1, 24], -6)
    assert stamps == ["2000-01-01T00:00-06:00", "1999-06-30T01:00-06:00", "2001-03-01T00:00-06:00"]
    assert irradiation.timestamps([2001], [1], [1], [5], 5.5) == ["2001-01-01T05:00+05:30"]


def test_timestamps_agree_with_the_calendar_over_leap_years_and_offsets():
    """The numpy calendar against datetime's, record by record: every hour of
    a leap year and a common one, hour 24 at each month's and year's end."""
    import datetime
    days = [datetime.date(2000, 1, 1) + datetime.timedelta(days=k) for k in range(366 + 365)]
    year = [d.year for d in days for _ in range(24)]
    month = [d.month for d in days for _ in range(24)]
    day = [d.day for d in days for _ in range(24)]
    hour = [h for _ in days for h in range(1, 25)]
    for tz in (-6, 0, 5.5, 5.75, -3.5, 12):
        offset = datetime.timezone(datetime.timedelta(hours=tz))
        expected = [(datetime.datetime(y, m, d, tzinfo=offset) + datetime.timedelta(hours=h)).isoformat(
            timespec="minutes") for y, m, d, h in zip(year, month, day, hour)]
        assert irradiation.timestamps(year, month, day, hour, tz) == expected


def test_hourly_split_sums_to_the_tallies():
    rng = np.random.default_rng(3)
    cells, patches, hours, suns = 3, 5, 7, 4
    shares = rng.random((patches + 1, hours))
    shares /= shares.sum(axis=1, keepdims=True)
    tallies = rng.random((cells, patches + 1 + suns))
    sun_hours = np.array([1, 1, 4, 6])
    hourly = irradiation.hourly_irradiance(tallies, shares, sun_hours, 1000.0)
    assert hourly.shape == (cells, hours)
    assert np.allclose(hourly.sum(axis=1), tallies.sum(axis=1) * 1000)
    # hour 1 has two suns, hour 0 none
    assert np.allclose(hourly[:, 1] - (tallies[:, :patches + 1] @ shares[:, 1]) * 1000,
                       (tallies[:, patches + 1] + tallies[:, patches + 2]) * 1000)
    own = rng.random((cells, suns))
    h2 = irradiation.hourly_irradiance(tallies, shares, sun_hours, 1000.0, own)
    assert np.allclose(h2.sum(axis=1), (tallies[:, :patches + 1].sum(axis=1) + own.sum(axis=1)) * 1000)
    with pytest.raises(ValueError, match="suns"):
        irradiation.hourly_irradiance(tallies, shares, sun_hours[:3], 1.0)
    m = irradiation.monthly_kwh(hourly, np.array([1, 1, 2, 2, 2, 12, 12]))
    assert m.shape == (cells, 12) and np.allclose(m.sum(axis=1), hourly.sum(axis=1) / 1000)
    assert np.all(m[:, 2:11] == 0)
    out = io.StringIO()
    irradiation.hourly_csv(out, ["a", "b", "c", "d", "e", "f", "g"], ["O:1", "O:2", "P:1"], hourly)
    lines = out.getvalue().splitlines()
    assert lines[0] == "timestamp,O:1,O:2,P:1" and len(lines) == 8


def test_cell_open_is_the_area_mean():
    o = irradiation.cell_open([1.0, 0.5, 2.0], [1.0, 3.0, 2.0], [0, 0, 1], 3)
    assert np.allclose(o, [(1 + 1.5) / 4, 2.0, 0.0])


def test_weather_sky_totals_and_perez_parameters():
    ctx = engine.Context()
    w = engine.Weather(ctx, EPW)
    hours = w.hours()
    first, count = irradiation.period_records(hours["month"], "month:1")
    sky = engine.WeatherSky(ctx, w, first, count, albedo=0.0)
    info = sky.info
    assert info["hour_count"] == count == 744
    assert info["diffuse_horizontal_wh_m2"] == pytest.approx(hours["dhi"][first:first + count].sum(), rel=1e-9)
    shares = sky.patch_shares()
    assert shares.shape == (146, 744)
    lit = shares.sum(axis=1) > 0
    assert np.allclose(shares.sum(axis=1)[lit], 1, atol=1e-4)
    sun_hours = sky.sun_hours()
    assert len(sun_hours) == info["sun_count"] and np.all(np.diff(sun_hours.astype(int)) > 0)
    assert np.all(hours["dni"][first + sun_hours] > 0)
    p = engine.perez_parameters(30, 100, 0, 15)
    assert p["bin"] == 1 and p["epsilon"] == 1
    assert engine.sky_patch((0, 0, 1)) == 144 and engine.sky_patch((0, 1, -1)) == -1
    with pytest.raises(ValueError):
        engine.perez_parameters(-1, 100, 0, 15)


def test_monthly_chart_draws_bars_to_scale():
    img = charts.monthly_chart([10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 50, 0])
    assert img.shape == (240, 480, 4) and img.dtype == np.float32
    bar = np.all(np.isclose(img[..., :3], charts.SHADED), axis=-1)
    heights = [bar[:, int(64 + (m + 0.5) * (480 - 10 - 64) / 12)].sum() for m in range(12)]
    assert heights[11] == 0 and heights[9] == max(heights)
    assert heights[4] == pytest.approx(heights[9] / 2, abs=1)


def test_hourly_series_of_a_tilted_plane_hour_by_hour():
    """June, a plane tilted 30 degrees to the south-west: each hour of the bake's
    series (cell tallies + sun pass) against that hour's own Perez sky and sun
    integrated over the plane's hemisphere (the same model, deterministically)."""
    ctx = engine.Context()
    w = engine.Weather(ctx, EPW)
    hours = w.hours()
    alt, az = w.sun()
    first, count = irradiation.period_records(hours["month"], "month:6")
    sky = engine.WeatherSky(ctx, w, first, count, albedo=0.2)
    scene = engine.Scene(ctx)
    scene.commit()
    b, a = np.radians(30), np.radians(225)
    n = np.array([np.sin(b) * np.sin(a), np.sin(b) * np.cos(a), np.cos(b)])
    job = engine.Job(ctx, scene, sky, np.zeros((1, 3)), n[None], settings=engine.Settings(samples=2048, seed=4))
    job.enable_cell_tallies()
    job.run()
    suns, _ = job.cell_suns(8)
    href = sky.info["reference_wh_m2"]
    series = irradiation.hourly_irradiance(job.cell_tallies(), sky.patch_shares(), sky.sun_hours(), href, suns)[0]
    exact = np.zeros(count)
    for k in range(count):
        i = first + k
        exact[k] = 0.2 * hours["ghi"][i] * 0.5 * (1 - n[2])
        try:
            s = engine.PerezSky(ctx, alt[i], az[i], hours["dhi"][i], hours["dni"][i], 152 + hours["day"][i])
        except engine.PvaccError:
            continue
        exact[k] += s.open_accessibility(n) * s.reference_irradiance()
        s.close()
    dev = series - exact
    rms = np.sqrt(np.mean(dev ** 2))
    print("June, 30 deg SW: hourly RMS deviation %.2f W/m2, worst %.1f W/m2 (mean %.1f W/m2)"
          % (rms, np.abs(dev).max(), exact.mean()))
    assert rms < 2.0
    assert np.all(np.abs(dev) <= 0.03 * exact + 5.0)
    assert series.sum() == pytest.approx(exact.sum(), rel=0.01)


@pytest.mark.parametrize("period", ["month:6", "month:12"])
def test_another_climate_southern_hemisphere(tmp_path, period):
    """The file's hours under Sydney's sky (33.95 S, UTC+10): suns in the north,
    winter in June, many hours whose DNI falls after sunset; in December, hours
    whose Perez sky is bright only in a band a few degrees above the horizon.  Unobstructed
    planes from one bake against the same model hour by hour."""
    lines = open(EPW).read().splitlines()
    assert lines[0].startswith("LOCATION")
    f = lines[0].split(",")
    f[1], f[6], f[7], f[8], f[9] = "Sydney (test)", "-33.95", "151.18", "10.0", "6.0"
    path = tmp_path / "sydney.epw"
    path.write_text("\n".join([",".join(f)] + lines[1:]) + "\n")
    ctx = engine.Context()
    w = engine.Weather(ctx, str(path))
    hours = w.hours()
    alt, az = w.sun()
    first, count = irradiation.period_records(hours["month"], period)
    sky = engine.WeatherSky(ctx, w, first, count, albedo=0.2)
    scene = engine.Scene(ctx)
    scene.commit()
    tilt, facing = np.radians([0, 30, 90, 90]), np.radians([0, 0, 0, 180])   # horizontal, N 30, N wall, S wall
    n = np.stack([np.sin(tilt) * np.sin(facing), np.sin(tilt) * np.cos(facing), np.cos(tilt)], axis=1)
    job = engine.Job(ctx, scene, sky, np.arange(4)[:, None] * np.array([[10.0, 0, 0]]), n,
                     cells=np.arange(4, dtype=np.uint32), cell_count=4,
                     settings=engine.Settings(samples=2048, seed=9))
    job.run()
    pts = job.point_results()
    href = sky.info["reference_wh_m2"]
    day0 = 335 if period == "month:12" else 152
    exact = np.zeros(4)
    for k in range(count):
        i = first + k
        exact += 0.2 * hours["ghi"][i] * 0.5 * (1 - n[:, 2])
        try:
            s = engine.PerezSky(ctx, alt[i], az[i], hours["dhi"][i], hours["dni"][i], day0 + hours["day"][i] - 1)
        except engine.PvaccError:
            continue
        e = s.reference_irradiance()
        exact += np.array([s.open_accessibility(v) * e for v in n])
        s.close()
    h, err = pts["acc"] * href, pts["acc_stderr"] * href
    print(period, "Sydney:", np.round(h / 1000, 2), "+-", np.round(err / 1000, 2), "exact", np.round(exact / 1000, 2))
    assert np.all(np.abs(h - exact) <= 3 * err + 0.001 * exact)
    # the sun is in the north: the north wall gets more than the south wall in June (winter)
    if period == "month:6":
        assert h[2] > 2 * h[3]
