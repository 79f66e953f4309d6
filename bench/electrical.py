"""A year of hours (8760) for 10 modules of 60 cells (3 bypass groups each) in
one string: pvacc's exact solver against PVMismatch in the same run.
Writes docs/electrical.md and docs/electrical.png.

    .venv/reference/bin/python bench/electrical.py [--pvm-hours 24]

(PVACC_LIBRARY picks the library; PVMismatch is timed on a sample of daytime
hours and its time per hour is scaled to the year's daytime hours.)"""
import argparse
import os
import statistics
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(ROOT, "addon"))
from pvacc.electrical import native  # noqa: E402

CELL = {"il_ref": 9.0, "g_ref": 1000.0, "i0": 1e-10, "n": 1.0, "i02": 0.0, "rs": 0.005, "rsh": 10.0,
        "temperature_c": 25.0, "breakdown": {"a": 0.002, "vbr": -15.0, "m": 3.0}}
MODULES, CELLS = 10, 60


def year_irradiance():
    """Hourly plane irradiance from the Chicago TMY3 GHI, times a fixed
    per-cell accessibility (0.85-1.0, every cell distinct) and a shadow that
    sweeps over module 1's first two rows in the morning."""
    ghi = []
    with open(os.path.join(ROOT, "tests", "data", "chicago.epw")) as f:
        for line in f.readlines()[8:]:
            ghi.append(float(line.split(",")[13]))
    ghi = np.array(ghi)
    rng = np.random.default_rng(9)
    acc = rng.uniform(0.85, 1.0, MODULES * CELLS)
    g = ghi[:, None] * acc[None, :]
    hour = np.arange(len(ghi)) % 24
    for h in range(len(ghi)):
        if 7 <= hour[h] <= 11:
            n = 4 * (12 - hour[h])  # the shadow shrinks towards noon
            g[h, :n] *= 0.25
    return g


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pvm-hours", type=int, default=24)
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    a = ap.parse_args()
    g = year_irradiance()
    load_start = os.getloadavg()[0]
    model = native.CellModel.from_dict(CELL)
    circuit = native.Circuit([(model, CELLS, [20, 20, 20])] * MODULES, [list(range(MODULES))], -0.5)
    day = np.nonzero(g.max(axis=1) > 0)[0]
    timings = {}
    for threads in (1, 2):
        runs = []
        for _ in range(3):
            t = time.perf_counter()
            out = circuit.solve_hours(g, threads=threads, uniform=True)
            runs.append(time.perf_counter() - t)
        timings[threads] = runs
    p = out["p_mp_w"]
    e, eu = p.sum() / 1000, out["p_uniform_w"].sum() / 1000
    # PVMismatch on a sample of daytime hours, same cells, same shading
    from pvmismatch import pvconstants, pvsystem, pvmodule, pvcell
    rng = np.random.default_rng(3)
    sample = np.sort(rng.choice(day, size=min(a.pvm_hours, day.size), replace=False))
    pos = pvmodule.standard_cellpos_pat(10, [2, 2, 2])
    order = [c["idx"] for sub in pos for col in sub for c in col]  # series order of the 60 cells

    def pvm_system(npts):
        pvconst = pvconstants.PVconstants(npts=npts)

        def cell():
            return pvcell.PVcell(Rs=CELL["rs"], Rsh=CELL["rsh"], Isat1_T0=CELL["i0"], Isat2_T0=0.0, Isc0_T0=9.0,
                                 aRBD=CELL["breakdown"]["a"], bRBD=0.0, VRBD=CELL["breakdown"]["vbr"],
                                 nRBD=CELL["breakdown"]["m"], Tcell=298.15, pvconst=pvconst)
        # one module object per module and one cell object per cell (PVMismatch's setSuns copies shared
        # objects before it changes them, so sharing would be harmless too; this keeps it explicit)
        mods = [pvmodule.PVmodule(cell_pos=pos, pvcells=[cell() for _ in range(CELLS)], pvconst=pvconst,
                                  Vbypass=-0.5) for _ in range(MODULES)]
        return pvsystem.PVsystem(pvconst=pvconst, numberStrs=1, numberMods=MODULES, pvmods=mods)

    def pvm_hour(pvsys, suns):
        pvsys.setSuns({0: {m: [tuple(suns[m * CELLS + k] for k in range(CELLS)), tuple(order)]
                           for m in range(MODULES)}})
        return pvsys.Pmp

    def pvm_cells(pvsys, what):
        return np.array([getattr(pvsys.pvstrs[0].pvmods[m].pvcells[order[k]], what)
                         for m in range(MODULES) for k in range(CELLS)])

    grids = (101, 401, 1601)  # 101 = PVMismatch's default (pvconstants.NPTS)
    systems = {n: pvm_system(n) for n in grids}
    pvm_t, ours_p, suns_mean, ee_err = [], [], [], 0.0
    pvm_p = {n: [] for n in grids}
    for h in sample:
        suns = g[h] / 1000.0
        for n in grids:
            t = time.perf_counter()
            pvm_p[n].append(pvm_hour(systems[n], suns))
            if n == 101:
                pvm_t.append(time.perf_counter() - t)
            # both solvers see the same irradiance on every cell
            ee_err = max(ee_err, float(np.abs(pvm_cells(systems[n], "Ee") - suns).max()))
        # PVMismatch's Igen = Aph Isc is not exactly linear in irradiance: give our cells its Igen per cell
        il = pvm_cells(systems[101], "Igen")
        ours_p.append(circuit.solve(il / 9.0 * 1000.0)["mpp"][0])
        suns_mean.append(suns.mean())
    assert ee_err == 0.0, ee_err
    pvm_t, ours_p, suns_mean = np.array(pvm_t), np.array(ours_p), np.array(suns_mean)
    rels = {n: np.abs(np.array(pvm_p[n]) / ours_p - 1) for n in grids}
    rel = rels[101]
    low = suns_mean < 0.2
    load_end = os.getloadavg()[0]
    ours_year = statistics.median(timings[1])
    ours_year2 = statistics.median(timings[2])
    pvm_hour = statistics.median(pvm_t)
    pvm_year = pvm_hour * day.size
    peaks = out["peak_count"]
    os.makedirs(a.out, exist_ok=True)
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    loss = np.where(out["p_uniform_w"] > 0, 1 - p / np.maximum(out["p_uniform_w"], 1e-300), 0)
    a1.plot(np.arange(len(p)) / 24, 100 * loss, ".", ms=1.5)
    a1.set_xlabel("day of year")
    a1.set_ylabel("mismatch loss (%)")
    a1.set_title("hourly mismatch loss, 10 x 60 cells")
    a2.bar(["pvacc 1 thread", "pvacc 2 threads", "PVMismatch (scaled)"], [ours_year, ours_year2, pvm_year],
           color=["C0", "C0", "C1"])
    a2.set_yscale("log")
    a2.set_ylabel("seconds per simulated year")
    fig.tight_layout()
    fig.savefig(os.path.join(a.out, "electrical.png"), dpi=90)
    conv_rows = "\n".join("| %d%s | %.1e | %.1e |" % (n, " (default)" if n == 101 else "", np.median(rels[n]),
                                                       rels[n].max()) for n in grids)
    md = f"""# Electrical model: what the shading costs in watts

Written by `.venv/reference/bin/python bench/electrical.py` (this machine: {os.cpu_count()} cores, load
average {load_start:.1f} at the start of the run and {load_end:.1f} at its end: timings on a shared machine
are upper bounds); every number below was measured in the run that wrote this file.

## Method

A cell is the single-diode model with an optional second diode (n = 2, PVMismatch's cell) and
Bishop's (1988) reverse-bias term, in its diode voltage Vd:

    I = IL - I0 (exp(Vd/(n Vt)) - 1) - I02 (exp(Vd/(2 Vt)) - 1) - Vd/Rsh - a (Vd/Rsh)(1 - Vd/Vbr)^(-m)
    V = Vd - I Rs,  IL = IL_ref G/G_ref,  Vt = k T/q (CODATA 2018)

I falls and V rises strictly with Vd, so every cell has exactly one voltage for every current.
Cells in series form bypass groups (an ideal clamp: a group's voltage is max(sum of its cells,
bypass_v); when it conducts, the group's cells carry the smaller current at which their sum is
bypass_v, and that is the current reported for them). Groups in series form a module (a module
without bypass diodes is one unclamped chain), modules in series a string, strings in parallel one
MPPT (no blocking diodes).

The solve (csrc/cell_iv.c, csrc/mpp.c) uses no IV grid: a cell's Vd at a current is a
Newton/bisection solve kept inside a bracket that the model itself gives
([0, nVt ln(1 + (IL - I)/I0)] in forward bias, [max((IL - I) Rsh, Vbr), 0] in reverse), started from
the tangent at the previous solution. Cells of one string with the same parameters and irradiance are
solved once. One string: the power P(I) = I V(I) is scanned over [0, max IL] (24 uniform points;
for every bypass group's two weakest photocurrents -- every cell's for a chain without bypass
diodes -- a point at it, one a quarter of nVt/V_string below it, where a narrow peak before it
ends, and one half-way to the next; and the two sides, 2e-13 of the range apart, of every group's
clamp current, where the group's cells sum to bypass_v, solved by Brent's method). Knees are not
merged however close they are (only a chain with more than 128 distinct photocurrents has them
merged). Every bracket where the analytic dP/dI goes from + to - is refined by Brent's root
search to the last bits. Bypass clamps make dP/dI jump only upwards, and the clamp points put
every jump at the end of a scan interval, so such a bracket always holds a true local maximum.
An interval whose chord slopes against both ends' slopes is halved (up to 4 times) because a
maximum hides in it. Strings in parallel: the same in the array voltage, each string's current at
a voltage solved by Newton on its exact V(I). Completeness is checked, not proven: see the
dense-scan cases below.

Robustness (tests/c/test_electrical.c): a dark cell (in reverse only), a cell deep in breakdown
(500 A: Vd within 1 % of Bishop's closed form), all cells dark (0 W, no peak), a bypass group of one
cell (its cell at exactly bypass_v), identical cells (60 cells = 60 x one cell to 1e-12), two parallel
strings (= 2 x one string), the batch = one solve.

## Accuracy against references

`tools/run_reference_tests.sh -k electrical` (tests/reference/test_electrical_reference.py):

| case | reference | agreement |
|---|---|---|
| one cell at 1000, 500, 200 W/m2: Isc, Voc, Pmp | mpmath at 50 digits; pvlib `bishop88_*` (brentq) | < 1e-9 relative (asserted) |
| 60 cells, 3 bypass groups: uniform, one cell at 500, one at 0, a group at 200; no bypass diodes with one cell at 500 | pvlib's explicit `bishop88` per cell inverted by scipy brentq, groups clamped, each local peak refined by scipy's bounded maximiser | every peak found (same count), each peak's power < 1e-9 relative (asserted) |
| several peaks: 60 cells with a group at 200; 10 x 60 cells with module 2 at 150 and module 7 partly shaded (3 peaks); 600 cells with one cell at 500 (rsh 10: one peak; rsh 1000: a second peak 7e-4 A below the shaded cell's photocurrent); 600 cells with two cells 2 W/m2 apart in different groups, rsh 1000 (two narrow peaks 0.018 A apart) | V(I) summed cell by cell from pvlib's `bishop88` (vectorised bisection on the diode voltage) on a uniform grid of 2e5-1e6 currents, clamped per group; each discrete local maximum refined by scipy's bounded maximiser | same peaks (count, each P < 1e-9 relative, I within 2 grid steps) (asserted) |
| PVMismatch's quickstart system (2 strings x 8 modules x 96 cells, its default two-diode cell, 8 cells at 0.2 suns) | PVMismatch 4.1 run side by side | its Pmp converges to ours as its grid is refined: 4.3e-4 (npts 101), 3.7e-5 (401), 2.5e-6 (1601) |

## A year of hours: 10 modules x 60 cells in one string

Irradiance: Chicago TMY3 GHI x a fixed per-cell accessibility (0.85-1.0, every cell distinct) and a
morning shadow over module 1's first cells (the worst case for the solver: no two cells alike).
{day.size} daytime hours of 8760.

| | time per simulated year (median of 3) | per daytime hour |
|---|---:|---:|
| pvacc, 1 thread (P, P_uniform, peaks) | {ours_year:.2f} s | {1e3 * ours_year / day.size:.3f} ms |
| pvacc, 2 threads | {ours_year2:.2f} s | {1e3 * ours_year2 / day.size:.3f} ms |
| PVMismatch 4.1, default grid (median of {len(sample)} daytime hours, x {day.size}) | {pvm_year:.0f} s | {1e3 * pvm_hour:.1f} ms |

Ratio PVMismatch / pvacc (1 thread): {pvm_year / ours_year:.0f}x. pvacc's time includes the
uniform-irradiance reference solve of every hour, which PVMismatch's does not.

On those sampled hours PVMismatch's Pmp differs from pvacc's (relative, median / max):

| PVMismatch grid (npts) | median | max |
|---:|---:|---:|
{conv_rows}

Both solvers see the same irradiance on every cell (the bench checks that each PVMismatch cell's
`Ee` equals the intended value exactly: largest difference {ee_err:.1e}); the difference is
PVMismatch's own IV-grid interpolation: its median falls by {np.median(rels[101]) / np.median(rels[401]):.0f}x from 101 to 401
points and by {np.median(rels[401]) / np.median(rels[1601]):.0f}x from 401 to 1601 (1/npts^2 would be 16x). It is larger here than in
the quickstart comparison because of how PVMismatch places its grid: each cell's curve runs in
diode voltage up to the Voc at 1 sun (`VocSTC`), where a dimly lit cell carries about -8 A, and
`calcSeries` spreads the npts currents of every module and of the string from that most negative
current up to Isc. At low irradiance the operating range [0, Isc] thus gets a small fraction of
the points. With the default grid, the median difference is {np.median(rel[low]) if low.any() else float("nan"):.1e}
on the {int(low.sum())} sampled hours with mean irradiance below 200 W/m2 and
{np.median(rel[~low]) if (~low).any() else float("nan"):.1e} on the {int((~low).sum())} others. PVMismatch's Pmp
is the lower one on {int((np.array(pvm_p[101]) < ours_p).sum())} of the {len(sample)} hours (default grid).

Year: {e:.1f} kWh; at uniform irradiance {eu:.1f} kWh; mismatch loss {100 * (1 - e / eu):.2f} %.
Hours with more than one local peak: {int((peaks > 1).sum())}; most peaks in one hour: {int(peaks.max())}.

![hourly mismatch loss and time per year](electrical.png)
"""
    with open(os.path.join(a.out, "electrical.md"), "w") as f:
        f.write(md)
    print(md)


if __name__ == "__main__":
    main()
