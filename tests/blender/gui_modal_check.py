"""GUI check of the modal bake (needs a display, e.g. xvfb-run; run.sh does it when
xvfb-run is installed):

    xvfb-run -a blender --factory-startup --enable-event-simulate \
        blend_fixtures/well.blend -P tests/blender/gui_modal_check.py

1. Invoke the bake, press Esc while it runs: cancelled, nothing changed.
2. Invoke again and let it finish: results and images appear.
3. One undo step removes the whole bake again.
4. A weather bake: Esc while its hourly sun pass runs (after the points reach
   100 %) cancels it too, and nothing changed.
Exits 0 on success, 1 with a message otherwise (timers cannot raise into Blender)."""
import os
import sys

import bpy

sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(
    os.path.abspath(__file__)))), "addon"))
import pvacc  # noqa: E402
from pvacc.blender import bake, operators  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
_start_series = bake.BakeRun.start_series


def slow_start_series(run):
    """A sun pass long enough to press Esc in (the panel's 32 rays take ms)."""
    run.opts.series_rays = 400000
    return _start_series(run)

if not hasattr(bpy.types.Scene, "pvacc"):
    pvacc.register()

state = {"phase": "start", "ticks": 0}


def fail(msg):
    print("gui_modal_check: FAIL: %s" % msg, flush=True)
    os._exit(1)


def results():
    return [(r.object, r.cell, r.acc_mean) for r in bpy.context.scene.pvacc.results]


def images():
    return sorted(i.name for i in bpy.data.images)


def override():
    win = bpy.context.window_manager.windows[0]
    area = next((a for a in win.screen.areas if a.type == 'VIEW_3D'), win.screen.areas[0])
    return dict(window=win, screen=win.screen, area=area,
                region=next(r for r in area.regions if r.type == 'WINDOW'))


def press_esc():
    win = bpy.context.window_manager.windows[0]
    win.event_simulate(type='ESC', value='PRESS')
    win.event_simulate(type='ESC', value='RELEASE')


def check_cancelled(what, st):
    if operators.bake_running():
        fail("Esc did not stop %s" % what)
    if (results(), images()) != st["before"]:
        fail("Esc in %s changed data: %s" % (what, (results(), images())))


def invoke():
    with bpy.context.temp_override(**override()):
        r = bpy.ops.pvacc.bake('INVOKE_DEFAULT')
    if r != {'RUNNING_MODAL'}:
        fail("invoke returned %s" % r)


def tick():
    s = bpy.context.scene
    st = state
    st["ticks"] += 1
    if st["ticks"] > 3000:
        fail("timeout in phase %s" % st["phase"])
    if st["phase"] == "start":
        s.pvacc.quality = 'final'
        s.pvacc.texel_size = 1.0 / 512     # 262144 points: seconds of work
        st["before"] = (results(), images())
        invoke()
        st["phase"], st["t0"] = "cancel", st["ticks"]
        return 0.5
    if st["phase"] == "cancel":
        if not operators.bake_running():
            fail("the modal bake is not running")
        press_esc()
        st["phase"] = "cancelled"
        return 0.5
    if st["phase"] == "cancelled":
        check_cancelled("the modal bake", st)
        print("gui_modal_check: Esc cancelled the bake, nothing changed", flush=True)
        s.pvacc.texel_size = 1.0 / 128
        s.pvacc.quality = 'draft'
        invoke()
        st["phase"] = "running"
        return 0.1
    if st["phase"] == "running":
        if not results():
            return 0.1
        if not any(n.endswith(" Acc") for n in images()):
            fail("no Acc image after the bake: %s" % images())
        print("gui_modal_check: modal bake finished: %s" % results(), flush=True)
        with bpy.context.temp_override(**override()):
            bpy.ops.ed.undo()
        st["phase"] = "undone"
        return 0.5
    if st["phase"] == "undone":
        if (results(), images()) != st["before"]:
            fail("one undo did not restore the state before the bake: %s" % ((results(), images()),))
        print("gui_modal_check: one undo step removed the bake", flush=True)
        p = s.pvacc
        p.sky, p.weather_file, p.weather_period = 'weather', os.path.join(ROOT, "tests", "data", "chicago.epw"), 'month:7'
        p.quality, p.samples, p.texel_size = 'samples', 16, 1.0 / 32
        bake.BakeRun.start_series = slow_start_series
        invoke()
        st["phase"] = "sun pass"
        return 0.05
    if st["phase"] == "sun pass":
        if not operators.bake_running():
            fail("the weather bake ended before its sun pass could be cancelled")
        run = operators._running[0]._run
        if not run.series_running():
            return 0.05
        press_esc()
        st["phase"] = "sun pass cancelled"
        return 0.5
    if st["phase"] == "sun pass cancelled":
        check_cancelled("the sun pass", st)
        print("gui_modal_check: Esc in the weather bake's sun pass cancelled it, nothing changed", flush=True)
        print("gui_modal_check: OK", flush=True)
        os._exit(0)
    return 0.1


bpy.app.timers.register(tick, first_interval=1.0)
