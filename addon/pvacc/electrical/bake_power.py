"""A bake's cells into the electrical model (numpy only, no bpy): the layout
by cell order for the panel, and the power after a bake (one sky: G = Acc x
a level; a weather bake: its hourly series, the period's energy)."""
import numpy as np

from . import bind, evaluate, parse_layout


def layout_in_cell_order(names, cells_per_group=20, modules=1):
    """The panel's wiring: the cells ("<object>:<cell>", in the bake's order)
    split into `modules` equal series modules of one string, each cut into
    bypass groups of cells_per_group cells (0 = no bypass diodes)."""
    names = list(names)
    if not names:
        raise ValueError("electrical: no cells to wire (bake first)")
    modules = max(1, min(int(modules), len(names)))
    bounds = np.linspace(0, len(names), modules + 1).round().astype(int)
    mods = []
    for k in range(modules):
        cells = names[bounds[k]:bounds[k + 1]]
        groups = []
        if cells_per_group > 0:
            n = len(cells)
            groups = [cells_per_group] * (n // cells_per_group) + ([n % cells_per_group] if n % cells_per_group else [])
        mods.append({"name": "M%d" % (k + 1), "cells": cells, "bypass_groups": groups})
    return parse_layout({"modules": mods, "strings": [[m["name"] for m in mods]]})


def power_after_bake(layout, report, irradiance_level=1000.0, threads=0):
    """The electrical summary of a bake's report (the CLI's and the panel's)."""
    names = ["%s:%s" % (c["object"], c["cell"]) for c in report["cells"]]
    if "_series" in report:   # a weather bake: every hour of the period
        series = report["_series"]
        g = np.ascontiguousarray(np.asarray(series["w_m2"]).T)
        result, _, _ = evaluate(layout, bind(layout, names, g), series["stamps"], threads=threads)
        hours = result.pop("hours")
        worst = max(hours, key=lambda h: h["p_uniform_w"] - h["p_mp_w"]) if hours else None
        result.update(hours=len(hours), hours_with_several_peaks=sum(len(h["peaks"]) > 1 for h in hours),
                      hours_with_reverse_bias=sum(bool(h["reverse_cells"]) for h in hours),
                      largest_loss_hour=worst)
        return result
    g = np.array([[c["acc_mean"] * irradiance_level for c in report["cells"]]])
    result, _, _ = evaluate(layout, bind(layout, names, g), ["single sky"], threads=threads)
    hour = result["hours"][0]
    hour.pop("timestamp")
    return dict(hour, irradiance_level_w_m2=irradiance_level)
