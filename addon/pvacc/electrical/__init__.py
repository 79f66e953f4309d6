"""What the shading costs in watts (issue 9): per-cell irradiance into cells
wired as bypass groups, modules and strings, solved exactly by the native
library (include/pvacc_electrical.h), hour by hour.

Blender-free (numpy + ctypes; matplotlib only for --curves):

    PYTHONPATH=addon python3 -m pvacc.electrical --layout LAYOUT.json \\
        --irradiance IRR.csv --json OUT.json [--curves DIR]

LAYOUT.json and OUT.json follow the issue's contract; IRR.csv is the hourly
series (``timestamp,<object>:<cell>,...``, W/m2).
"""
import csv
import io
import json
import math
import os

import numpy as np

__all__ = ("LayoutError", "Layout", "load_layout", "parse_layout", "read_irradiance", "evaluate", "report",
           "write_curves")

CELL_KEYS = ("il_ref", "g_ref", "i0", "n", "i02", "rs", "rsh", "temperature_c")
DEFAULT_CELL = {"il_ref": 9.0, "g_ref": 1000.0, "i0": 1e-10, "n": 1.0, "i02": 0.0, "rs": 0.005, "rsh": 10.0,
                "temperature_c": 25.0, "breakdown": {"a": 0.002, "vbr": -15.0, "m": 3.0}}


class LayoutError(ValueError):
    """A layout or irradiance file at fault; the message names the key."""


# ------------------------------------------------------------------ layout

def _number(value, where):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise LayoutError("%s: %r is not a finite number" % (where, value))
    return float(value)


def _cell(obj, where, base):
    """A cell dict merged over base; each value checked, naming its key."""
    if not isinstance(obj, dict):
        raise LayoutError("%s: expected an object, got %r" % (where, obj))
    cell = dict(base)
    cell["breakdown"] = dict(base["breakdown"])
    for k in CELL_KEYS:
        if k in obj:
            cell[k] = _number(obj[k], "%s.%s" % (where, k))
    if "breakdown" in obj:
        bd = obj["breakdown"]
        if bd is None:
            cell["breakdown"] = {"a": 0.0, "vbr": -15.0, "m": 3.0}
        elif not isinstance(bd, dict):
            raise LayoutError("%s.breakdown: expected an object, got %r" % (where, bd))
        else:
            for k in ("a", "vbr", "m"):
                if k in bd:
                    cell["breakdown"][k] = _number(bd[k], "%s.breakdown.%s" % (where, k))
    rules = [("il_ref", lambda v: v >= 0, ">= 0"), ("g_ref", lambda v: v > 0, "> 0"),
             ("i0", lambda v: v > 0, "> 0"), ("n", lambda v: v > 0, "> 0"), ("i02", lambda v: v >= 0, ">= 0"),
             ("rs", lambda v: v >= 0, ">= 0 (a resistance)"), ("rsh", lambda v: v > 0, "> 0 (a resistance)"),
             ("temperature_c", lambda v: v > -273.15, "> -273.15")]
    for k, ok, rule in rules:
        if not ok(cell[k]):
            raise LayoutError("%s.%s: %g must be %s" % (where, k, cell[k], rule))
    bd = cell["breakdown"]
    if bd["a"] < 0:
        raise LayoutError("%s.breakdown.a: %g must be >= 0" % (where, bd["a"]))
    if bd["a"] > 0 and not bd["vbr"] < 0:
        raise LayoutError("%s.breakdown.vbr: %g must be < 0" % (where, bd["vbr"]))
    if bd["a"] > 0 and bd["m"] < 0:
        raise LayoutError("%s.breakdown.m: %g must be >= 0" % (where, bd["m"]))
    return cell


class Layout:
    """A checked layout: cell (default dict), bypass_v, modules (dicts with
    name, cells, bypass_groups, cell) and strings (lists of module names)."""

    def __init__(self, cell, bypass_v, modules, strings):
        self.cell, self.bypass_v, self.modules, self.strings = cell, bypass_v, modules, strings

    @property
    def cell_names(self):
        return [c for m in self.modules for c in m["cells"]]

    def group_names(self):
        return ["%s:%d" % (m["name"], g) for m in self.modules for g in range(len(m["bypass_groups"]))]

    def circuit(self, ctx=None):
        from . import native
        mods = [(native.CellModel.from_dict(m["cell"]), len(m["cells"]), m["bypass_groups"]) for m in self.modules]
        index = {m["name"]: k for k, m in enumerate(self.modules)}
        strings = [[index[n] for n in s] for s in self.strings]
        return native.Circuit(mods, strings, self.bypass_v, ctx=ctx)


def parse_layout(data):
    """Checks a LAYOUT.json object; LayoutError names the key at fault."""
    if not isinstance(data, dict):
        raise LayoutError("layout: expected a JSON object")
    cell = _cell(data.get("cell", {}), "cell", DEFAULT_CELL)
    bypass_v = _number(data.get("bypass_v", -0.5), "bypass_v")
    if bypass_v > 0:
        raise LayoutError("bypass_v: %g must be <= 0" % bypass_v)
    modules_in = data.get("modules")
    if not isinstance(modules_in, list) or not modules_in:
        raise LayoutError("modules: expected a non-empty list")
    modules, names, cell_owner = [], {}, {}
    for k, m in enumerate(modules_in):
        where = "modules[%d]" % k
        if not isinstance(m, dict):
            raise LayoutError("%s: expected an object" % where)
        name = m.get("name")
        if not isinstance(name, str) or not name:
            raise LayoutError("%s.name: expected a non-empty string, got %r" % (where, name))
        where = '%s ("%s")' % (where, name)
        if name in names:
            raise LayoutError('%s.name: "%s" is also modules[%d]' % (where, name, names[name]))
        names[name] = k
        cells = m.get("cells")
        if not isinstance(cells, list) or not cells:
            raise LayoutError("%s.cells: expected a non-empty list of \"<object>:<cell>\" names" % where)
        for j, c in enumerate(cells):
            if not isinstance(c, str):
                raise LayoutError("%s.cells[%d]: %r is not a cell name" % (where, j, c))
            if c in cell_owner:
                raise LayoutError('%s.cells[%d]: cell "%s" is already in %s' % (where, j, c, cell_owner[c]))
            cell_owner[c] = "module \"%s\"" % name
        groups = m.get("bypass_groups", [])
        if not isinstance(groups, list) or any(isinstance(g, bool) or not isinstance(g, int) or g <= 0
                                               for g in groups):
            raise LayoutError("%s.bypass_groups: expected a list of positive cell counts, got %r" % (where, groups))
        if groups and sum(groups) != len(cells):
            raise LayoutError("%s.bypass_groups: %r sum to %d cells, the module has %d" % (where, groups, sum(groups),
                                                                                        len(cells)))
        mcell = _cell(m["cell"], "%s.cell" % where, cell) if "cell" in m else cell
        modules.append({"name": name, "cells": list(cells), "bypass_groups": list(groups), "cell": mcell})
    strings_in = data.get("strings")
    if not isinstance(strings_in, list) or not strings_in:
        raise LayoutError("strings: expected a non-empty list of lists of module names")
    seen, strings = {}, []
    for k, s in enumerate(strings_in):
        if not isinstance(s, list) or not s:
            raise LayoutError("strings[%d]: expected a non-empty list of module names" % k)
        for j, n in enumerate(s):
            if n not in names:
                raise LayoutError('strings[%d][%d]: unknown module "%s"' % (k, j, n))
            if n in seen:
                raise LayoutError('strings[%d][%d]: module "%s" is already in strings[%d]' % (k, j, n, seen[n]))
            seen[n] = k
        strings.append(list(s))
    for m in modules:
        if m["name"] not in seen:
            raise LayoutError('modules[%d] ("%s"): in no string' % (names[m["name"]], m["name"]))
    return Layout(cell, bypass_v, modules, strings)


def load_layout(path):
    try:
        with open(path) as f:
            data = json.load(f)
    except json.JSONDecodeError as e:
        raise LayoutError("%s: not JSON (%s)" % (path, e))
    try:
        return parse_layout(data)
    except LayoutError as e:
        raise LayoutError("%s: %s" % (path, e))


# -------------------------------------------------------------- irradiance

def read_irradiance(path):
    """(timestamps, names, G[hours, cells]) from the hourly series CSV."""
    with open(path, newline="") as f:
        text = f.read()
    lines = text.splitlines()
    if not lines:
        raise LayoutError("%s: empty file" % path)
    header = next(csv.reader([lines[0]]))
    if not header or header[0].strip() != "timestamp":
        raise LayoutError("%s, line 1: the header must start with \"timestamp\", got %r" % (path, header[:1]))
    names = [h.strip() for h in header[1:]]
    if not names:
        raise LayoutError("%s, line 1: no cell columns" % path)
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise LayoutError("%s, line 1: column %s appears twice" % (path, sorted(dup)[0]))
    body = [ln for ln in lines[1:] if ln.strip()]
    timestamps = [ln.split(",", 1)[0].strip() for ln in body]
    try:
        g = np.loadtxt(io.StringIO("\n".join(body)), delimiter=",", usecols=range(1, len(names) + 1),
                       dtype=np.float64, ndmin=2) if body else np.zeros((0, len(names)))
    except ValueError as e:
        # find the line and column at fault for the message
        for ln_no, ln in enumerate(lines[1:], start=2):
            if not ln.strip():
                continue
            fields = ln.split(",")
            if len(fields) != len(names) + 1:
                raise LayoutError("%s, line %d: %d fields, the header has %d" % (path, ln_no, len(fields),
                                                                                 len(names) + 1))
            for j, v in enumerate(fields[1:]):
                try:
                    float(v)
                except ValueError:
                    raise LayoutError("%s, line %d, column %s: %r is not a number" % (path, ln_no, names[j], v))
        raise LayoutError("%s: %s" % (path, e))
    bad = ~np.isfinite(g) | (g < 0)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise LayoutError("%s, line %d, column %s: irradiance %r must be finite and >= 0"
                          % (path, r + 2, names[c], g[r, c]))
    return timestamps, names, g


def bind(layout, names, g):
    """The irradiance columns in the layout's cell order; LayoutError for a
    cell of the layout that the file does not have."""
    col = {n: k for k, n in enumerate(names)}
    idx = []
    for k, m in enumerate(layout.modules):
        for j, c in enumerate(m["cells"]):
            if c not in col:
                raise LayoutError('modules[%d] ("%s").cells[%d]: unknown cell "%s" (not a column of the '
                                  'irradiance file)' % (k, m["name"], j, c))
            idx.append(col[c])
    return np.ascontiguousarray(g[:, idx])


# ---------------------------------------------------------------- evaluate

def evaluate(layout, g, timestamps=None, threads=0, hours_per_row=1.0, ctx=None):
    """Solves every hour (rows of g, in the layout's cell order) and returns
    the OUT.json object (plus "_circuit" and "_arrays" for the caller)."""
    circuit = layout.circuit(ctx=ctx)
    out = circuit.solve_hours(g, threads=threads, uniform=True, cells=True, peak_capacity=16)
    cells = layout.cell_names
    groups = layout.group_names()
    hours = []
    for h in range(g.shape[0]):
        p, pu = float(out["p_mp_w"][h]), float(out["p_uniform_w"][h])
        n = int(min(out["peak_count"][h], out["peaks"].shape[1]))
        peaks = [{"p_w": float(a), "i_a": float(b), "v_v": float(c)} for a, b, c in out["peaks"][h, :n]]
        if not peaks:
            peaks = [{"p_w": p, "i_a": float(out["i_mp_a"][h]), "v_v": float(out["v_mp_v"][h])}]
        v, i = out["cell_v"][h], out["cell_i"][h]
        rev = np.nonzero(v < 0)[0]
        reverse = sorted(({"cell": cells[k], "v_v": float(v[k]), "p_w": float(-v[k] * i[k])} for k in rev),
                         key=lambda r: -r["p_w"])
        hours.append({
            "timestamp": timestamps[h] if timestamps is not None else str(h),
            "p_mp_w": p, "i_mp_a": float(out["i_mp_a"][h]), "v_mp_v": float(out["v_mp_v"][h]),
            "p_uniform_w": pu, "mismatch_loss": (1.0 - p / pu) if pu > 0 else 0.0,
            "peaks": peaks,
            "bypassed": [groups[k] for k in np.nonzero(out["group_bypassed"][h])[0]],
            "reverse_cells": reverse,
        })
    e = float(out["p_mp_w"].sum()) * hours_per_row / 1000.0
    eu = float(out["p_uniform_w"].sum()) * hours_per_row / 1000.0
    result = {"hours": hours, "energy_kwh": e, "energy_uniform_kwh": eu,
              "mismatch_loss": (1.0 - e / eu) if eu > 0 else 0.0}
    return result, circuit, out


# ------------------------------------------------------------------ curves

def write_curves(directory, circuit, g, result, count=3, points=400):
    """IV and PV curves (PNG) of the `count` hours that lose the most power to
    mismatch, each with the same hour at uniform irradiance; returns the paths."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        raise RuntimeError("--curves needs matplotlib (apt-get install python3-matplotlib, or pip install "
                           "matplotlib); the JSON report does not")
    os.makedirs(directory, exist_ok=True)
    hours = result["hours"]
    loss = np.array([h["p_uniform_w"] - h["p_mp_w"] for h in hours])
    order = [k for k in np.argsort(-loss) if loss[k] > 0][:count]
    paths = []
    for rank, h in enumerate(order):
        gh = g[h]
        gu = np.full_like(gh, gh.mean())
        vmax = max(circuit.string_voltage(x, s, [0.0])[0] for x in (gh, gu) for s in range(circuit.string_count))
        v = np.linspace(0, vmax, points)
        i_s, i_u = circuit.current(gh, v), circuit.current(gu, v)
        fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
        for ax, y_s, y_u, lab in ((a1, i_s, i_u, "current (A)"), (a2, v * i_s, v * i_u, "power (W)")):
            ax.plot(v, y_u, "--", color="0.5", label="uniform (mean irradiance)")
            ax.plot(v, y_s, color="C0", label="shaded")
            ax.set_xlabel("voltage (V)")
            ax.set_ylabel(lab)
            ax.set_xlim(0, vmax)
            ax.set_ylim(bottom=0)
            ax.grid(alpha=0.3)
        for pk in hours[h]["peaks"]:
            a2.plot(pk["v_v"], pk["p_w"], "o", color="C3", ms=4)
            a1.plot(pk["v_v"], pk["i_a"], "o", color="C3", ms=4)
        a2.legend(loc="upper left", fontsize=8)
        fig.suptitle("%s: %.1f W of %.1f W uniform (mismatch loss %.1f %%), %d peak(s)"
                     % (hours[h]["timestamp"], hours[h]["p_mp_w"], hours[h]["p_uniform_w"],
                        100 * hours[h]["mismatch_loss"], len(hours[h]["peaks"])))
        fig.tight_layout()
        safe = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in hours[h]["timestamp"])
        path = os.path.join(directory, "curve_%d_%s.png" % (rank + 1, safe))
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def report(layout_path, irradiance_path, json_path=None, curves=None, threads=0):
    """The command line's work: returns the OUT.json object."""
    layout = load_layout(layout_path)
    timestamps, names, g = read_irradiance(irradiance_path)
    gb = bind(layout, names, g)
    result, circuit, _ = evaluate(layout, gb, timestamps, threads=threads)
    if json_path:
        with open(json_path, "w") as f:
            json.dump(result, f, indent=1)
    if curves:
        result["_curves"] = write_curves(curves, circuit, gb, result)
    return result
