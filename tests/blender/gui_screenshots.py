"""GUI states as a new user sees them, as screenshots (needs a display, e.g.
xvfb-run at 1600x1000; run.sh does it when xvfb-run is installed):

    xvfb-run -a -s "-screen 0 1600x1000x24" blender --factory-startup --enable-event-simulate \
        --window-geometry 0 0 1600 1000 blend_fixtures/dwelling.blend \
        -P tests/blender/gui_screenshots.py -- OUT_DIR

1. before the bake: the sidebar's PV Acc tab (screenshot before.png);
2. after a modal bake: the model in false colour, the overlay's legend and
   cell values, the results list (after.png); checked: the preview material
   is on the PV faces and the Solid views show textures;
3. the same house under June of a weather file (gui_weather.png): the panel's
   Weather section, the table, labels and legend in kWh/m2.
Exits 0 on success, 1 with a message otherwise."""
import os
import sys

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "addon"))
import pvacc  # noqa: E402
from pvacc.blender import bake, operators  # noqa: E402

if not hasattr(bpy.types.Scene, "pvacc"):
    pvacc.register()
OUT = sys.argv[sys.argv.index("--") + 1] if "--" in sys.argv else os.path.join(ROOT, "docs")
os.makedirs(OUT, exist_ok=True)
state = {"phase": "setup", "ticks": 0}


def fail(msg):
    print("gui_screenshots: FAIL: %s" % msg, flush=True)
    os._exit(1)


def areas(kind):
    win = bpy.context.window_manager.windows[0]
    return win, [a for a in win.screen.areas if a.type == kind]


def override(area):
    win = bpy.context.window_manager.windows[0]
    return dict(window=win, screen=win.screen, area=area,
                region=next(r for r in area.regions if r.type == 'WINDOW'))


def shot(name):
    win, views = areas('VIEW_3D')
    path = os.path.join(OUT, name)
    with bpy.context.temp_override(**override(views[0])):
        bpy.ops.screen.screenshot(filepath=path)
    print("gui_screenshots: wrote %s" % path, flush=True)


def tick():
    st = state
    st["ticks"] += 1
    if st["ticks"] > 2000:
        fail("timeout in phase %s" % st["phase"])
    s = bpy.context.scene
    if st["phase"] == "setup":
        _, views = areas('VIEW_3D')
        for a in views:
            a.spaces.active.show_region_ui = True
            ui = next(r for r in a.regions if r.type == 'UI')
            try:   # writable in newer Blenders; 4.3 has it read-only, 3.4 not at all
                ui.active_panel_category = "PV Acc"
                st["tab_set"] = True
            except (AttributeError, TypeError):
                st["tab_set"] = False
        _, props = areas('PROPERTIES')
        for a in props:
            a.spaces.active.context = 'RENDER'
        s.pvacc.quality = 'draft'
        st["phase"] = "tab"
        return 0.5
    if st["phase"] == "tab":
        # 3.4 has no API for the sidebar's tab: click it (needs --enable-event-simulate)
        win, views = areas('VIEW_3D')
        ui = next(r for r in views[0].regions if r.type == 'UI')
        if not st.get("tab_set") and bpy.app.use_event_simulate:
            x = ui.x + ui.width - 10            # the tabs' column at the region's right edge
            y = ui.y + ui.height - 118          # "PV Acc", below "Tool" and "View"
            win.event_simulate(type='MOUSEMOVE', value='NOTHING', x=x, y=y)
            win.event_simulate(type='LEFTMOUSE', value='PRESS', x=x, y=y)
            win.event_simulate(type='LEFTMOUSE', value='RELEASE', x=x, y=y)
        st["phase"] = "before"
        return 1.0
    if st["phase"] == "before":
        shot("gui_before.png")
        _, views = areas('VIEW_3D')
        with bpy.context.temp_override(**override(views[0])):
            if bpy.ops.pvacc.bake('INVOKE_DEFAULT') != {'RUNNING_MODAL'}:
                fail("the bake did not start")
        st["phase"] = "baking"
        return 0.2
    if st["phase"] == "baking":
        if operators.bake_running() or not len(s.pvacc.results):
            return 0.2
        roof = bpy.data.objects["Roof"]
        if bake.preview_material_name("Roof") not in roof.data.materials:
            fail("the preview material is not on the roof after the bake")
        _, views = areas('VIEW_3D')
        if any(a.spaces.active.shading.color_type != 'TEXTURE' for a in views):
            fail("the Solid view does not show textures")
        for a in views:
            a.tag_redraw()
        st["phase"] = "after"
        return 1.0
    if st["phase"] == "after":
        shot("gui_after.png")
        # the same house under a weather file's June: the panel, table and model in kWh/m2
        s.pvacc.sky = 'weather'
        s.pvacc.weather_file = os.path.join(ROOT, "tests", "data", "chicago.epw")
        s.pvacc.weather_period = 'month:6'
        _, views = areas('VIEW_3D')
        with bpy.context.temp_override(**override(views[0])):
            if bpy.ops.pvacc.bake('INVOKE_DEFAULT') != {'RUNNING_MODAL'}:
                fail("the weather bake did not start")
        st["phase"] = "weather baking"
        return 0.2
    if st["phase"] == "weather baking":
        if operators.bake_running() or not len(s.pvacc.results) or s.pvacc.results[0].irradiation_kwh_m2 < 0:
            return 0.2
        if s.pvacc.legend_unit != "kWh/m²":
            fail("the weather bake's legend is not in kWh/m2")
        _, views = areas('VIEW_3D')
        for a in views:
            a.tag_redraw()
        st["phase"] = "weather"
        return 1.0
    if st["phase"] == "weather":
        shot("gui_weather.png")
        st["phase"] = "done"
        print("gui_screenshots: OK (%d cells)" % len(s.pvacc.results), flush=True)
        os._exit(0)
    return 0.2


bpy.app.timers.register(tick, first_interval=1.5)
