"""ctypes binding of include/pvacc_electrical.h: cell models, circuits, the
solve of one hour and of many hours in one call.

The library is found and loaded by pvacc.core.engine (PVACC_LIBRARY, next to
the package, or build/; RTLD_DEEPBIND), so the add-on and this entry point
share one copy of it.
"""
import ctypes

import numpy as np

from ..core import engine

__all__ = ("CELL_FIELDS", "CellModel", "Circuit", "thermal_voltage", "cell_voltage", "cell_at_diode_voltage",
           "BOLTZMANN", "ELEMENTARY_CHARGE")

BOLTZMANN = 1.380649e-23          # J/K, CODATA 2018 (exact)
ELEMENTARY_CHARGE = 1.602176634e-19  # C, CODATA 2018 (exact)

CELL_FIELDS = ("il_ref", "g_ref", "i0", "n", "i02", "rs", "rsh", "temperature_c",
               "breakdown_a", "breakdown_vbr", "breakdown_m")


class CellModel(ctypes.Structure):
    _fields_ = [(name, ctypes.c_double) for name in CELL_FIELDS]

    @classmethod
    def from_dict(cls, d):
        """From LAYOUT.json's "cell" object (breakdown nested as {"a", "vbr", "m"})."""
        m = cls()
        load().pvacc_cell_model_init(ctypes.byref(m))
        for k in CELL_FIELDS[:8]:
            if k in d:
                setattr(m, k, float(d[k]))
        bd = d.get("breakdown")
        if bd is not None:
            for k in ("a", "vbr", "m"):
                if k in bd:
                    setattr(m, "breakdown_" + k, float(bd[k]))
        return m

    def as_dict(self):
        return {k: getattr(self, k) for k in CELL_FIELDS}


class Peak(ctypes.Structure):
    _fields_ = [("p_w", ctypes.c_double), ("i_a", ctypes.c_double), ("v_v", ctypes.c_double)]


class Info(ctypes.Structure):
    _fields_ = [("cell_count", ctypes.c_uint32), ("group_count", ctypes.c_uint32),
                ("module_count", ctypes.c_uint32), ("string_count", ctypes.c_uint32)]


_dp = ctypes.POINTER(ctypes.c_double)
_u8p = ctypes.POINTER(ctypes.c_uint8)
_u32p = ctypes.POINTER(ctypes.c_uint32)


class Result(ctypes.Structure):
    _fields_ = [("mpp", Peak), ("peak_count", ctypes.c_uint32), ("peak_capacity", ctypes.c_uint32),
                ("peaks", ctypes.POINTER(Peak)), ("cell_v", _dp), ("cell_i", _dp),
                ("group_bypassed", _u8p), ("string_i", _dp)]


class Batch(ctypes.Structure):
    _fields_ = [("hour_count", ctypes.c_size_t), ("irradiance", _dp), ("threads", ctypes.c_uint32),
                ("p_mp_w", _dp), ("i_mp_a", _dp), ("v_mp_v", _dp), ("p_uniform_w", _dp),
                ("peak_capacity", ctypes.c_uint32), ("peaks", ctypes.POINTER(Peak)),
                ("peak_count", _u32p), ("cell_v", _dp), ("cell_i", _dp), ("group_bypassed", _u8p)]


_vp = ctypes.c_void_p
_P = ctypes.POINTER
_PROTOTYPES = {
    "pvacc_cell_model_init": (None, [_P(CellModel)]),
    "pvacc_thermal_voltage": (ctypes.c_double, [ctypes.c_double]),
    "pvacc_cell_model_check": (ctypes.c_int, [_vp, _P(CellModel)]),
    "pvacc_cell_at_diode_voltage": (ctypes.c_int, [_vp, _P(CellModel), ctypes.c_double, ctypes.c_double,
                                                   _dp, _dp]),
    "pvacc_cell_voltage_at_current": (ctypes.c_int, [_vp, _P(CellModel), ctypes.c_double, _dp, ctypes.c_size_t,
                                                     _dp]),
    "pvacc_circuit_create": (ctypes.c_int, [_vp, ctypes.c_double, _P(_vp)]),
    "pvacc_circuit_destroy": (None, [_vp]),
    "pvacc_circuit_add_module": (ctypes.c_int, [_vp, _P(CellModel), ctypes.c_uint32, _u32p, ctypes.c_uint32,
                                                _u32p]),
    "pvacc_circuit_add_string": (ctypes.c_int, [_vp, _u32p, ctypes.c_uint32]),
    "pvacc_circuit_commit": (ctypes.c_int, [_vp]),
    "pvacc_circuit_get_info": (ctypes.c_int, [_vp, _P(Info)]),
    "pvacc_circuit_solve": (ctypes.c_int, [_vp, _dp, _P(Result)]),
    "pvacc_circuit_string_voltage": (ctypes.c_int, [_vp, _dp, ctypes.c_uint32, _dp, ctypes.c_size_t, _dp]),
    "pvacc_circuit_current": (ctypes.c_int, [_vp, _dp, _dp, ctypes.c_size_t, _dp]),
    "pvacc_circuit_solve_hours": (ctypes.c_int, [_vp, _P(Batch)]),
}

_loaded = None


def load(path=None):
    """The library (through engine.load) with this module's prototypes set."""
    global _loaded
    lib = engine.load(path)
    if _loaded is not lib:
        missing = [n for n in _PROTOTYPES if not hasattr(lib, n)]
        if missing:
            raise engine.PvaccError("%s has no electrical solver (missing %s): rebuild it"
                                    % (engine.library_path(), ", ".join(missing)))
        for name, (restype, argtypes) in _PROTOTYPES.items():
            fn = getattr(lib, name)
            fn.restype, fn.argtypes = restype, argtypes
        _loaded = lib
    return lib


def _d(a):
    return None if a is None else a.ctypes.data_as(_dp)


def thermal_voltage(temperature_c):
    return load().pvacc_thermal_voltage(float(temperature_c))


def _context():
    return engine.Context()


def cell_voltage(model, g, currents, ctx=None):
    """The cell's voltage at each current (numpy array)."""
    lib = load()
    ctx = ctx or _context()
    i = np.ascontiguousarray(currents, dtype=np.float64).ravel()
    v = np.empty_like(i)
    ctx.check(lib.pvacc_cell_voltage_at_current(ctx.handle, ctypes.byref(model), float(g), _d(i), i.size, _d(v)),
              "cell voltage")
    return v


def cell_at_diode_voltage(model, g, vd, ctx=None):
    lib = load()
    ctx = ctx or _context()
    i, v = ctypes.c_double(), ctypes.c_double()
    ctx.check(lib.pvacc_cell_at_diode_voltage(ctx.handle, ctypes.byref(model), float(g), float(vd),
                                              ctypes.byref(i), ctypes.byref(v)), "cell")
    return i.value, v.value


class Circuit(engine._Handle):
    """A committed circuit: modules = [(CellModel, cell_count, [group sizes])],
    strings = [[module index, ...], ...]."""

    def __init__(self, modules, strings, bypass_v=-0.5, ctx=None):
        self.lib = load()
        self.ctx = ctx or _context()
        h = ctypes.c_void_p()
        self.ctx.check(self.lib.pvacc_circuit_create(self.ctx.handle, float(bypass_v), ctypes.byref(h)), "circuit")
        self.handle = h
        for k, (model, count, groups) in enumerate(modules):
            g = np.ascontiguousarray(groups, dtype=np.uint32)
            self.ctx.check(self.lib.pvacc_circuit_add_module(h, ctypes.byref(model), int(count),
                                                             g.ctypes.data_as(_u32p), g.size, None),
                           "module %d" % k)
        for k, mods in enumerate(strings):
            m = np.ascontiguousarray(mods, dtype=np.uint32)
            self.ctx.check(self.lib.pvacc_circuit_add_string(h, m.ctypes.data_as(_u32p), m.size), "string %d" % k)
        self.ctx.check(self.lib.pvacc_circuit_commit(h), "circuit")
        info = Info()
        self.ctx.check(self.lib.pvacc_circuit_get_info(h, ctypes.byref(info)), "circuit info")
        self.cell_count, self.group_count = info.cell_count, info.group_count
        self.module_count, self.string_count = info.module_count, info.string_count

    def _release(self, handle):
        self.lib.pvacc_circuit_destroy(handle)

    def _g(self, g):
        g = np.ascontiguousarray(g, dtype=np.float64)
        if g.shape[-1] != self.cell_count:
            raise ValueError("irradiance has %d values per hour, the circuit %d cells" % (g.shape[-1],
                                                                                          self.cell_count))
        return g

    def solve(self, g, peak_capacity=64):
        """One hour: dict with mpp (p, i, v), peaks [(p, i, v)], cell_v, cell_i,
        group_bypassed, string_i."""
        g = self._g(g).ravel()
        peaks = (Peak * peak_capacity)()
        cell_v, cell_i = np.empty(self.cell_count), np.empty(self.cell_count)
        bypassed = np.zeros(max(self.group_count, 1), np.uint8)
        string_i = np.empty(self.string_count)
        r = Result(peak_capacity=peak_capacity, peaks=peaks, cell_v=_d(cell_v), cell_i=_d(cell_i),
                   group_bypassed=bypassed.ctypes.data_as(_u8p), string_i=_d(string_i))
        self.ctx.check(self.lib.pvacc_circuit_solve(self.handle, _d(g), ctypes.byref(r)), "circuit solve")
        n = min(r.peak_count, peak_capacity)
        return {"mpp": (r.mpp.p_w, r.mpp.i_a, r.mpp.v_v),
                "peaks": [(peaks[k].p_w, peaks[k].i_a, peaks[k].v_v) for k in range(n)],
                "peak_count": int(r.peak_count), "cell_v": cell_v, "cell_i": cell_i,
                "group_bypassed": bypassed[:self.group_count].astype(bool), "string_i": string_i}

    def solve_hours(self, g, threads=0, uniform=True, cells=False, peak_capacity=8):
        """Many hours (g: hours x cells): dict of arrays p_mp_w, i_mp_a, v_mp_v,
        p_uniform_w, peaks (hours x capacity x 3), peak_count, and with cells=True
        cell_v, cell_i (hours x cells) and group_bypassed (hours x groups)."""
        g = self._g(np.atleast_2d(g))
        h = g.shape[0]
        out = {k: np.zeros(h) for k in ("p_mp_w", "i_mp_a", "v_mp_v")}
        out["p_uniform_w"] = np.zeros(h) if uniform else None
        peaks = np.zeros((h, peak_capacity, 3))
        peak_count = np.zeros(h, np.uint32)
        b = Batch(hour_count=h, irradiance=_d(g), threads=int(threads), p_mp_w=_d(out["p_mp_w"]),
                  i_mp_a=_d(out["i_mp_a"]), v_mp_v=_d(out["v_mp_v"]), p_uniform_w=_d(out["p_uniform_w"]),
                  peak_capacity=peak_capacity, peaks=peaks.ctypes.data_as(ctypes.POINTER(Peak)),
                  peak_count=peak_count.ctypes.data_as(_u32p))
        if cells:
            out["cell_v"], out["cell_i"] = np.zeros((h, self.cell_count)), np.zeros((h, self.cell_count))
            out["group_bypassed"] = np.zeros((h, max(self.group_count, 1)), np.uint8)
            b.cell_v, b.cell_i = _d(out["cell_v"]), _d(out["cell_i"])
            b.group_bypassed = out["group_bypassed"].ctypes.data_as(_u8p)
        self.ctx.check(self.lib.pvacc_circuit_solve_hours(self.handle, ctypes.byref(b)), "circuit hours")
        if cells:
            out["group_bypassed"] = out["group_bypassed"][:, :self.group_count].astype(bool)
        out["peaks"], out["peak_count"] = peaks, peak_count
        return out

    def string_voltage(self, g, string_index, currents):
        g = self._g(g).ravel()
        i = np.ascontiguousarray(currents, dtype=np.float64).ravel()
        v = np.empty_like(i)
        self.ctx.check(self.lib.pvacc_circuit_string_voltage(self.handle, _d(g), int(string_index), _d(i), i.size,
                                                             _d(v)), "string voltage")
        return v

    def current(self, g, voltages):
        """The array's current (all strings) at each voltage."""
        g = self._g(g).ravel()
        v = np.ascontiguousarray(voltages, dtype=np.float64).ravel()
        i = np.empty_like(v)
        self.ctx.check(self.lib.pvacc_circuit_current(self.handle, _d(g), _d(v), v.size, _d(i)), "array current")
        return i
