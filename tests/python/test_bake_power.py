"""The panel's wiring by cell order and a bake report's power (no Blender)."""
import numpy as np
import pytest

from pvacc.electrical import bake_power


def test_cells_in_order_make_equal_modules_with_bypass_groups():
    names = ["Roof:%d" % k for k in range(1, 12)]
    layout = bake_power.layout_in_cell_order(names, cells_per_group=4, modules=2)
    assert [m["cells"] for m in layout.modules] == [names[:6], names[6:]]
    assert [m["bypass_groups"] for m in layout.modules] == [[4, 2], [4, 1]]
    assert layout.strings == [["M1", "M2"]]
    assert bake_power.layout_in_cell_order(names, 0).modules[0]["bypass_groups"] == []
    with pytest.raises(ValueError, match="no cells"):
        bake_power.layout_in_cell_order([])


def test_power_of_a_report_one_sky_and_hourly():
    cells = [{"object": "P", "cell": k, "acc_mean": a} for k, a in enumerate([1.0, 1.0, 0.5, 1.0], 1)]
    layout = bake_power.layout_in_cell_order(["P:%d" % k for k in range(1, 5)], cells_per_group=2)
    one = bake_power.power_after_bake(layout, {"cells": cells}, 1000.0)
    uniform = bake_power.power_after_bake(layout, {"cells": [dict(c, acc_mean=0.875) for c in cells]}, 1000.0)
    assert one["p_mp_w"] < one["p_uniform_w"]
    assert one["p_uniform_w"] == pytest.approx(uniform["p_mp_w"], rel=1e-9)   # the mean irradiance, everywhere
    series = {"stamps": ["a", "b"], "w_m2": np.array([[800.0, 0.0]] * 4)}
    hourly = bake_power.power_after_bake(layout, {"cells": cells, "_series": series})
    assert hourly["hours"] == 2 and hourly["energy_kwh"] == pytest.approx(hourly["energy_uniform_kwh"], rel=1e-9)
