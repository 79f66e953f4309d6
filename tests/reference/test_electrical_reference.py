"""The electrical solver (include/pvacc_electrical.h) against independent
computations: a 50-digit mpmath solve and pvlib's bishop88 functions for one
cell, a module built cell by cell from pvlib's bishop88_v_from_i with scipy's
bounded maximiser, and PVMismatch's own quickstart system run side by side as
its IV grid is refined.  No number here comes from pvacc's own output."""
import mpmath as mp
import numpy as np
import pytest
from pvlib import singlediode as sd
from scipy.optimize import minimize_scalar

from pvacc.electrical import native

mp.mp.dps = 50
CELL = {"il_ref": 9.0, "g_ref": 1000.0, "i0": 1e-10, "n": 1.0, "i02": 0.0, "rs": 0.005, "rsh": 10.0,
        "temperature_c": 25.0, "breakdown": {"a": 0.002, "vbr": -15.0, "m": 3.0}}
VT = native.BOLTZMANN * 298.15 / native.ELEMENTARY_CHARGE


def _pvlib_args(il, cell=CELL):
    return dict(photocurrent=il, saturation_current=cell["i0"], resistance_series=cell["rs"],
                resistance_shunt=cell["rsh"], nNsVth=cell["n"] * VT, breakdown_factor=cell["breakdown"]["a"],
                breakdown_voltage=cell["breakdown"]["vbr"], breakdown_exp=cell["breakdown"]["m"])


def _mp_cell(il):
    """Isc, Voc, Pmp of the issue's equation at 50 digits (mpmath.findroot)."""
    i0, n, rs, rsh = mp.mpf("1e-10"), mp.mpf(1), mp.mpf("0.005"), mp.mpf(10)
    a, vbr, m = mp.mpf("0.002"), mp.mpf(-15), mp.mpf(3)
    vt = mp.mpf("1.380649e-23") * mp.mpf("298.15") / mp.mpf("1.602176634e-19")
    il = mp.mpf(il)

    def cur(vd):
        return il - i0 * (mp.exp(vd / (n * vt)) - 1) - vd / rsh - a * (vd / rsh) * (1 - vd / vbr) ** (-m)

    def volt(vd):
        return vd - cur(vd) * rs

    voc = mp.findroot(cur, mp.mpf("0.6"))
    vd_sc = mp.findroot(volt, il * rs)
    isc = cur(vd_sc)
    vd_mp = mp.findroot(lambda vd: mp.diff(lambda x: cur(x) * volt(x), vd), voc * mp.mpf("0.85"))
    return float(isc), float(voc), float(cur(vd_mp) * volt(vd_mp))


@pytest.mark.parametrize("g", [1000.0, 500.0, 200.0])
def test_one_cell_isc_voc_pmp_match_mpmath_and_pvlib_bishop88(g):
    model = native.CellModel.from_dict(CELL)
    c = native.Circuit([(model, 1, [])], [[0]], -0.5)
    mpp = c.solve([g])["mpp"]
    isc = c.current([g], [0.0])[0]
    voc = c.string_voltage([g], 0, [0.0])[0]
    il = CELL["il_ref"] * g / CELL["g_ref"]
    ref = _mp_cell(il)
    for what, ours, exact in (("Isc", isc, ref[0]), ("Voc", voc, ref[1]), ("Pmp", mpp[0], ref[2])):
        print("%4.0f W/m2 %s: pvacc %.15g  mpmath %.15g  rel %.1e" % (g, what, ours, exact, abs(ours / exact - 1)))
        assert abs(ours / exact - 1) < 1e-9, what
    args = _pvlib_args(il)
    assert abs(isc / sd.bishop88_i_from_v(0.0, **args, method="brentq") - 1) < 1e-9
    assert abs(voc / sd.bishop88_v_from_i(0.0, **args, method="brentq") - 1) < 1e-9
    assert abs(mpp[0] / sd.bishop88_mpp(**args, method="brentq")[2] - 1) < 1e-9
    # the cell's voltage at its MPP current is the MPP voltage (the inverse is consistent)
    assert abs(c.string_voltage([g], 0, [mpp[1]])[0] - mpp[2]) < 1e-12


# ------------------------------------------------------------ 60-cell module



def _cell_v_from_i(i, il, cell=CELL):
    """A cell's voltage at current i from pvlib's explicit bishop88 (diode
    voltage -> current, voltage), inverted by scipy's brentq over the diode
    voltage on (vbr, 1 V)."""
    from scipy.optimize import brentq
    args = _pvlib_args(il, cell)
    vbr = cell["breakdown"]["vbr"]

    def f(vd):
        return sd.bishop88(vd, **args)[0] - i

    vd = brentq(f, vbr * (1 - 1e-15), 1.0, xtol=1e-16, rtol=1e-15, maxiter=500)
    return sd.bishop88(vd, **args)[1]


def _vec_ref_module(g, groups, bypass_v=-0.5, npts=1500):
    """Local maxima (P, I) of a module built cell by cell from pvlib's
    bishop88, clamped per group, each refined by scipy's bounded maximiser."""
    il = CELL["il_ref"] * np.asarray(g, float) / CELL["g_ref"]
    bounds = np.cumsum([0] + list(groups)) if groups else np.array([0, len(il)])
    uniq, inv = np.unique(il, return_inverse=True)

    def volt(i):
        vu = np.array([_cell_v_from_i(i, x) for x in uniq])
        vc = vu[inv]
        total = 0.0
        for a, b in zip(bounds[:-1], bounds[1:]):
            s = vc[a:b].sum()
            total += max(s, bypass_v) if groups else s
        return total

    xs = np.linspace(0, il.max(), npts)
    ps = np.array([x * volt(x) for x in xs])
    peaks = []
    for k in range(1, npts - 1):
        if ps[k] > 0 and ps[k] >= ps[k - 1] and ps[k] >= ps[k + 1]:
            r = minimize_scalar(lambda x: -x * volt(x), bounds=(xs[k - 1], xs[k + 1]), method="bounded",
                                options={"xatol": 1e-13})
            peaks.append((-r.fun, r.x))
    return sorted(peaks, reverse=True)


def _g(case):
    g = np.full(60, 1000.0)
    if case == "one cell at 500":
        g[7] = 500
    elif case == "one cell at 0":
        g[30] = 0
    elif case == "a group at 200":
        g[20:40] = 200
    elif case == "no bypass, one cell at 500":
        g[7] = 500
    return g


CASES = ["uniform", "one cell at 500", "one cell at 0", "a group at 200", "no bypass, one cell at 500"]


@pytest.mark.parametrize("case", CASES)
def test_60_cell_module_matches_pvlib_cells_and_scipy(case):
    groups = [] if case.startswith("no bypass") else [20, 20, 20]
    g = _g(case)
    model = native.CellModel.from_dict(CELL)
    c = native.Circuit([(model, 60, groups)], [[0]], -0.5)
    r = c.solve(g)
    ref = _vec_ref_module(g, groups)
    print(case, "pvacc:", r["peaks"], "reference:", ref)
    assert ref, "the reference found no peak"
    # the global MPP to 1e-9 relative
    assert abs(r["mpp"][0] / ref[0][0] - 1) < 1e-9
    assert abs(r["mpp"][1] - ref[0][1]) < 1e-5 * ref[0][1]
    # every local peak of the reference is one of ours, and no more
    assert len(r["peaks"]) == len(ref)
    for (p, i), (po, io, vo) in zip(ref, r["peaks"]):
        assert abs(po / p - 1) < 1e-9
    # bypass: a group at 200 W/m2 is bypassed at the MPP (the other 40 cells carry ~9 A)
    if case == "a group at 200":
        assert list(r["group_bypassed"]) == [False, True, False]
        assert r["mpp"][1] > 8
    if case == "one cell at 0":
        # the dark cell's group is bypassed; its cells carry less than the string
        assert list(r["group_bypassed"]) == [False, True, False]
        assert r["cell_i"][30] < r["mpp"][1]


# ------------------------------------------------------------ PVMismatch

def _pvm_system(npts):
    from pvmismatch import pvconstants, pvsystem
    pvconst = pvconstants.PVconstants(npts=npts)
    pvsys = pvsystem.PVsystem(pvconst=pvconst, numberStrs=2, numberMods=8)
    # the quickstart's shading (PVMismatch docs/tutorials/quickstart.rst, "shade the last row of the 1st
    # module in the 1st string"): pvsys.setSuns({0: {0: [(0.2, ) * 8, (11, 12, 35, 36, 59, 60, 83, 84)]}})
    pvsys.setSuns({0: {0: [(0.2,) * 8, (11, 12, 35, 36, 59, 60, 83, 84)]}})
    return pvsys


def test_pvmismatch_quickstart_system_converges_to_pvacc_as_its_grid_is_refined():
    from pvmismatch.pvmismatch_lib import pvcell
    pvsys = _pvm_system(101)
    # it is the quickstart's system: the figures printed in its tutorial (an older PVMismatch, default grid)
    assert abs(pvsys.Pmp / 4739.0950426633335 - 1) < 1e-3
    assert abs(pvsys.Vmp / 402.2176762133148 - 1) < 1e-3
    shaded = [pvsys.pvmods[0][0].pvcells[k] for k in (11, 12, 35, 36, 59, 60, 83, 84)]
    assert all(abs(c.Ee - 0.2) < 1e-15 and abs(c.Isc - 1.26112) < 1e-5 for c in shaded)
    assert sum(abs(c.Ee - 1.0) < 1e-15 for c in pvsys.pvmods[0][0].pvcells) == 96 - 8
    cell0 = pvsys.pvstrs[0].pvmods[0].pvcells[0]
    # PVMismatch's two-diode cell, its photocurrent Igen = Aph * Isc expressed as irradiance on il_ref
    ref_cell = pvcell.PVcell()  # its defaults, at 1 sun
    il1 = ref_cell.Igen
    model = native.CellModel.from_dict({"il_ref": il1, "g_ref": 1000.0, "i0": ref_cell.Isat1, "n": 1.0,
                                        "i02": ref_cell.Isat2, "rs": ref_cell.Rs, "rsh": ref_cell.Rsh,
                                        "temperature_c": ref_cell.Tcell - 273.15,
                                        "breakdown": {"a": ref_cell.aRBD, "vbr": ref_cell.VRBD,
                                                      "m": ref_cell.nRBD}})
    assert ref_cell.bRBD == 0 and abs(cell0.Tcell - 298.15) < 1e-12
    sizes = [sum(len(col) for col in sub) for sub in pvsys.pvstrs[0].pvmods[0].cell_pos]
    assert sizes == [24, 48, 24]
    modules, g = [], []
    for s in range(2):
        for m in range(8):
            mod = pvsys.pvstrs[s].pvmods[m]
            modules.append((model, 96, [24, 48, 24]))
            # series order = cell_pos order (the groups are what matters)
            order = [c["idx"] for sub in mod.cell_pos for col in sub for c in col]
            g.extend(1000.0 * mod.pvcells[k].Igen / il1 for k in order)
    c = native.Circuit(modules, [list(range(8)), list(range(8, 16))], float(pvsys.pvstrs[0].pvmods[0].Vbypass))
    r = c.solve(np.array(g))
    ours = r["mpp"][0]
    errs = []
    for npts in (101, 401, 1601):
        p = _pvm_system(npts).Pmp
        errs.append(abs(p / ours - 1))
        print("PVMismatch npts=%d: Pmp %.6f W, pvacc %.6f W, rel diff %.2e" % (npts, p, ours, errs[-1]))
    # PVMismatch interpolates IV grids: its error shrinks as they are refined
    assert errs[0] > errs[1] > errs[2]
    assert errs[-1] < 1e-5
    assert r["peak_count"] >= 1


# ------------------------------------------------------------ several peaks, dense scan

def _cells_v_from_i_dense(currents, ils, cell=CELL):
    """Voltage of a cell at each current (rows: photocurrents ils, columns:
    currents), from pvlib's explicit bishop88 by a vectorised bisection on the
    diode voltage over (vbr, 1 V) -- I(Vd) falls strictly with Vd, so 80
    halvings bracket Vd to the last bits.  Independent of pvacc."""
    vbr = cell["breakdown"]["vbr"]
    ils = np.asarray(ils, float)[:, None]
    i = np.broadcast_to(np.asarray(currents, float)[None, :], (ils.shape[0], len(currents)))
    lo = np.full(i.shape, vbr * (1 - 1e-15))
    hi = np.full(i.shape, 1.0)
    args = _pvlib_args(ils, cell)
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        above = sd.bishop88(mid, **args)[0] > i  # current still above the target: Vd is too low
        lo = np.where(above, mid, lo)
        hi = np.where(above, hi, mid)
    return sd.bishop88(0.5 * (lo + hi), **args)[1]


def _dense_peaks(g, modules, bypass_v=-0.5, npts=200001, cell=CELL):
    """Every local maximum of P(I) = I V(I) of one string: modules is a list
    of bypass group sizes per module (of consecutive cells of g), V summed
    cell by cell from pvlib's bishop88 on a uniform current grid of npts
    points over [0, max IL], clamped per group; each discrete local maximum
    is then refined by scipy's bounded maximiser on exact cell voltages."""
    il = cell["il_ref"] * np.asarray(g, float) / cell["g_ref"]
    bounds = [0]
    for groups in modules:
        for n in groups:
            bounds.append(bounds[-1] + n)
    assert bounds[-1] == len(il)
    uniq, inv = np.unique(il, return_inverse=True)
    xs = np.linspace(0, il.max(), npts)

    def string_v(vu):  # vu: rows = unique cells, any number of columns
        vc = vu[inv]
        total = 0.0
        for a, b in zip(bounds[:-1], bounds[1:]):
            total = total + np.maximum(vc[a:b].sum(axis=0), bypass_v)
        return total

    ps = np.empty(npts)
    for k in range(0, npts, 20000):
        sl = slice(k, min(k + 20000, npts))
        ps[sl] = xs[sl] * string_v(_cells_v_from_i_dense(xs[sl], uniq, cell))

    def volt(x):
        return float(string_v(np.array([[_cell_v_from_i(x, u, cell)] for u in uniq]))[0])

    idx = np.nonzero((ps[1:-1] > 0) & (ps[1:-1] >= ps[:-2]) & (ps[1:-1] > ps[2:]))[0] + 1
    peaks = []
    for k in idx:
        r = minimize_scalar(lambda x: -x * volt(x), bounds=(xs[k - 1], xs[k + 1]), method="bounded",
                            options={"xatol": 1e-13})
        peaks.append((-r.fun, r.x))
    return sorted(peaks, reverse=True), xs[1] - xs[0]


HIGH_RSH = dict(CELL, rsh=1000.0)  # a cell with a high shunt resistance: a narrow peak before each knee


def _multi_case(case):
    if case == "60 cells, a group at 200":
        g = np.full(60, 1000.0)
        g[20:40] = 200
        return g, [[20, 20, 20]], 200001, CELL
    if case == "10 x 60 cells, 2 modules heavily shaded":
        g = np.full(600, 1000.0)
        g[120:180] = 150.0                 # module 2: all of it at 150
        g[420:440] = 300.0                 # module 7: one group at 300,
        g[440:460] = 600.0                 # one at 600, one in the sun
        g[445] = 80.0                      # and one cell of it deeper in the shade
        return g, [[20, 20, 20]] * 10, 400001, CELL
    if case == "600 cells, one cell shaded":
        # with rsh = 10 ohm the shaded cell's slope (at most rsh) never beats V/I: one peak only
        g = np.full(600, 1000.0)
        g[333] = 500.0
        return g, [[20, 20, 20]] * 10, 1000001, CELL
    if case == "600 cells, one cell shaded, rsh 1000":
        # a peak ~3e-4 A below the shaded cell's photocurrent, before its group is bypassed
        g = np.full(600, 1000.0)
        g[333] = 500.0
        return g, [[20, 20, 20]] * 10, 1000001, HIGH_RSH
    if case == "600 cells, two close knees, rsh 1000":
        # two cells 2 W/m2 apart in different groups: two narrow peaks 0.018 A apart
        g = np.full(600, 1000.0)
        g[333] = 500.0
        g[77] = 502.0
        return g, [[20, 20, 20]] * 10, 1000001, HIGH_RSH
    raise KeyError(case)


MULTI = ["60 cells, a group at 200", "10 x 60 cells, 2 modules heavily shaded", "600 cells, one cell shaded",
         "600 cells, one cell shaded, rsh 1000", "600 cells, two close knees, rsh 1000"]


@pytest.mark.parametrize("case", MULTI)
def test_every_local_peak_is_found_against_a_dense_scan(case):
    g, modules, npts, cell = _multi_case(case)
    model = native.CellModel.from_dict(cell)
    c = native.Circuit([(model, sum(m), m) for m in modules], [list(range(len(modules)))], -0.5)
    r = c.solve(g)
    ref, h = _dense_peaks(g, modules, npts=npts, cell=cell)
    print("\n%s: %d reference peaks (grid step %.1e A)" % (case, len(ref), h))
    for p, i in ref:
        print("   reference P %.10f W at I %.9f A" % (p, i))
    for p, i, v in r["peaks"]:
        print("   pvacc     P %.10f W at I %.9f A" % (p, i))
    assert len(ref) >= (1 if case == "600 cells, one cell shaded" else 2), "the case must have several peaks"
    assert len(r["peaks"]) == len(ref)
    for (p, i), (po, io, vo) in zip(ref, r["peaks"]):
        assert abs(po / p - 1) < 1e-9
        assert abs(io - i) < max(2 * h, 1e-6 * i)
    assert abs(r["mpp"][0] / ref[0][0] - 1) < 1e-9
