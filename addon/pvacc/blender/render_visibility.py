"""The scene as a render sees it (bpy glue).

A bake must model what renders, like Cycles' own bake: objects hidden in the
viewport (the eye or monitor icon) still render, so they still occlude and
their PV faces are still baked; modifiers count with their render settings
(an Array enabled for render only, a Subdivision's render levels); objects
disabled in renders, or in collections excluded or disabled for renders, are
left out.  The viewport's depsgraph (context.evaluated_depsgraph_get()) knows
only the viewport's rule, and Python cannot build a render depsgraph itself.
A render engine is handed one, so a minimal engine is registered for the
moment of one blocking render of the active view layer, reads the scene in
its render() callback, and is removed again; the scene's engine and camera
are restored, the render goes into a render slot of its own (the user's last
render is kept), nothing is drawn or written.  (Render handlers of other
add-ons do run.)
"""
import bpy

_ENGINE_ID = "PVACC_SCENE_READER"


def _reader_class(job):
    class PVACC_RE_scene_reader(bpy.types.RenderEngine):
        bl_idname = _ENGINE_ID
        bl_label = "pvacc scene reader (internal, during a bake)"
        bl_use_postprocess = False   # no compositing, no sequencer

        def render(self, depsgraph):
            if job["done"]:
                return
            job["done"] = True
            try:
                job["view_layer"] = depsgraph.view_layer.name
                job["result"] = job["read"](depsgraph)
            except BaseException as e:   # noqa: BLE001 - re-raised in the caller, not printed here
                job["error"] = e
    return PVACC_RE_scene_reader


class RenderVisibilityUnavailable(RuntimeError):
    pass


# The user's last render must survive: the read renders into a render slot of
# its own (made once, named, reused: Blender's API cannot remove slots), or,
# if there was no Render Result image, removes the one the read made.
_SLOT_NAME = "pvacc scene reader"


def _render_results():
    return [im for im in bpy.data.images if im.type == 'RENDER_RESULT']


def _spare_render_slot(results):
    if not results:
        return None
    slots = results[0].render_slots
    active = slots.active_index
    index = next((i for i, sl in enumerate(slots) if sl.name == _SLOT_NAME), None)
    if index is None:
        slots.new(name=_SLOT_NAME)
        index = len(slots) - 1
    slots.active_index = index
    return results[0], active


def _restore_render_results(before, slot):
    if slot is not None:
        image, active = slot
        image.render_slots.active_index = active
    names = {im.name for im in before}
    for im in _render_results():
        if im.name not in names:
            im.user_clear()   # the render pipeline holds a user of its own; without this
            bpy.data.images.remove(im)   # Blender prints an error on removal


def read_as_rendered(context, read):
    """Calls read(depsgraph) with the render-mode depsgraph of the active view
    layer and returns its result; read's exceptions propagate.  Raises
    RenderVisibilityUnavailable if Blender would not start the render (e.g. a
    render is already running)."""
    scene = context.scene
    job = {"read": read, "done": False, "result": None, "error": None}
    cls = _reader_class(job)
    bpy.utils.register_class(cls)
    saved = (scene.render.engine, scene.camera)
    camera = None
    results_before = _render_results()
    slot = _spare_render_slot(results_before)
    try:
        if scene.camera is None:
            # a render needs a camera, even one that draws nothing
            data = bpy.data.cameras.new("pvacc scene reader")
            camera = bpy.data.objects.new("pvacc scene reader", data)
            scene.camera = camera
        scene.render.engine = _ENGINE_ID
        try:
            bpy.ops.render.render(write_still=False, layer=context.view_layer.name)
        except RuntimeError as e:
            raise RenderVisibilityUnavailable(" ".join(str(e).split())) from None
    finally:
        scene.render.engine, scene.camera = saved
        if camera is not None:
            data = camera.data
            bpy.data.objects.remove(camera)
            bpy.data.cameras.remove(data)
        bpy.utils.unregister_class(cls)
        _restore_render_results(results_before, slot)
    if job["error"] is not None:
        raise job["error"]
    if not job["done"]:
        raise RenderVisibilityUnavailable("Blender did not render the view layer %r"
                                          % context.view_layer.name)
    return job["result"]
