"""The Blender-free electrical entry point (python -m pvacc.electrical):
layout checks naming the key at fault, the irradiance CSV, OUT.json's fields,
and physics that must hold whatever the solver (no reference tools here:
those are in tests/reference/test_electrical_reference.py)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from pvacc import electrical as E

ADDON = os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "addon")
CELLS = ["Roof:%d" % k for k in range(1, 121)]


def _layout(**over):
    d = {"cell": {"il_ref": 9.0}, "bypass_v": -0.5,
         "modules": [{"name": "M1", "cells": CELLS[:60], "bypass_groups": [20, 20, 20]},
                     {"name": "M2", "cells": CELLS[60:], "bypass_groups": [20, 20, 20]}],
         "strings": [["M1", "M2"]]}
    d.update(over)
    return d


def _write(tmp_path, layout, rows):
    lp, ip = tmp_path / "layout.json", tmp_path / "irr.csv"
    lp.write_text(json.dumps(layout))
    with open(ip, "w") as f:
        f.write("timestamp," + ",".join(CELLS) + "\n")
        for ts, g in rows:
            f.write(ts + "," + ",".join("%.6g" % x for x in g) + "\n")
    return str(lp), str(ip)


@pytest.mark.parametrize("change, key", [
    (lambda d: d["modules"][0]["cells"].__setitem__(3, "Roof:999"), 'cells[3]: unknown cell "Roof:999"'),
    (lambda d: d["modules"][1].__setitem__("bypass_groups", [20, 20, 19]), "bypass_groups: [20, 20, 19] sum to 59"),
    (lambda d: d["cell"].__setitem__("rs", -0.1), "cell.rs: -0.1 must be >= 0"),
    (lambda d: d["modules"][0].__setitem__("cell", {"rsh": -5}), 'modules[0] ("M1").cell.rsh'),
    (lambda d: d.__setitem__("strings", [["M1"], ["M2", "M1"]]), 'strings[1][1]: module "M1" is already in strings[0]'),
    (lambda d: d.__setitem__("strings", [["M1"]]), 'modules[1] ("M2"): in no string'),
])
def test_layout_errors_name_the_key(tmp_path, change, key):
    d = _layout()
    change(d)
    lp, ip = _write(tmp_path, d, [("t0", np.full(120, 800.0))])
    with pytest.raises(E.LayoutError) as e:
        E.report(lp, ip)
    assert key in str(e.value)


def test_irradiance_errors_name_line_and_column(tmp_path):
    lp, ip = _write(tmp_path, _layout(), [("t0", np.full(120, 800.0))])
    text = open(ip).read().splitlines()
    text[1] = text[1].replace(",800", ",abc", 1)
    open(ip, "w").write("\n".join(text) + "\n")
    with pytest.raises(E.LayoutError, match=r"line 2, column Roof:1: 'abc' is not a number"):
        E.read_irradiance(ip)


def test_out_json_fields_and_physics(tmp_path):
    g_uniform = np.full(120, 800.0)
    g_shaded = g_uniform.copy()
    g_shaded[5] = 0.0             # a dark cell in M1's first group
    g_shaded[80:100] = 200.0      # M2's second group (its cells 20-39) at 200 W/m2
    rows = [("2024-06-01T10:30", g_uniform), ("2024-06-01T11:30", g_shaded), ("night", np.zeros(120))]
    lp, ip = _write(tmp_path, _layout(), rows)
    out = tmp_path / "out.json"
    env = dict(os.environ, PYTHONPATH=ADDON)
    cp = subprocess.run([sys.executable, "-m", "pvacc.electrical", "--layout", lp, "--irradiance", ip, "--json",
                         str(out)], env=env, capture_output=True, text=True)
    assert cp.returncode == 0, cp.stderr
    r = json.loads(out.read_text())
    assert set(r) >= {"hours", "energy_kwh", "energy_uniform_kwh", "mismatch_loss"}
    h0, h1, h2 = r["hours"]
    for h in r["hours"]:
        assert set(h) >= {"timestamp", "p_mp_w", "i_mp_a", "v_mp_v", "p_uniform_w", "mismatch_loss", "peaks",
                          "bypassed", "reverse_cells"}
        assert abs(h["p_mp_w"] - h["i_mp_a"] * h["v_mp_v"]) <= 1e-9 * max(1, h["p_mp_w"])
    # uniform hour: no mismatch, 120 cells at the same point, nothing bypassed
    assert abs(h0["mismatch_loss"]) < 1e-12 and h0["bypassed"] == [] and h0["reverse_cells"] == []
    assert h0["peaks"][0]["p_w"] == h0["p_mp_w"]
    # shaded hour: the two groups are bypassed at the MPP, power below the uniform one
    assert h1["bypassed"] == ["M1:0", "M2:1"]
    assert 0 < h1["p_mp_w"] < h1["p_uniform_w"]
    # four of six groups work, at most as they do at uniform 800 W/m2 (h0), less the bypass diodes' drop
    assert h1["p_mp_w"] < 4 / 6 * h0["p_mp_w"]
    assert h1["p_mp_w"] > 0.9 * 4 / 6 * h0["p_mp_w"]
    powers = [p["p_w"] for p in h1["peaks"]]
    assert powers == sorted(powers, reverse=True) and len(powers) >= 2
    # the dark cell is in reverse bias and dissipates power
    rc = {c["cell"]: c for c in h1["reverse_cells"]}
    assert "Roof:6" in rc and rc["Roof:6"]["v_v"] < 0 and rc["Roof:6"]["p_w"] > 0
    # night: nothing
    assert h2["p_mp_w"] == 0 and h2["p_uniform_w"] == 0
    e = (h0["p_mp_w"] + h1["p_mp_w"]) / 1000
    assert abs(r["energy_kwh"] - e) < 1e-12
    assert abs(r["mismatch_loss"] - (1 - r["energy_kwh"] / r["energy_uniform_kwh"])) < 1e-12


def test_module_override_of_the_cell_changes_only_that_module(tmp_path):
    d = _layout()
    d["modules"][1]["cell"] = {"il_ref": 4.5}
    lay = E.parse_layout(d)
    assert lay.modules[1]["cell"]["il_ref"] == 4.5 and lay.modules[0]["cell"]["il_ref"] == 9.0
    assert lay.modules[1]["cell"]["rsh"] == 10.0  # the rest comes from the default cell
    g = np.full((1, 120), 1000.0)
    r, circuit, _ = E.evaluate(lay, g)
    # the string runs at the weaker module's current: the strong module's groups are not bypassed,
    # the weak module limits the current below 4.5 A or is bypassed
    assert r["hours"][0]["i_mp_a"] < 4.5 or r["hours"][0]["bypassed"]


def test_curves_are_written(tmp_path):
    pytest.importorskip("matplotlib")
    g = np.full(120, 900.0)
    g[10] = 100
    lp, ip = _write(tmp_path, _layout(), [("a", g), ("b", np.full(120, 900.0))])
    r = E.report(lp, ip, curves=str(tmp_path / "curves"))
    assert len(r["_curves"]) == 1 and os.path.getsize(r["_curves"][0]) > 5000
