"""Irradiation over a weather period (pure numpy, no bpy): the period's hours,
each cell's hourly and monthly irradiation from the job's cell tallies, and
the hourly series' time stamps.

A weather sky (pvacc_sky_create_weather) is one cumulative sky, so a single
bake gives each texel's Acc = H / H_ref over the period.  The cell tallies
split each cell mean by where its light came from: a sky patch, the ground
or one hour's sun.  Hour h of cell c then receives
    sum_p tally[c, p] * share[p, h] + tally[c, ground] * share[ground, h]
    + the tallies of the suns of hour h,
times H_ref: the suns are exact per hour, the diffuse sky is split by each
patch's hourly share of its radiance (Tregenza's 145 patches), and the sum
over the hours is the cell's period total exactly.
"""
import datetime

import numpy as np

MONTHS = ("Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec")


def parse_period(text):
    """'annual' -> ('annual', None); 'month:N' (N = 1..12) -> ('month', N).
    Raises ValueError naming the value."""
    t = str(text).strip().lower()
    if t == "annual":
        return "annual", None
    if t.startswith("month:"):
        try:
            n = int(t[6:])
        except ValueError:
            n = 0
        if 1 <= n <= 12:
            return "month", n
    raise ValueError("period %r: expected annual or month:N (N = 1..12)" % (text,))


def period_records(months, period):
    """(first, count) of the weather file's records in the period; a month's
    records must be one contiguous run (as in every EPW file)."""
    kind, n = parse_period(period)
    months = np.asarray(months)
    if kind == "annual":
        return 0, len(months)
    idx = np.flatnonzero(months == n)
    if not len(idx):
        raise ValueError("period month:%d: the weather file has no records in %s" % (n, MONTHS[n - 1]))
    if idx[-1] - idx[0] + 1 != len(idx):
        raise ValueError("period month:%d: the weather file's %s records are not contiguous"
                         % (n, MONTHS[n - 1]))
    return int(idx[0]), len(idx)


def hourly_irradiance(tallies, shares, sun_hours, reference_wh_m2, cell_suns=None):
    """(cells, hours) mean irradiance of each cell in each hour of the period,
    W/m2 (= Wh/m2 over the one-hour record).  tallies: (cells, bins) from
    Job.cell_tallies(); shares: (patches + 1, hours) from WeatherSky.patch_shares();
    sun_hours: the hour of each sun; cell_suns: (cells, suns) from
    Job.cell_suns() to use instead of the tallies' sun bins (which the bake
    spreads over all suns: exact in sum, noisy hour by hour)."""
    tallies = np.asarray(tallies, dtype=np.float64)
    shares = np.asarray(shares, dtype=np.float64)
    diffuse_bins = shares.shape[0]                 # patches and the ground
    out = tallies[:, :diffuse_bins] @ shares
    sun = tallies[:, diffuse_bins:] if cell_suns is None else np.asarray(cell_suns, dtype=np.float64)
    if sun.shape[1] != len(sun_hours):
        raise ValueError("%d sun values per cell for %d suns" % (sun.shape[1], len(sun_hours)))
    np.add.at(out.T, np.asarray(sun_hours, dtype=np.intp), sun.T)
    return out * reference_wh_m2


def monthly_kwh(hourly_w_m2, months):
    """(cells, 12) kWh/m2: the hourly series summed by calendar month of the
    records (1 h each)."""
    hourly = np.asarray(hourly_w_m2, dtype=np.float64)
    months = np.asarray(months, dtype=np.intp)
    out = np.zeros((hourly.shape[0], 12))
    for m in range(1, 13):
        sel = months == m
        if sel.any():
            out[:, m - 1] = hourly[:, sel].sum(axis=1) / 1000.0
    return out


def cell_open(open_acc, weights, cells, cell_count):
    """Per cell, the area mean of E_open(n)/E_ref over its points."""
    w = np.asarray(weights, dtype=np.float64)
    c = np.asarray(cells, dtype=np.intp)
    total = np.bincount(c, weights=w, minlength=cell_count)
    open_sum = np.bincount(c, weights=w * np.asarray(open_acc, dtype=np.float64), minlength=cell_count)
    return np.divide(open_sum, total, out=np.zeros(cell_count), where=total > 0)


def timestamps(year, month, day, hour, time_zone_hours):
    """ISO 8601 local standard time of each record's end, with the file's UTC
    offset: hour 24 of a day is 00:00 of the next.  numpy's datetime64 does
    the calendar (a loop over datetime objects cost 0.09 s a year, a third of
    a small annual bake)."""
    offset = datetime.timezone(datetime.timedelta(hours=float(time_zone_hours)))
    suffix = datetime.datetime(2000, 1, 1, tzinfo=offset).isoformat(timespec="minutes")[len("2000-01-01T00:00"):]
    y = np.asarray(year, dtype=np.int64) - 1970
    months = y.astype("datetime64[Y]").astype("datetime64[M]") + (np.asarray(month, dtype=np.int64) - 1)
    days = months.astype("datetime64[D]") + (np.asarray(day, dtype=np.int64) - 1)
    ends = days.astype("datetime64[m]") + np.asarray(hour, dtype=np.int64) * 60
    return [stamp + suffix for stamp in np.datetime_as_string(ends, unit="m").tolist()]


def hourly_csv(path_or_file, stamps, names, hourly_w_m2):
    """timestamp,<object>:<cell>,... then one row per hour (W/m2)."""
    lines = ["timestamp," + ",".join(names)]
    hourly = np.asarray(hourly_w_m2)
    for k, stamp in enumerate(stamps):
        lines.append(stamp + "," + ",".join("%.4f" % v for v in hourly[:, k]))
    text = "\n".join(lines) + "\n"
    if hasattr(path_or_file, "write"):
        path_or_file.write(text)
    else:
        with open(path_or_file, "w") as f:
            f.write(text)
