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
import shutil
import subprocess
import sys

import bpy
import numpy as np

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


def pixels(path):
    image = bpy.data.images.load(path)
    rgb = np.array(image.pixels[:], dtype=np.float32).reshape(-1, 4)[:, :3]
    bpy.data.images.remove(image)
    return rgb


def capture_x_server(path):
    """The X server's own picture of the screen (xwd), when Blender's read-back
    of its framebuffer gives black (Blender 4.3 on Mesa's llvmpipe)."""
    if not (shutil.which("xwd") and shutil.which("xwdtopnm") and shutil.which("pnmtopng")):
        fail("Blender's screenshot %s is black and xwd/netpbm are missing to take it from the "
             "X server (apt-get install x11-apps netpbm)" % path)
    subprocess.run("xwd -root -silent | xwdtopnm 2>/dev/null | pnmtopng > '%s'" % path,
                   shell=True, check=True)


def shot(name):
    """Writes the screenshot and returns the share of its pixels in strong
    colour (the false colour of the baked faces; the UI is mostly grey)."""
    win, views = areas('VIEW_3D')
    path = os.path.join(OUT, name)
    with bpy.context.temp_override(**override(views[0])):
        bpy.ops.screen.screenshot(filepath=path)
    rgb = pixels(path)
    if rgb.max() == 0.0:
        print("gui_screenshots: Blender's screenshot is black here (%s): taken from the X server"
              % bpy.app.version_string, flush=True)
        capture_x_server(path)
        rgb = pixels(path)
    if rgb.std() < 0.02:
        fail("%s is a blank picture" % path)
    colourful = float(((rgb.max(axis=1) - rgb.min(axis=1)) > 0.1).mean())   # linear values
    print("gui_screenshots: wrote %s (%.1f %% of it in strong colour)" % (path, 100 * colourful), flush=True)
    return colourful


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
        if bpy.app.use_event_simulate:   # close the splash (4.x's Quick Setup) that a first start shows
            win = bpy.context.window_manager.windows[0]
            win.event_simulate(type='ESC', value='PRESS')
            win.event_simulate(type='ESC', value='RELEASE')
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
        st["colour_before"] = shot("gui_before.png")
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
        # the baked faces show in false colour at once: a large part of the view more in colour
        if shot("gui_after.png") < st["colour_before"] + 0.01:
            fail("the baked model shows no false colour in gui_after.png")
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
        if shot("gui_weather.png") < st["colour_before"] + 0.01:
            fail("the weather bake shows no false colour in gui_weather.png")
        st["phase"] = "done"
        print("gui_screenshots: OK (%d cells)" % len(s.pvacc.results), flush=True)
        os._exit(0)
    return 0.2


bpy.app.timers.register(tick, first_interval=1.5)
