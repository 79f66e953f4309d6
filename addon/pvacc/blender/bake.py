"""The bake, Blender side: gathers the evaluated scene with numpy
(foreach_get), runs the native job, and - only once everything succeeded -
writes images, materials and the results table.  Used by the operators and by
the headless CLI."""
import hashlib
import math
import os
import tempfile
import threading
import time

import bpy
import numpy as np

from ..core import charts, engine, falsecolor, geometry, irradiation, memory, mismatch, quality, skymap
from . import compat, render_visibility
from ..core.geometry import BakeInputError

ATTRIBUTE = "pv_cell"
IMAGE_PREFIX = "PVACC"
LEGEND_NAME = "PVACC Legend"


class BakeError(RuntimeError):
    """A bake that cannot run or failed; the message is one line, naming the
    object, face or value at fault."""


# ------------------------------------------------------------- mesh arrays

def _get(collection, attr, n, dtype, width=1):
    a = np.empty(n * width, dtype=dtype)
    if n:
        collection.foreach_get(attr, a)
    return a.reshape(-1, width) if width > 1 else a


def mesh_arrays(me):
    """Vertices (object space), loop triangles and polygons of a mesh, as numpy."""
    me.calc_loop_triangles()
    nv, nt = len(me.vertices), len(me.loop_triangles)
    return {
        "co": _get(me.vertices, "co", nv, np.float32, 3),
        "tri_verts": _get(me.loop_triangles, "vertices", nt, np.int32, 3),
        "tri_loops": _get(me.loop_triangles, "loops", nt, np.int32, 3),
        "tri_poly": _get(me.loop_triangles, "polygon_index", nt, np.int32),
    }


def face_cells(me):
    """The pv_cell value of every polygon (zeros without the attribute)."""
    n = len(me.polygons)
    attr = me.attributes.get(ATTRIBUTE)
    if attr is None or attr.domain != 'FACE' or attr.data_type != 'INT':
        return np.zeros(n, dtype=np.int32)
    return _get(attr.data, "value", n, np.int32)


def cell_attribute_problem(me):
    """Why a mesh's pv_cell attribute cannot mark PV cells (None if it can or
    if there is none)."""
    attr = me.attributes.get(ATTRIBUTE)
    if attr is None or (attr.domain == 'FACE' and attr.data_type == 'INT'):
        return None
    return ("its '%s' attribute is %s on the %s domain; PV cells are an INT attribute on faces "
            "(Mark as New Cell makes one)" % (ATTRIBUTE, attr.data_type, attr.domain))


def pick_uv_layer(me, name):
    if name:
        return me.uv_layers.get(name)
    for layer in me.uv_layers:
        if layer.active_render:
            return layer
    return me.uv_layers.active


def uv_array(layer, n_loops):
    return _get(layer.data, "uv", n_loops, np.float32, 2)


def matrix_np(m):
    return np.array([list(row) for row in m], dtype=np.float64)


def _has_modifiers(ob):
    return any(m.show_render for m in getattr(ob, "modifiers", ())) or \
        (ob.type == 'MESH' and ob.data.shape_keys is not None)


def _object_excluded(ob, opts):
    return ob.name in opts.excluded or bool(getattr(getattr(ob, "pvacc", None), "exclude", False))


# ----------------------------------------------------------------- gathering

class Prepared:
    pass


# Object types whose evaluated geometry is a mesh: all of them occlude.
OCCLUDER_TYPES = {'MESH', 'CURVE', 'SURFACE', 'FONT', 'META'}


def gather(context, opts):
    """Reads the scene as a render sees it (render visibility, render
    modifiers: the rule of Cycles' bake; see render_visibility).  Raises
    BakeError on bad input.  Changes nothing."""
    try:
        return render_visibility.read_as_rendered(
            context, lambda depsgraph: gather_depsgraph(depsgraph, context.scene, opts))
    except render_visibility.RenderVisibilityUnavailable as e:
        prepared = gather_depsgraph(context.evaluated_depsgraph_get(), context.scene, opts)
        prepared.notes.insert(0, "render visibility unavailable (%s): the viewport's visibility "
                                 "and modifiers were used" % e)
        return prepared


def gather_depsgraph(depsgraph, scene, opts):
    """Reads the objects of an evaluated depsgraph.

    Two passes over the depsgraph's instances: first the PV faces (which also
    tell how low the lowest PV point is), then the occluders, so that an
    occluder that cannot shade any PV face is left out before its mesh is read.
    Everything left out that could have been meant to count gets a note.
    """
    plans = []
    pv_seen = set()
    notes = []
    budget = memory.environment_override() or memory.available_bytes()
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type != 'MESH':
            continue
        orig = ob.original
        if orig.name in pv_seen:
            continue
        problem = cell_attribute_problem(ob.data)
        if problem:
            pv_seen.add(orig.name)
            notes.append("object %r: not PV: %s" % (orig.name, problem))
            continue
        if ob.data.attributes.get(ATTRIBUTE) is None:
            continue
        if inst.is_instance:
            pv_seen.add(orig.name)
            notes.append("object %r instanced by %r: PV faces of instances are not baked (make "
                         "the instances real to bake them); it still occludes"
                         % (orig.name, inst.parent.original.name if inst.parent else "?"))
            continue
        pv_seen.add(orig.name)
        # PV faces are baked even on objects excluded as occluders
        plan = _plan_pv_object(ob, orig, inst.matrix_world, opts, budget)
        if plan is not None:
            plans.append(plan)
            if budget is not None:
                budget = max(budget - plan.memory_needed, 0)
    for ob in scene.objects:
        if ob.type == 'MESH' and ob.name not in pv_seen and ob.data.attributes.get(ATTRIBUTE) is not None:
            notes.append("object %r: not baked: %s" % (
                ob.name, "disabled in renders" if ob.hide_render else
                "not rendered (its collection is excluded or disabled in renders)"))
    if not plans:
        why = "".join("; " + n for n in notes)
        raise BakeError("no PV faces: mark faces with the '%s' face attribute "
                        "(Mark as New Cell) on a renderable mesh object%s" % (ATTRIBUTE, why))
    # Over a black ground no ray that carries light goes down (directions below
    # the horizon have zero radiance and are never traced): an occluder wholly
    # below the lowest PV point cannot shade any PV face.
    lowest = min(float(p.positions[:, 2].min()) for p in plans if len(p.positions))
    floor = lowest - 1e-9 * max(1.0, abs(lowest)) if opts.albedo == 0 else -math.inf

    meshes = {}       # key -> dict(name, co, tris)
    aliases = {}      # object key -> content key, for geometry read once already
    instances = []    # (key, matrix, label)
    included, excluded, instance_labels, culled = [], [], [], []
    hidden = []       # objects left out because they are not visible or not renderable
    direct = set()    # originals met as themselves (not as instances)
    for inst in depsgraph.object_instances:
        ob = inst.object
        if ob.type not in OCCLUDER_TYPES:
            continue
        orig = ob.original
        parent = inst.parent.original if inst.is_instance and inst.parent else None
        if parent is not None and parent.name == orig.name:
            continue  # a curve's or text's own evaluated mesh, met again as an instance of itself
        label = orig.name if not inst.is_instance else "%s (instanced by %s)" % (
            orig.name, parent.name if parent else "?")
        if not inst.is_instance:
            direct.add(orig.name)
        if orig.hide_render or (parent is not None and parent.hide_render):
            hidden.append(label)
            continue
        if _object_excluded(orig, opts) or (parent is not None and _object_excluded(parent, opts)):
            excluded.append(label)
            continue
        matrix = matrix_np(inst.matrix_world)
        if _top(ob, matrix) < floor:
            culled.append(label)
            continue
        key = _add_occluder(inst, ob, orig, meshes, aliases)
        if key is None:  # no faces: nothing to shade with
            culled.append(label)
            continue
        instances.append((key, matrix, label))
        (instance_labels if inst.is_instance else included).append(label)

    # not rendered (the render depsgraph leaves them out): disabled in renders
    # or in an excluded collection; instancers (vertex/face instancing) are
    # not rendered themselves and need no note
    for ob in scene.objects:
        if ob.type in OCCLUDER_TYPES and ob.name not in direct and ob.instance_type in ('NONE', 'COLLECTION'):
            hidden.append(ob.name)
    if hidden:
        notes.append("not rendered, so left out: %s (disabled in renders, or in a collection "
                     "excluded or disabled in renders)" % ", ".join(repr(n) for n in sorted(set(hidden))))
    p = Prepared()
    p.notes = notes
    p.plans, p.meshes, p.instances = plans, meshes, instances
    p.included, p.excluded, p.instanced = included, excluded, instance_labels
    p.culled = culled
    p.hidden = hidden
    return p


def _top(ob, matrix):
    """Highest world z of the evaluated object's bounding box."""
    corners = np.array([tuple(c) for c in ob.bound_box], dtype=np.float64)
    return float((corners @ matrix[2, :3] + matrix[2, 3]).max())


def _add_occluder(inst, ob, orig, meshes, aliases):
    """Stores the occluder's evaluated mesh once and returns its key (None if it
    has no triangles).  Linked duplicates without modifiers share their mesh
    data; anything else (modifiers, curves, instances) is keyed by its content,
    so identical evaluated geometry is still stored once."""
    if not inst.is_instance and ob.type == 'MESH' and not _has_modifiers(orig):
        name_key = ("data", orig.data.name)
    else:
        name_key = ("object", orig.name, inst.is_instance)
    if name_key in aliases:
        return aliases[name_key]
    try:
        me = ob.to_mesh()
    except RuntimeError:
        me = None
    if me is None:
        aliases[name_key] = None
        return None
    try:
        arr = mesh_arrays(me)
        co, tris = arr["co"], arr["tri_verts"].astype(np.uint32)
        geometry.check_vertices(orig.name, co.astype(np.float64))
    except BakeInputError as e:
        raise BakeError(str(e)) from None
    finally:
        ob.to_mesh_clear()
    if not len(tris):
        aliases[name_key] = None
        return None
    content = ("content", hashlib.blake2b(co.tobytes() + tris.tobytes(), digest_size=16).hexdigest())
    if content not in meshes:
        meshes[content] = {"name": orig.name, "co": co, "tris": tris}
    # meshes whose data may change per object (modifiers) are read per object;
    # repeated instances of one object reuse the first reading
    if name_key[0] == "data" or inst.is_instance:
        aliases[name_key] = content
    return content


def _plan_pv_object(ob, orig, matrix_world, opts, memory_budget=None):
    me = ob.to_mesh()
    try:
        cells = face_cells(me)
        if not (cells > 0).any():
            if (cells < 0).any():
                f = int(np.flatnonzero(cells < 0)[0])
                raise BakeError("object %r: face %d has %s %d (must be 0 or positive)"
                                % (orig.name, f, ATTRIBUTE, cells[f]))
            return None
        arr = mesh_arrays(me)
        m = matrix_np(matrix_world)
        co = arr["co"].astype(np.float64)
        geometry.check_vertices(orig.name, co)   # as the user typed them, before the transform
        world = co @ m[:3, :3].T + m[:3, 3]
        tv, tl = arr["tri_verts"], arr["tri_loops"]
        if np.linalg.det(m[:3, :3]) < 0:   # mirrored: keep the front faces in front
            tv, tl = tv[:, [0, 2, 1]], tl[:, [0, 2, 1]]
        layer = pick_uv_layer(me, opts.uv_map)
        uv = None if layer is None else uv_array(layer, len(me.loops))
        uv_name = layer.name if layer is not None else opts.uv_map
        if np.isfinite(co).all() and not np.isfinite(world).all():
            raise BakeError("object %r: its transform makes vertices non-finite" % orig.name)
        plan = geometry.plan_object(orig.name, world, tv, tl, arr["tri_poly"], cells, uv,
                                    uv_name, opts.texel_size, margin=opts.margin,
                                    max_side=opts.max_image_side, memory_budget=memory_budget)
        return plan
    except BakeInputError as e:
        mods = [m.name for m in orig.modifiers if m.show_render]
        hint = ""
        if mods and "face" in str(e):
            hint = " (face numbers are those of the mesh after its modifiers: %s)" % ", ".join(mods)
            if "overlapping UVs" in str(e):
                hint += ("; modifiers that copy faces (Array, Mirror, Solidify) copy their UVs too: "
                         "offset the copies' UVs or apply the modifier and unwrap")
        raise BakeError(str(e) + hint) from None
    finally:
        ob.to_mesh_clear()


def sky_map(path):
    """An equirectangular image file (EXR, HDR, PNG, ...) read with Blender's own
    image loader as pvacc's radiance map (core/skymap.py); leaves no image
    datablock behind."""
    try:
        img = bpy.data.images.load(path, check_existing=False)
    except RuntimeError as e:
        raise BakeError("sky map %r: Blender cannot read it (%s)" % (path, e)) from None
    try:
        w, h = img.size[:]
        if w < 2 or h < 2:
            raise BakeError("sky map %r: %d x %d pixels is not an image to bake with" % (path, w, h))
        px = np.empty(w * h * img.channels, np.float32)
        img.pixels.foreach_get(px)
        rgb = px.reshape(h, w, img.channels)
        if img.channels < 3:
            rgb = np.repeat(rgb[..., :1], 3, axis=-1)
        if not img.is_float and img.colorspace_settings.name == 'sRGB':
            rgb = skymap.srgb_to_linear(rgb)   # 8-bit pixels come as stored, encoded
        return skymap.to_pvacc_map(skymap.luminance(rgb))
    finally:
        bpy.data.images.remove(img)


def world_map(name, width=720, samples=4):
    """A World of the file rendered by Cycles to an equirectangular map (a
    panoramic camera at the origin, turned so that the render is laid out as
    Blender's Environment Texture lays out an image: docs/annual.md) and read
    as sky_map() reads an image.  The scene, camera and temporary EXR go
    again, the World is left as it was; Blender's Render Result image stays
    (it cannot be removed while it exists; any render leaves it)."""
    world = bpy.data.worlds.get(name)
    if world is None:
        raise BakeError("sky world %r: no World of that name in this file (%s)"
                        % (name, ", ".join(sorted(w.name for w in bpy.data.worlds)) or "none"))
    scene = bpy.data.scenes.new("pvacc world render")
    camera_data = bpy.data.cameras.new("pvacc world camera")
    camera = bpy.data.objects.new("pvacc world camera", camera_data)
    fd, path = tempfile.mkstemp(prefix="pvacc_world_", suffix=".exr")
    os.close(fd)
    sampling = getattr(getattr(world, "cycles", None), "sampling_method", None)
    try:
        if sampling is not None:  # camera rays see the world directly: no importance map to build
            world.cycles.sampling_method = 'NONE'
        scene.world = world
        scene.render.engine = 'CYCLES'
        scene.cycles.device = 'CPU'
        scene.cycles.samples = samples
        scene.cycles.use_denoising = False
        scene.cycles.filter_width = 0.01          # each pixel its own directions, no blur across pixels
        scene.render.resolution_x, scene.render.resolution_y = width, width // 2
        scene.render.resolution_percentage = 100
        scene.render.film_transparent = False
        scene.render.image_settings.file_format = 'OPEN_EXR'
        scene.render.image_settings.color_depth = '32'
        scene.render.filepath = path
        compat.set_equirectangular(camera_data)
        camera.rotation_euler = (math.pi / 2, 0.0, -math.pi / 2)
        scene.collection.objects.link(camera)
        scene.camera = camera
        bpy.ops.render.render(write_still=True, scene=scene.name)
        return sky_map(path)
    except RuntimeError as e:
        raise BakeError("sky world %r: Cycles could not render it (%s)" % (name, e)) from None
    finally:
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(camera_data)
        bpy.data.scenes.remove(scene)
        if sampling is not None:
            world.cycles.sampling_method = sampling
        if os.path.exists(path):
            os.remove(path)


# The last weather period's sky, kept for the next bake: a designer who bakes
# again against the same file, period and albedo does not pay for building it
# again (under a second for a year; a new session reads it from the disk cache,
# weather_sky_cache_path).  It lives in a context of its own, which outlives
# every job that uses the sky (a committed sky is immutable and may be shared,
# pvacc.h); only one bake runs at a time.
_weather_cache = {}


_weather_pending = {}


def prefetch_weather_sky(opts):
    """Starts building a weather bake's sky in a thread (the library call
    releases the GIL) while the caller reads the scene: the build and the
    reading overlap.  weather_sky() waits for it (and, if it failed, meets
    the same error itself)."""
    if not opts.weather or _weather_pending.get("thread") is not None:
        return

    def work():
        try:
            weather_sky(opts.weather, opts.period, opts.albedo, _from_prefetch=True)
        except BaseException:  # noqa: BLE001  (weather_sky() on the main thread meets it again)
            pass
    _weather_pending.clear()
    _weather_pending["thread"] = threading.Thread(target=work, name="pvacc weather sky", daemon=True)
    _weather_pending["thread"].start()


def weather_sky_cache_path(path, period, albedo):
    """Where a period's weather sky is kept between sessions (pvacc_sky_write_weather):
    $PVACC_CACHE_DIR (empty: no cache), else $XDG_CACHE_HOME/pvacc or
    ~/.cache/pvacc; the name holds the file's content hash, the period, the
    albedo and the library build (its size and time), so that no stale sky
    is ever read."""
    root = os.environ.get("PVACC_CACHE_DIR")
    if root == "":
        return None
    if root is None:
        base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
        root = os.path.join(base, "pvacc")
    with open(path, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()[:24]
    lib = os.stat(engine.find_library())
    build = hashlib.sha256(("%s %d %d %r" % (engine.version(), lib.st_size, lib.st_mtime_ns, float(albedo))
                            ).encode()).hexdigest()[:12]
    return os.path.join(root, "weather-sky-%s-%s-albedo%.6g-%s.bin" % (digest, period.replace(":", ""), float(albedo),
                                                                         build))


def _kept_or_built_sky(ctx, weather, first, count, albedo, cache):
    """The period's sky read from the cache file if it is there and sound, else
    built (and written there for the next session; a cache that cannot be
    written is no error)."""
    if cache and os.path.isfile(cache):
        try:
            sky = engine.WeatherSky.read(ctx, cache)
            if sky.info["hour_count"] == count:
                return sky
            sky.close()
        except engine.PvaccError:
            pass   # damaged or foreign: built again below, and the file replaced
    sky = engine.WeatherSky(ctx, weather, first, count, albedo=albedo)  # copies what it needs
    if cache:
        tmp = "%s.%d.tmp" % (cache, os.getpid())
        try:
            os.makedirs(os.path.dirname(cache), exist_ok=True)
            sky.write(tmp)
            os.replace(tmp, cache)
        except (OSError, engine.PvaccError):
            if os.path.exists(tmp):
                os.remove(tmp)
    return sky


def weather_sky(path, period, albedo, _from_prefetch=False):
    """(weather info, hours, (first, count), WeatherSky) for a file's period."""
    if not _from_prefetch and _weather_pending.get("thread") is not None:
        _weather_pending["thread"].join()
        _weather_pending.clear()   # a failed prefetch is simply tried again below, reporting its error
    st = os.stat(path)
    key = (os.path.abspath(path), st.st_mtime_ns, st.st_size, period, float(albedo))
    if _weather_cache.get("key") != key:
        forget_weather_sky()
        ctx = engine.Context()
        try:
            weather = engine.Weather(ctx, path)
            try:
                hours = weather.hours()
                first, count = irradiation.period_records(hours["month"], period)
                sky = _kept_or_built_sky(ctx, weather, first, count, albedo,
                                         weather_sky_cache_path(path, period, albedo))
            finally:
                weather.close()
        except BaseException:
            ctx.close()
            raise
        _weather_cache.update(key=key, value=(weather.info, hours, (first, count), sky, ctx))
    info, hours, span, sky, _ = _weather_cache["value"]
    return info, hours, span, sky


def forget_weather_sky():
    """Drops the kept weather sky (tests, benchmarks of a first bake)."""
    pending = _weather_pending.get("thread")
    if pending is not None and pending is not threading.current_thread():
        pending.join()
        _weather_pending.clear()
    old = _weather_cache.pop("value", None)
    _weather_cache.clear()
    if old is not None:
        old[3].close()
        old[4].close()


# -------------------------------------------------------------------- running

class BakeRun:
    """One bake: the native scene, sky and job built from a Prepared scene.
    one_shot: the add-on's own bakes, whose prepared scene serves this run
    only, free what they no longer need as they go: the plans' arrays that
    only the job needs (ObjectPlan.JOB_INPUTS) as they are assembled (the job
    copies them), and the native job and scene once results() has read them,
    before the images are made."""

    def __init__(self, prepared, opts, one_shot=False):
        self.prepared, self.opts, self.one_shot = prepared, opts, one_shot
        self.t0 = time.perf_counter()
        try:
            self.ctx = engine.Context()
            self.scene = engine.Scene(self.ctx, occluder_bounds=opts.occluder_bounds)
            ids = {}
            for key, m in prepared.meshes.items():
                ids[key] = self.scene.add_mesh(m["name"], m["co"], m["tris"])
            for key, mat, _ in prepared.instances:
                self.scene.add_instance(ids[key], mat)
            self.scene.commit()
            if opts.weather:
                cached = weather_sky(opts.weather, opts.period, opts.albedo)
                self.weather_info, self.weather_hours, self.period, self.sky = cached
                self.sky_is_shared = True
            else:
                radiance_map, kind = None, opts.sky
                if opts.sky.startswith("map:"):
                    radiance_map = sky_map(opts.sky[4:])
                elif opts.sky.startswith("world:"):
                    radiance_map, kind = world_map(opts.sky[6:]), "map:" + opts.sky
                self.sky = engine.Sky(self.ctx, kind, opts.sun_altitude, opts.sun_azimuth,
                                      opts.albedo, opts.sun_beam_ratio if opts.sun_beam else 0.0,
                                      radiance_map=radiance_map)
            arrays, self.keys = geometry.assemble_points(prepared.plans, release_job_inputs=one_shot)
            self.settings = opts.settings()
            self.job = engine.Job(self.ctx, self.scene, self.sky, arrays["positions"],
                                  arrays["normals"], arrays["weights"], arrays["cells"],
                                  len(self.keys), arrays["sizes"], self.settings)
            self.job.set_point_footprints(arrays["footprint_first"], arrays["footprint_triangles"])
            # the job has its own copies: what the results need is kept, the rest freed for the bake
            self.arrays = arrays = {k: arrays[k] for k in ("weights", "cells", "texel_groups")}
            if opts.pooled_stderr:
                self.job.set_stderr_pooling(True)
            self.job.set_batches(opts.batch_count())
            pair_factor = opts.pair_factor()   # the presets' default (quality.PAIR_FACTOR) or --paired-tiles
            if pair_factor:
                self.job.set_paired_tiles(pair_factor)
                # a texel's parts (cut by a face edge) stay unpaired: its error bar counts no covariance
                _, group, size = np.unique(arrays["texel_groups"], return_inverse=True, return_counts=True)
                self.job.set_point_pairing(size[group] == 1)
            self.job.set_extreme_budget(opts.extreme_budget)
            if opts.weather:
                self.job.enable_cell_tallies()
            s = self.settings.struct
            if s.target_stderr > 0 and self.settings.cell_target_stderr and len(arrays["cells"]):
                self.job.set_point_targets(quality.point_targets(
                    arrays["weights"], arrays["cells"], len(self.keys), s.target_stderr,
                    self.settings.cell_target_stderr, texel_groups=arrays["texel_groups"]))
                if pair_factor:   # the tiles' covariance kept within each cell's target
                    self.job.set_cell_targets(np.full(len(self.keys), self.settings.cell_target_stderr))
        except engine.PvaccError as e:
            raise BakeError(str(e)) from None
        self.cancelled = False

    def start(self):
        try:
            self.job.start()
        except engine.PvaccError as e:
            raise BakeError(str(e)) from None

    def progress(self):
        return self.job.progress()

    def cancel(self):
        self.cancelled = True
        self.job.cancel()

    def wait(self):
        try:
            self.job.wait()
        except engine.CancelledError:
            raise
        except engine.PvaccError as e:
            raise BakeError(str(e)) from None

    def start_series(self):
        """Weather bakes, after the job: the per-hour sun pass in a thread (the
        library call releases the GIL), so that a modal operator keeps drawing
        and Esc (cancel()) stops it.  Returns False if there is none to run."""
        if not self.opts.weather or getattr(self, "_series_thread", None) is not None:
            return False
        self._series = self._series_error = None

        def work():
            try:
                t0 = time.perf_counter()
                self._series = self.job.cell_suns(self.opts.series_rays)
                self._series_seconds = time.perf_counter() - t0
            except BaseException as e:  # noqa: BLE001  (re-raised in results())
                self._series_error = e
        self._series_thread = threading.Thread(target=work, name="pvacc sun pass", daemon=True)
        self._series_thread.start()
        return True

    def series_started(self):
        return getattr(self, "_series_thread", None) is not None

    def series_running(self):
        t = getattr(self, "_series_thread", None)
        return t is not None and t.is_alive()

    def _join_series(self):
        t = getattr(self, "_series_thread", None)
        if t is not None:
            t.join()

    def close(self):
        self._close_native()  # joins a cancelled sun pass first: it stops within a batch of rays
        ctx = getattr(self, "ctx", None)
        if ctx is not None:
            ctx.close()

    def results(self):
        """After a successful wait: the report and the image arrays (nothing is
        written to Blender here)."""
        prep = self.prepared
        pts = self.job.point_results()
        cells = self.job.cell_results()
        stats = self.job.stats()
        refinement = self.job.cell_extreme_refinement()
        pooling, batches, scene_info = self.job.stderr_pooling(), self.job.batches(), self._scene_info()
        weather = self._weather_job_data() if self.opts.weather else None
        if self.one_shot:  # all read: the job's and the scene's memory is not needed for the images
            self._close_native()
        faces, area = geometry.cell_geometry(prep.plans, self.keys)
        centres = geometry.cell_centres(prep.plans, self.keys)
        mad_corrected = mismatch.mad_g_noise_corrected(
            [c["mad_g"] for c in cells], pts["acc_stderr"], self.arrays["weights"], self.arrays["cells"],
            len(self.keys), [c["acc_mean"] for c in cells])
        rows = []
        for i, (obj, cell) in enumerate(self.keys):
            c = cells[i]
            rows.append({"object": obj, "cell": cell, "faces": int(faces[i]),
                         "area": float(area[i]), "acc_mean": c["acc_mean"],
                         "acc_mean_stderr": c["acc_mean_stderr"], "acc_min": c["acc_min"],
                         "acc_max": c["acc_max"], "acc_min_over_max": c["acc_min_over_max"],
                         "acc_min_stderr": c["acc_min_stderr"], "acc_max_stderr": c["acc_max_stderr"],
                         "extreme_refinement": int(refinement[i]),
                         "mad_g": c["mad_g"], "mad_g_noise_corrected": float(mad_corrected[i]),
                         "sf_mean": c["sf_mean"],
                         "sf_mean_stderr": c["sf_mean_stderr"], "points": c["point_count"],
                         "centre": [float(x) for x in centres[i]]})
        images = []
        offset = 0
        for plan in prep.plans:
            n = len(plan.texel)
            acc = pts["acc"][offset:offset + n]
            offset += n
            img, written = geometry.texel_image(plan, acc)
            images.append({"object": plan.name, "uv_map": plan.uv_name, "acc": img,
                           "written": written, "colour": falsecolor.false_colour(img),
                           "width": plan.width, "height": plan.height})
        texels = int(sum(len(p.covered) for p in prep.plans))
        # points beyond one per texel: texels that face edges cut into fragments
        extra = int(sum(len(p.texel) for p in prep.plans)) - texels
        report = {
            "sky": self.opts.sky_description(),
            "samples": dict(self.settings.describe(),
                            hemisphere_samples=stats["hemisphere_samples"],
                            mean_per_point=(stats["hemisphere_samples"] / max(stats["points"], 1)),
                            stderr_pooling=dict(pooling, enabled=bool(self.opts.pooled_stderr)),
                            batches=batches,
                            paired_tiles=int(self.opts.pair_factor()),
                            extreme_budget=float(self.opts.extreme_budget)),
            "rays_traced": stats["sky_rays"] + stats["ground_rays"] + stats["sun_rays"],
            "rays": {k: stats[k] for k in ("sky_rays", "ground_rays", "sun_rays",
                                           "skipped_samples")},
            "seconds": time.perf_counter() - self.t0,
            "job_seconds": stats["seconds"],
            "texel_size": self.opts.texel_size,
            "modelled": {
                "objects_included": sorted(set(prep.included)),
                "instances_included": prep.instanced,
                "objects_excluded": sorted(set(prep.excluded)),
                "objects_unable_to_shade": sorted(set(prep.culled)),
                "objects_hidden": sorted(set(getattr(prep, "hidden", ()))),
                "notes": list(getattr(prep, "notes", ())),
                "pv_objects": [p.name for p in prep.plans],
                "texels_traced": texels,
                "extra_points": extra,
                "points": int(stats["points"]),
                "images": [{"object": im["object"], "uv_map": im["uv_map"],
                            "width": im["width"], "height": im["height"]} for im in images],
                "scene": scene_info,
            },
            "library": engine.version(),
            "embree_runtime": self.ctx.embree_version(),
            "cells": rows,
        }
        if weather is not None:
            self._add_irradiation(report, images, cells, weather)
        return report, images

    def _close_native(self):
        """Frees the native job and scene (and the sky, unless it is the shared
        weather sky), after the sun pass's thread; each only once."""
        self._join_series()
        for name in ("job", "scene") if getattr(self, "sky_is_shared", False) else ("job", "sky", "scene"):
            obj = getattr(self, name, None)
            if obj is not None:
                obj.close()
                setattr(self, name, None)

    def _weather_job_data(self):
        """Weather bakes: what the irradiation needs from the job: the hourly
        sun pass (run here unless it ran in a thread), the cell tallies and
        the points' open values."""
        if getattr(self, "_series_thread", None) is None:  # not run in a thread (CLI): run it here
            t0 = time.perf_counter()
            sun_mean, sun_err = self.job.cell_suns(self.opts.series_rays)
            series_seconds = time.perf_counter() - t0
        else:
            self._join_series()
            if self._series_error is not None:
                raise self._series_error
            (sun_mean, sun_err), series_seconds = self._series, self._series_seconds
        return {"sun_mean": sun_mean, "sun_err": sun_err, "series_seconds": series_seconds,
                "tallies": self.job.cell_tallies(), "open": self.job.point_open_accessibility()}

    def _add_irradiation(self, report, images, cells, weather):
        """Weather bakes: the period's irradiation per texel (images) and per
        cell (period, monthly, hourly), DESIGN.md 6.1."""
        opts, sky, hours = self.opts, self.sky, self.weather_hours
        first, count = self.period
        href = sky.info["reference_wh_m2"]
        sun_mean, sun_err, series_seconds = weather["sun_mean"], weather["sun_err"], weather["series_seconds"]
        hourly = irradiation.hourly_irradiance(weather["tallies"], sky.patch_shares(),
                                               sky.sun_hours(), href, sun_mean)
        months = hours["month"][first:first + count]
        monthly = irradiation.monthly_kwh(hourly, months)
        a = self.arrays
        open_acc = irradiation.cell_open(weather["open"], a["weights"], a["cells"], len(self.keys))
        sel = slice(first, first + count)
        info = self.weather_info
        report["weather"] = {
            "file": os.path.abspath(opts.weather), "location": info["location"],
            "latitude": info["latitude"], "longitude": info["longitude"],
            "time_zone": info["time_zone"], "elevation": info["elevation"], "period": opts.period,
            "hours": int(count),
            "ghi_kwh_m2": float(hours["ghi"][sel].sum() / 1000),
            "dhi_kwh_m2": float(hours["dhi"][sel].sum() / 1000),
            "dni_kwh_m2": float(hours["dni"][sel].sum() / 1000),
            "h_ref_kwh_m2": href / 1000,
            "sun_hours": int(sky.info["sun_count"]),
            "series_rays_per_cell_and_hour": int(opts.series_rays),
            "series_seconds": series_seconds,
        }
        for i, row in enumerate(report["cells"]):
            c = cells[i]
            # the period's total is the hourly series' sum (so months add up to it); its error:
            # the bake's (which covers the diffuse part) and the sun pass's, in quadrature
            total = float(hourly[i].sum() / 1000)
            sun_var = float((sun_err[i] ** 2).sum()) * (href / 1000) ** 2
            err = float(np.sqrt((c["acc_mean_stderr"] * href / 1000) ** 2 + sun_var))
            h_open = float(open_acc[i] * href / 1000)
            row.update(irradiation_kwh_m2=total, irradiation_kwh_m2_stderr=err,
                       irradiation_open_kwh_m2=h_open,
                       sf_period=total / h_open if h_open > 0 else 1.0,
                       monthly_kwh_m2=[float(v) for v in monthly[i]],
                       acc_mean=total * 1000 / href, acc_mean_stderr=err * 1000 / href)
        top = falsecolor.nice_maximum(max([float(np.max(im["acc"][..., 0][im["written"]], initial=0))
                                           for im in images] + [1e-9]) * href / 1000)
        for im in images:
            irr = im["acc"].copy()
            irr[..., :3] *= href / 1000
            im["irradiation"] = irr
            im["irradiation_colour"] = falsecolor.false_colour(irr, 0.0, top)
        report["irradiation_legend_max_kwh_m2"] = top
        # not part of the JSON (keys with a leading underscore are private): the hourly
        # series for --hourly and the monthly charts
        report["_series"] = {
            "stamps": irradiation.timestamps(hours["year"][sel], hours["month"][sel], hours["day"][sel],
                                             hours["hour"][sel], info["time_zone"]),
            "names": ["%s:%s" % (r["object"], r["cell"]) for r in report["cells"]],
            "w_m2": hourly,
        }

    def _scene_info(self):
        info = self.scene.info()
        return {k: info[k] for k in ("mesh_count", "instance_count", "flattened_instance_count",
                                      "embree_instance_count", "stored_triangle_count",
                                      "world_triangle_count", "embree_bytes")}


def run_sync(context, opts, progress=None, poll_seconds=0.25):
    """Gathers, bakes and returns (report, images) without touching Blender data.
    progress(done, total) is called while the job runs; if it returns False the
    job is cancelled (raises engine.CancelledError)."""
    opts.validate()
    prefetch_weather_sky(opts)   # builds while the scene is read
    prepared = gather(context, opts)
    run = BakeRun(prepared, opts, one_shot=True)
    try:
        run.start()
        started = time.perf_counter()
        while True:
            done, total = run.progress()
            if progress is not None and progress(done, total) is False:
                run.cancel()
                break
            if done >= total:
                break
            # a tenth of the time so far: a short bake is not kept waiting
            # for a poll (doubling pauses once added up to 100 % to the wall
            # time of a 0.13 s job), a long one is not polled needlessly
            time.sleep(min(poll_seconds, max(0.002, 0.1 * (time.perf_counter() - started))))
        run.wait()
        if run.cancelled:
            raise engine.CancelledError("bake cancelled")
        return run.results()
    finally:
        run.close()


# -------------------------------------------------------------------- writing

MAX_NAME_BYTES = 63   # Blender's limit for datablock names (UTF-8 bytes)


def datablock_name(base, suffix=""):
    """base + suffix within Blender's name limit.  A base that does not fit
    is cut and keeps a short hash of the whole name, so two long object names
    with a common start still get two names, and the same object always gets
    the same one (no duplicate on the next bake)."""
    name = base + suffix
    if len(name.encode()) <= MAX_NAME_BYTES:
        return name
    tag = "~" + hashlib.blake2b(base.encode(), digest_size=3).hexdigest()
    room = MAX_NAME_BYTES - len((tag + suffix).encode())
    cut = base.encode()[:room].decode(errors="ignore")
    return cut + tag + suffix


def image_names(obj_name, uv_name):
    base = "%s %s %s" % (IMAGE_PREFIX, obj_name, uv_name)
    return datablock_name(base, " Acc"), datablock_name(base, " Colour")


def preview_material_name(obj_name):
    return datablock_name("PVACC Preview %s" % obj_name)


def _swap_image(name, width, height, pixels, is_float, colorspace):
    """Writes pixels into image `name`: a new datablock that takes over the
    users of an existing one (so materials keep working)."""
    old = bpy.data.images.get(name)
    new = bpy.data.images.new(name + ".pvacc_tmp", width, height, alpha=True,
                              float_buffer=is_float)
    new.colorspace_settings.name = colorspace
    new.pixels.foreach_set(np.ascontiguousarray(pixels, dtype=np.float32).ravel())
    new.file_format = 'OPEN_EXR' if is_float else 'PNG'
    new.update()
    new.pack()
    if old is not None:
        old.user_remap(new)
        bpy.data.images.remove(old)
    new.name = name
    new.use_fake_user = True  # results survive save/load even before anything uses them
    return new


def preview_material(obj_name, uv_name, colour_image):
    name = preview_material_name(obj_name)
    mat = bpy.data.materials.get(name) or bpy.data.materials.new(name)
    mat.use_fake_user = True
    nt = compat.use_material_nodes(mat)
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.location = (400, 0)
    emit = nt.nodes.new("ShaderNodeEmission")
    emit.location = (200, 0)
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.location = (-100, 0)
    tex.image = colour_image
    tex.interpolation = 'Closest'
    uvn = nt.nodes.new("ShaderNodeUVMap")
    uvn.location = (-300, 0)
    uvn.uv_map = uv_name
    nt.nodes.active = tex   # what Solid mode's Texture colour shows
    nt.links.new(uvn.outputs["UV"], tex.inputs["Vector"])
    nt.links.new(tex.outputs["Color"], emit.inputs["Color"])
    nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    return mat


def assign_preview(ob):
    """Puts the object's preview material on its PV faces; False if it has none
    (not baked yet)."""
    mat = bpy.data.materials.get(preview_material_name(ob.name))
    if mat is None or ob.type != 'MESH':
        return False
    me = ob.data
    idx = _get(me.polygons, "material_index", len(me.polygons), np.int32)
    if mat.name not in me.materials:
        # the other faces must look as before: without slots they have no
        # material (keep an empty slot for them); an index past the last slot
        # shows the last slot's material (pin it there)
        if not len(me.materials):
            me.materials.append(None)
        idx = np.minimum(idx, len(me.materials) - 1)
        me.materials.append(mat)
    slot = list(me.materials).index(mat)
    idx[face_cells(me) > 0] = slot
    me.polygons.foreach_set("material_index", idx)
    me.update()
    return True


def show_textures_in_solid_views(context):
    """Solid shading shows materials' viewport colours, not their textures:
    the 3D views in Solid mode switch to Texture colour, so the baked false
    colour shows without a render engine."""
    wm = getattr(context, "window_manager", None)
    for win in (wm.windows if wm is not None else ()):
        for area in win.screen.areas:
            if area.type == 'VIEW_3D':
                shading = area.spaces.active.shading
                if shading.type == 'SOLID':
                    shading.color_type = 'TEXTURE'


def apply_results(context, report, images):
    """The only step that changes Blender data; runs after a successful bake."""
    import json
    written = []
    props = getattr(context.scene, "pvacc", None)
    weather = "irradiation_legend_max_kwh_m2" in report
    for im in images:
        acc_name, col_name = image_names(im["object"], im["uv_map"])
        acc = _swap_image(acc_name, im["width"], im["height"], im["acc"], True, 'Non-Color')
        # a weather bake shows kWh/m2 on the model: what the designer decides with
        colour = im["irradiation_colour"] if weather else im["colour"]
        col = _swap_image(col_name, im["width"], im["height"], colour, False, 'sRGB')
        mat = preview_material(im["object"], im["uv_map"], col)
        entry = {"object": im["object"], "acc": acc.name, "colour": col.name, "material": mat.name}
        if weather:
            kwh = _swap_image(datablock_name("%s %s %s" % (IMAGE_PREFIX, im["object"], im["uv_map"]), " kWh"),
                              im["width"], im["height"], im["irradiation"], True, 'Non-Color')
            entry["irradiation"] = kwh.name
        written.append(entry)
        ob = bpy.data.objects.get(im["object"])
        if props is not None and props.show_preview and ob is not None:
            assign_preview(ob)   # the result on the model at once (same undo step)
    if props is not None and props.show_preview:
        show_textures_in_solid_views(context)
    top = report.get("irradiation_legend_max_kwh_m2", 1.0)
    leg = falsecolor.legend(0.0, top, unit="kWh/m2", digits=0 if top >= 10 else 1) if weather \
        else falsecolor.legend()
    _swap_image(LEGEND_NAME, leg.shape[1], leg.shape[0], leg, False, 'sRGB')
    if props is not None:
        props.results.clear()
        props.legend_max = top if weather else 1.0
        props.legend_unit = "kWh/m²" if weather else "Acc"
        for row in report["cells"]:
            item = props.results.add()
            for k in ("object", "cell", "faces", "area", "acc_mean", "acc_mean_stderr",
                      "acc_min", "acc_max", "acc_min_over_max", "mad_g", "sf_mean", "centre"):
                setattr(item, k, row[k])
            for k in ("irradiation_kwh_m2", "irradiation_kwh_m2_stderr", "irradiation_open_kwh_m2",
                      "sf_period"):
                if k in row:
                    setattr(item, k, row[k])
        props.electrical_report = json.dumps(report["electrical"]) if "electrical" in report else ""
        props.last_report = json.dumps({k: v for k, v in report.items()
                                        if k != "cells" and not k.startswith("_")})
    return written


def electrical_for_panel(props, report):
    """The panel's wiring applied to a bake's report (adds report["electrical"]);
    raises BakeError naming the layout's fault.  Before apply_results, so a
    refused layout leaves everything as it was."""
    if props is None or props.electrical == "off":
        return
    from ..electrical import LayoutError, bake_power, load_layout
    try:
        if props.electrical == "file":
            if not props.layout_file:
                raise LayoutError("layout file: none chosen (Electrical > Layout File)")
            layout = load_layout(bpy.path.abspath(props.layout_file))
        else:
            layout = bake_power.layout_in_cell_order(
                ["%s:%s" % (c["object"], c["cell"]) for c in report["cells"]], props.cells_per_group,
                props.module_count)
        report["electrical"] = bake_power.power_after_bake(layout, report, props.irradiance_level,
                                                           props.threads)
    except (LayoutError, ValueError, OSError, engine.PvaccError) as e:
        raise BakeError("electrical: %s" % e) from None


def save_images(images, directory, staged, report=None):
    """Writes <object>_<uv>_acc.exr (float) and _colour.png per object, and the
    legend, under temporary names staged to replace those files (outputs.py);
    returns the final paths.  The folder must exist (outputs.prepare_folder)."""
    import os
    paths = []

    def safe(s):
        return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in s)

    def write(pixels, path, fmt, is_float):
        h, w = pixels.shape[:2]
        img = bpy.data.images.new("pvacc_save_tmp", w, h, alpha=True, float_buffer=is_float)
        try:
            img.colorspace_settings.name = 'Non-Color' if is_float else 'sRGB'
            img.pixels.foreach_set(np.ascontiguousarray(pixels, dtype=np.float32).ravel())
            img.filepath_raw = staged.path_for(path)
            img.file_format = fmt
            img.save()
        finally:
            bpy.data.images.remove(img)
        paths.append(path)

    for im in images:
        base = os.path.join(directory, safe("%s_%s" % (im["object"], im["uv_map"])))
        write(im["acc"], base + "_acc.exr", 'OPEN_EXR', True)
        write(im["colour"], base + "_colour.png", 'PNG', False)
        if "irradiation" in im:   # weather bakes: kWh/m2 over the period
            write(im["irradiation"], base + "_irradiation.exr", 'OPEN_EXR', True)
            write(im["irradiation_colour"], base + "_irradiation_colour.png", 'PNG', False)
    write(falsecolor.legend(), os.path.join(directory, "legend.png"), 'PNG', False)
    if report is not None and "irradiation_legend_max_kwh_m2" in report:
        top = report["irradiation_legend_max_kwh_m2"]
        write(falsecolor.legend(0.0, top, unit="kWh/m2", digits=0 if top >= 10 else 1),
              os.path.join(directory, "legend_kwh_m2.png"), 'PNG', False)
        for row in report["cells"]:
            write(charts.monthly_chart(row["monthly_kwh_m2"]),
                  os.path.join(directory, safe("%s_%s_monthly.png" % (row["object"], row["cell"]))),
                  'PNG', False)
    return paths
