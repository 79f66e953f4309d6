"""Cycles' AO bake and pvacc, side by side in one Blender run (issue 4, item 4).

For the well fixture (closed form at every texel) and the calculator fixture
(no closed form: a pvacc reference run with an independent seed), both with
horizontal PV faces under the uniform dome, where Cycles' AO bake computes the
same quantity as Acc:

- Cycles: bpy.ops.object.bake(type='AO'), CPU, 2 threads, 16/64/256/1024
  samples, into a float image of the size pvacc uses for that object at the same
  texel size, through the same UV map, AO distance 1e4, denoising off, the same
  margin;
- pvacc: fixed 16/64/256/1024 samples and the draft/preview/final presets, for
  every sampler (cosine, cosine-stratified, sky-importance, auto), 2 threads;

wall time (and process CPU time) of each bake call, RMS error over the texels
whose centres lie inside the PV faces, and the speed-up of pvacc at equal error
(log-log interpolation of time against error).  Also checks that Cycles bakes
the same texels (pixel centres) and that its AO is cosine-weighted (Cycles at
1024 samples against the closed form, against its own noise), and shows where
the definitions differ (open tilted planes).

    blender -b --factory-startup --python-exit-code 1 -P bench/cycles_compare.py -- [--out docs]
    bench/run_cycles_compare.sh [--out docs]        (builds the library first)

Writes docs/cycles.md and docs/cycles.png.  Never saves a .blend file.
"""
import argparse
import math
import os
import platform
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
ADDON = os.path.join(ROOT, "addon")
if ADDON not in sys.path:
    sys.path.insert(0, ADDON)

THREADS = 2
MARGIN = 2
SAMPLE_COUNTS = (16, 64, 256, 1024)
PRESETS = ("draft", "preview", "final")
SAMPLERS = ("cosine", "cosine-stratified", "sky-importance", "auto")
DEFAULT_SAMPLER = "auto"
SEED = 1
LEVELS = (0.05, 0.03, 0.02, 0.01, 0.005, 0.003, 0.002, 0.001)
REQUESTED_LEVELS = (0.02, 0.01, 0.005)
FOOTPRINTS = (0.5, 1.0)   # sub-texel boxes (fraction of a texel) for Cycles' jittered bake positions


# =========================================================== pure helpers (no bpy)

def corner_view_factor(x, y, c):
    """Differential horizontal element below one corner of a parallel x * y
    rectangle at height c (DESIGN.md 5.2)."""
    X, Y = x / c, y / c
    sx, sy = np.sqrt(1 + X * X), np.sqrt(1 + Y * Y)
    return (X / sx * np.arctan(Y / sx) + Y / sy * np.arctan(X / sy)) / (2 * math.pi)


def corner_solid_angle(x, y, c):
    """Solid angle of the same corner rectangle (for the uniform-weighting
    hypothesis: plain solid-angle fraction instead of the cosine-weighted one)."""
    return np.arctan(x * y / (c * np.sqrt(x * x + y * y + c * c)))


def well_floor(pos, x0, x1, y0, y1, depth, corner):
    """Sum of the four sub-rectangles of the opening, for floor points pos (N, 3)."""
    x, y = pos[:, 0] - x0, pos[:, 1] - y0
    a, b = x1 - x0, y1 - y0
    total = np.zeros(len(pos))
    for w in (x, a - x):
        for h in (y, b - y):
            ok = (w > 0) & (h > 0)
            total[ok] += corner(w[ok], h[ok], depth)
    return total


def footprint_mean(value, pos, hx, hy, x0, x1, y0, y1, fraction, subdivisions=8):
    """Mean of value(positions) over a box of fraction * (hx, hy) around each
    texel centre, mirrored back into the rectangle [x0, x1] x [y0, y1] at its
    edges (Cycles' bake mirrors its sub-texel jitter at the triangle's edges)."""
    offs = ((np.arange(subdivisions) + 0.5) / subdivisions - 0.5) * fraction
    total = np.zeros(len(pos))
    for a in offs:
        for b in offs:
            p = np.array(pos, dtype=np.float64)
            p[:, 0] += a * hx
            p[:, 1] += b * hy
            p[:, 0] = np.where(p[:, 0] < x0, 2 * x0 - p[:, 0], np.where(p[:, 0] > x1, 2 * x1 - p[:, 0], p[:, 0]))
            p[:, 1] = np.where(p[:, 1] < y0, 2 * y0 - p[:, 1], np.where(p[:, 1] > y1, 2 * y1 - p[:, 1], p[:, 1]))
            total += value(p)
    return total / (subdivisions * subdivisions)


def texel_centres(width, height, uv_tris, world_tris):
    """Independent of pvacc's rasteriser: for every texel whose centre
    ((i + 0.5)/W, (j + 0.5)/H) lies inside a UV triangle (float64 barycentrics),
    the world position of that centre.  Texel index = j * W + i (row 0 at v = 0,
    Blender's pixel order).  Returns (indices, positions, edge_count), where
    edge_count counts centres within 1e-9 of a triangle edge (ambiguous)."""
    uv_tris = np.asarray(uv_tris, dtype=np.float64)
    world_tris = np.asarray(world_tris, dtype=np.float64)
    pos = np.full((height * width, 3), np.nan)
    owned = np.zeros(height * width, dtype=bool)
    edge = np.zeros(height * width, dtype=bool)
    for t in range(len(uv_tris)):
        a, b, c = uv_tris[t]
        lo = np.floor(np.min(uv_tris[t], axis=0) * [width, height] - 0.5).astype(int)
        hi = np.ceil(np.max(uv_tris[t], axis=0) * [width, height] - 0.5).astype(int)
        i0, j0 = max(lo[0], 0), max(lo[1], 0)
        i1, j1 = min(hi[0], width - 1), min(hi[1], height - 1)
        if i1 < i0 or j1 < j0:
            continue
        ii, jj = np.meshgrid(np.arange(i0, i1 + 1), np.arange(j0, j1 + 1))
        u = (ii.ravel() + 0.5) / width
        v = (jj.ravel() + 0.5) / height
        det = (b[0] - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (b[1] - a[1])
        if det == 0:
            continue
        l1 = ((u - a[0]) * (c[1] - a[1]) - (c[0] - a[0]) * (v - a[1])) / det
        l2 = ((b[0] - a[0]) * (v - a[1]) - (u - a[0]) * (b[1] - a[1])) / det
        l0 = 1 - l1 - l2
        lam = np.stack([l0, l1, l2], axis=1)
        inside = (lam >= -1e-9).all(axis=1)
        near = inside & (np.abs(lam) <= 1e-9).any(axis=1)
        k = (jj.ravel() * width + ii.ravel())
        pos[k[inside]] = lam[inside] @ world_tris[t]
        owned[k[inside]] = True
        edge[k[near]] = True
    idx = np.flatnonzero(owned)
    return idx, pos[idx], int(edge.sum())


def rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def interp_time(points, level):
    """points: [(time, error)] of one sweep in order of increasing samples.
    log(time) at log(error) = level by piecewise-linear interpolation on the
    first segment that brackets it; None outside the measured range."""
    if level <= 0:
        return None
    ll = math.log(level)
    for (t0, e0), (t1, e1) in zip(points, points[1:]):
        if e0 <= 0 or e1 <= 0:
            continue
        a, b = math.log(e0), math.log(e1)
        if min(a, b) <= ll <= max(a, b):
            f = 0.0 if a == b else (ll - a) / (b - a)
            return math.exp(math.log(t0) + f * (math.log(t1) - math.log(t0)))
    return None


def loglog_slope(xs, ys):
    xs, ys = np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float))
    return float(np.polyfit(xs, ys, 1)[0]) if len(xs) >= 2 else float("nan")


# ================================================================ Blender side

import bpy  # noqa: E402

import pvacc  # noqa: E402
from pvacc.core import engine
from pvacc.blender import bake  # noqa: E402
from pvacc.core.options import BakeOptions  # noqa: E402
from pvacc.core.quality import QUALITY_PRESETS, batch_count  # noqa: E402


def log(msg):
    print("cycles_compare: " + msg, flush=True)


def clocks():
    return time.perf_counter(), time.process_time()


def timed(fn, min_total=2.0, max_runs=3):
    """Runs fn() at least once, again while the runs so far took < min_total s
    (up to max_runs); returns (least wall s, least CPU s, runs, first result):
    other jobs on the machine only ever add time."""
    walls, cpus, first = [], [], None
    while True:
        w0, c0 = clocks()
        r = fn()
        w1, c1 = clocks()
        walls.append(w1 - w0)
        cpus.append(c1 - c0)
        if first is None:
            first = r
        if sum(walls) >= min_total or len(walls) >= max_runs:
            break
    return min(walls), min(cpus), len(walls), first


def open_fixture(name):
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_fixtures", name + ".blend"))
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()


def options(texel, sampler=DEFAULT_SAMPLER, samples=0, quality="preview", seed=SEED, paired_tiles=-1):
    return BakeOptions(texel_size=texel, margin=MARGIN, threads=THREADS, seed=seed,
                       sampler=sampler, samples=samples, quality=quality, paired_tiles=paired_tiles).validate()


def pv_triangles(ob, uv_name):
    """World positions and UVs of the PV triangles of an object (evaluated mesh)."""
    dg = bpy.context.evaluated_depsgraph_get()
    ev = ob.evaluated_get(dg)
    me = ev.to_mesh()
    try:
        arr = bake.mesh_arrays(me)
        cells = bake.face_cells(me)
        uv = bake.uv_array(me.uv_layers[uv_name], len(me.loops)).astype(np.float64)
        m = bake.matrix_np(ob.matrix_world)
        world = arr["co"].astype(np.float64) @ m[:3, :3].T + m[:3, 3]
        pv = cells[arr["tri_poly"]] > 0
        return world[arr["tri_verts"][pv]], uv[arr["tri_loops"][pv]], cells
    finally:
        ev.to_mesh_clear()


def pvacc_bake(opts, obj_name):
    """One pvacc bake as a user runs it (gather, rasterise, scene, job, images);
    returns (report, Acc of every texel of obj_name's image, flattened)."""
    report, images = bake.run_sync(bpy.context, opts, None, poll_seconds=0.001)
    im = next(i for i in images if i["object"] == obj_name)
    return report, np.asarray(im["acc"][..., 0], dtype=np.float64).reshape(-1)


def setup_cycles(scene):
    scene.render.engine = 'CYCLES'
    scene.cycles.device = 'CPU'
    scene.render.threads_mode = 'FIXED'
    scene.render.threads = THREADS
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    if scene.world is None:
        scene.world = bpy.data.worlds.new("cycles_compare world")
    scene.world.light_settings.distance = 1.0e4
    b = scene.render.bake
    b.margin = MARGIN
    b.margin_type = 'EXTEND'
    b.use_clear = True
    b.target = 'IMAGE_TEXTURES'


def cycles_target(ob, width, height, cells):
    """A float image of pvacc's size as the bake target of the PV faces; the
    other faces of the object bake into a tiny separate image (their UVs may
    overlap the PV island, e.g. the calculator's bottom face).  Changes the
    object's materials in memory only (nothing is saved)."""
    def material(name, image):
        mat = bpy.data.materials.new(name)
        mat.use_nodes = True
        nt = mat.node_tree
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = image
        nt.nodes.active = tex
        return mat

    def image(name, w, h):
        im = bpy.data.images.new(name, w, h, alpha=True, float_buffer=True)
        im.colorspace_settings.name = 'Non-Color'
        return im

    target = image("cycles_compare AO", width, height)
    other = image("cycles_compare other faces", 8, 8)
    me = ob.data
    me.materials.clear()
    me.materials.append(material("cycles_compare other", other))
    me.materials.append(material("cycles_compare PV", target))
    idx = (np.asarray(cells) > 0).astype(np.int32)
    me.polygons.foreach_set("material_index", idx)
    me.update()
    return target


def cycles_bake(scene, ob, image, samples, seed=0, margin=MARGIN, clear=True, fill=None, uv=""):
    """bpy.ops.object.bake(type='AO'); returns the R channel, flattened."""
    if fill is not None:
        image.pixels.foreach_set(np.full(len(image.pixels), fill, dtype=np.float32))
    scene.cycles.samples = int(samples)
    scene.cycles.seed = int(seed)
    for o in bpy.context.view_layer.objects:
        o.select_set(False)
    ob.select_set(True)
    bpy.context.view_layer.objects.active = ob
    r = bpy.ops.object.bake(type='AO', uv_layer=uv, margin=margin, margin_type='EXTEND',
                            use_clear=clear, target='IMAGE_TEXTURES')
    if 'FINISHED' not in r:
        raise RuntimeError("Cycles bake did not finish: %s" % r)
    px = np.empty(len(image.pixels), dtype=np.float32)
    image.pixels.foreach_get(px)
    return px.reshape(-1, 4)[:, 0].astype(np.float64)


def recess_geometry(pv_world_tris, casing):
    """Both fixtures are a horizontal rectangular PV floor at the bottom of a
    rectangular recess whose walls stand exactly on the floor's edges: the
    opening is the PV floor's rectangle, its depth the top of the casing object
    (WellWalls; Calculator - its keys lie outside what the floor can see, checked
    in the run) above the floor.  Returns x0, x1, y0, y1, floor z, depth."""
    w = np.asarray(pv_world_tris, dtype=np.float64).reshape(-1, 3)
    ob = bpy.data.objects[casing]
    m = np.array(ob.matrix_world)
    co = np.array([m[:3, :3] @ np.array(v.co) + m[:3, 3] for v in ob.data.vertices])
    z = float(np.mean(w[:, 2]))
    if float(np.ptp(w[:, 2])) > 1e-9 * max(1.0, abs(z)):
        raise RuntimeError("%s: the PV faces are not horizontal" % casing)
    return (float(w[:, 0].min()), float(w[:, 0].max()), float(w[:, 1].min()), float(w[:, 1].max()), z,
            float(co[:, 2].max()) - z)


# ------------------------------------------------------------------- fixtures

def study(name, obj_name, casing, texel, args, results):
    open_fixture(name)
    scene = bpy.context.scene
    ob = bpy.data.objects[obj_name]
    log("%s: texel %g m" % (name, texel))
    info = {"fixture": name, "object": obj_name, "texel": texel}

    # pvacc's plan of the object: image size, UV map, covered texels
    prepared = bake.gather(bpy.context, options(texel))
    plan = next(p for p in prepared.plans if p.name == obj_name)
    # one point per covered texel on these flat cells (a texel's footprint on
    # one plane), in texel order; its value is the footprint's mean, Cycles'
    # the value at the texel centre (the difference is second order in the texel)
    n_cov = len(plan.covered)
    assert len(plan.texel) == n_cov and (plan.texel == plan.covered).all()
    covered = plan.covered
    info.update(width=plan.width, height=plan.height, uv=plan.uv_name, texels=n_cov,
                extra=int(len(plan.texel) - n_cov))
    normals = plan.normals[:n_cov]
    info["max_normal_tilt_deg"] = float(np.degrees(np.arccos(np.clip(normals[:, 2].min(), -1, 1))))

    # independent texel centres (float64 barycentrics) against pvacc's plan
    wt, ut, cells = pv_triangles(ob, plan.uv_name)
    idx, pos, edge = texel_centres(plan.width, plan.height, ut, wt)
    info["helper_texels"] = len(idx)
    info["helper_edge_centres"] = edge
    info["helper_only"] = int(len(np.setdiff1d(idx, covered)))
    info["pvacc_only"] = int(len(np.setdiff1d(covered, idx)))
    lut = {int(k): i for i, k in enumerate(idx)}
    both = np.array([lut.get(int(k), -1) for k in covered])
    ok = both >= 0
    info["max_position_diff"] = float(np.max(np.linalg.norm(pos[both[ok]] - plan.positions[:n_cov][ok],
                                                            axis=1)))
    positions = plan.positions[:n_cov].copy()
    positions[ok] = pos[both[ok]]   # the independent positions where both agree on the texel

    # Cycles set-up and the same-texels check (margin 0, no clear, sentinel fill)
    setup_cycles(scene)
    target = cycles_target(ob, plan.width, plan.height, cells)
    sentinel = -7.0
    px = cycles_bake(scene, ob, target, 1, margin=0, clear=False, fill=sentinel, uv=plan.uv_name)
    baked = np.flatnonzero(px != sentinel)
    info["cycles_texels"] = len(baked)
    info["cycles_only"] = int(len(np.setdiff1d(baked, covered)))
    info["pvacc_not_cycles"] = int(len(np.setdiff1d(covered, baked)))
    log("%s: %dx%d image, %d PV texels; helper %+d/%+d, Cycles %+d/%+d, max position diff %.2g m"
        % (name, plan.width, plan.height, n_cov, info["helper_only"], -info["pvacc_only"],
           info["cycles_only"], -info["pvacc_not_cycles"], info["max_position_diff"]))

    # the exact value at every covered texel: the recess closed form
    x0, x1, y0, y1, zf, depth = recess_geometry(wt, casing)
    area = (x1 - x0) * (y1 - y0)
    pv_area = float(plan.face_area.sum())
    if abs(area - pv_area) > 1e-6 * area:
        raise RuntimeError("%s: the PV faces are not one rectangle (%g vs %g m2)" % (name, pv_area, area))
    closed = lambda p, d=depth: well_floor(p, x0, x1, y0, y1, d, corner_view_factor)  # noqa: E731
    exact = closed(positions)
    info["exact"] = ("closed form (DESIGN.md 5.2: floor of a %.4g x %.4g x %.4g m well) at every texel centre"
                     % (x1 - x0, y1 - y0, depth))
    info["opening"] = (x1 - x0, y1 - y0, depth)
    info["closed_mean"] = float(np.mean(exact))
    uniform_w = well_floor(positions, x0, x1, y0, y1, depth, corner_solid_angle) / (2 * math.pi)
    # texel size in world units along x and y (affine UV maps here)
    uvf, wf = ut.reshape(-1, 2), wt.reshape(-1, 3)
    hx = float(np.ptp(wf[:, 0]) / np.ptp(uvf[:, 0]) / plan.width)
    hy = float(np.ptp(wf[:, 1]) / np.ptp(uvf[:, 1]) / plan.height)
    footprint = {f: footprint_mean(closed, positions, hx, hy, x0, x1, y0, y1, f) for f in FOOTPRINTS}
    info["footprint_rms"] = {f: rms(footprint[f] - exact) for f in FOOTPRINTS}
    ref_var = np.zeros(n_cov)
    dist = np.minimum.reduce([positions[:, 0] - x0, x1 - positions[:, 0], positions[:, 1] - y0,
                              y1 - positions[:, 1]])
    bands = [(0.0, depth / 2), (depth / 2, depth), (depth, 2 * depth), (2 * depth, 4 * depth), (4 * depth, np.inf)]
    info["bands"] = [dict(lo=lo, hi=hi, sel=(dist >= lo) & (dist < hi)) for lo, hi in bands]

    if name == "calculator":
        # the keys cannot be seen from the floor: the same bake without them is bitwise equal
        keys = [o for o in bpy.data.objects if o.name.startswith("Key")]
        _, with_keys = pvacc_bake(options(texel, samples=256), obj_name)
        for o in keys:
            o.hide_render = True
        _, without = pvacc_bake(options(texel, samples=256), obj_name)
        for o in keys:
            o.hide_render = False
        info["keys_check"] = dict(count=len(keys), max_diff=float(np.max(np.abs(with_keys - without))))
        # the brief's reference run: a cross-check of the closed form and of pvacc's own bias
        opts = options(texel, sampler="cosine-stratified", samples=args.reference_samples,
                       seed=args.reference_seed)
        w0 = time.perf_counter()
        run = bake.BakeRun(bake.gather(bpy.context, opts), opts)
        try:
            run.start()
            run.wait()
            pts = run.job.point_results()
            centre = np.array(run.scene.info()["center"])
        finally:
            run.close()
        w1 = time.perf_counter()
        ref = pts["acc"][:n_cov].copy()
        ref_sigma = pts["acc_stderr"][:n_cov]
        # pvacc lifts ray origins by 128 float ulps of (|p - centre|_max + face size) (csrc/ray_origin.c):
        # predict its effect with the closed form at the lifted depth
        mag = np.max(np.abs(plan.positions[:n_cov] - centre), axis=1)
        lift = 128 * float(np.finfo(np.float32).eps) * (mag + plan.sizes[:n_cov])
        lifted = well_floor(positions, x0, x1, y0, y1, depth - lift, corner_view_factor)
        info["reference"] = dict(samples=args.reference_samples, seed=args.reference_seed, seconds=w1 - w0,
                                 sigma=math.sqrt(float(np.mean(ref_sigma ** 2))),
                                 rms_vs_closed=rms(ref - exact), bias=float(np.mean(ref - exact)),
                                 lift=float(np.mean(lift)), lifted_bias=float(np.mean(lifted - exact)),
                                 bands=[dict(lo=bd["lo"], hi=bd["hi"], n=int(bd["sel"].sum()),
                                             ref=float(np.mean((ref - exact)[bd["sel"]])),
                                             se=float(np.sqrt(np.mean(ref_sigma[bd["sel"]] ** 2) / bd["sel"].sum())),
                                             lifted=float(np.mean((lifted - exact)[bd["sel"]])))
                                        for bd in info["bands"] if bd["sel"].any()])
        info["reference_values"] = (ref, ref_sigma ** 2)
        log("%s: reference %.1f s, sigma %.5f, bias vs closed form %+.6f (lift predicts %+.6f)"
            % (name, w1 - w0, info["reference"]["sigma"], info["reference"]["bias"],
               info["reference"]["lifted_bias"]))
    ref = info.get("reference_values")

    def errors(values):
        v = values[covered]
        e = v - exact
        out = {"rms": rms(e), "bias": float(np.mean(e)), "max_abs": float(np.max(np.abs(e))),
               "band_bias": [float(np.mean(e[bd["sel"]])) if bd["sel"].any() else float("nan")
                             for bd in info["bands"]]}
        for f in FOOTPRINTS:
            out["rms_fp%g" % f] = rms(v - footprint[f])
        if ref is not None:   # against the reference run, its variance subtracted
            raw = float(np.mean((v - ref[0]) ** 2))
            out["rms_ref_raw"] = math.sqrt(raw)
            out["rms_ref"] = math.sqrt(max(raw - float(np.mean(ref[1])), 0.0))
        return out

    # warm-ups: Cycles kernels and pvacc library / Embree; the second 1-sample
    # Cycles bake measures its fixed cost (scene sync, BVH, image handling)
    cycles_bake(scene, ob, target, 1, uv=plan.uv_name)
    info["cycles_1_sample"] = timed(lambda: cycles_bake(scene, ob, target, 1, uv=plan.uv_name),
                                    args.min_total, args.max_runs)[:2]
    pvacc_bake(options(texel, samples=16), obj_name)
    values = {}

    rows = []
    # Cycles sweep
    for n in SAMPLE_COUNTS:
        la = os.getloadavg()[0]
        wall, cpu, runs, px = timed(lambda: cycles_bake(scene, ob, target, n, seed=0, uv=plan.uv_name),
                                    args.min_total, args.max_runs)
        row = dict(fixture=name, engine="Cycles", sampler="Cycles AO (PMJ)", setting="%d samples" % n,
                   kind="fixed", samples=float(n), rays=float(n) * len(baked), wall=wall, cpu=cpu,
                   runs=runs, load=la, **errors(px))
        rows.append(row)
        log("%s Cycles %5d: %.3f s wall %.3f s CPU, RMS %.5f" % (name, n, wall, cpu, row["rms"]))
        if n == max(SAMPLE_COUNTS):
            cyc_top = px[covered]
    # Cycles' own noise at the top count: a second seed
    cyc_2 = cycles_bake(scene, ob, target, max(SAMPLE_COUNTS), seed=12345, uv=plan.uv_name)[covered]
    sigma_c = rms(cyc_top - cyc_2) / math.sqrt(2)
    chk = {"samples": max(SAMPLE_COUNTS), "sigma": sigma_c,
           "mean_cycles": float(np.mean(cyc_top)), "mean_exact": float(np.mean(exact)),
           "mean_uniform_weight": float(np.mean(uniform_w)),
           "rms_vs_uniform_weight": rms(cyc_top - uniform_w)}
    for key, truth in [("centre", exact)] + [("fp%g" % f, footprint[f]) for f in FOOTPRINTS]:
        e = cyc_top - truth
        chk[key] = dict(rms=rms(e), bias=float(np.mean(e)), bias_se=sigma_c / math.sqrt(len(e)),
                        bands=[dict(lo=bd["lo"], hi=bd["hi"], n=int(bd["sel"].sum()),
                                    bias=float(np.mean(e[bd["sel"]])),
                                    se=sigma_c / math.sqrt(bd["sel"].sum()))
                               for bd in info["bands"] if bd["sel"].any()])
    info["cycles_check"] = chk

    # pvacc sweeps
    for sampler in SAMPLERS:
        settings = [("fixed", "%d samples" % n, dict(samples=n)) for n in SAMPLE_COUNTS] + \
                   [("preset", p, dict(quality=p)) for p in PRESETS]
        for kind, label, kw in settings:
            opts = options(texel, sampler=sampler, **kw)
            la = os.getloadavg()[0]
            wall, cpu, runs, (report, vals) = timed(lambda: pvacc_bake(opts, obj_name),
                                                    args.min_total, args.max_runs)
            row = dict(fixture=name, engine="pvacc", sampler=sampler, setting=label, kind=kind,
                       samples=float(report["samples"]["mean_per_point"]),
                       rays=float(report["rays_traced"]), wall=wall, cpu=cpu, runs=runs, load=la,
                       job_seconds=float(report["job_seconds"]),
                       cell_stderr=float(report["cells"][0]["acc_mean_stderr"]), **errors(vals))
            rows.append(row)
            values[(sampler, label)] = vals[covered]
            log("%s pvacc %-17s %-12s: %.3f s wall %.3f s CPU, %.0f spp, RMS %.5f"
                % (name, sampler, label, wall, cpu, row["samples"], row["rms"]))
    info["identical"] = {s_: all(np.array_equal(values[(s_, lab)], values[("cosine-stratified", lab)])
                                 for (s2, lab) in values if s2 == s_)
                         for s_ in SAMPLERS if s_ != "cosine-stratified"}
    if ref is not None:
        sig = info["reference"]["sigma"]
        for r in rows:
            r["sigma_ref_ok"] = sig <= 0.1 * r["rms_ref"]
    info.pop("reference_values", None)
    for bd in info["bands"]:
        bd["n"] = int(bd.pop("sel").sum())
    results["infos"].append(info)
    results["rows"] += rows


def tilted_demo(results):
    """Open planes (nothing else in the scene) tilted by beta: Cycles' AO against
    pvacc's Acc = (1 + cos beta)/2 and SF = 1."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    if not hasattr(bpy.types.Scene, "pvacc"):
        pvacc.register()
    scene = bpy.context.scene
    setup_cycles(scene)
    out = []
    for beta in (0.0, 30.0, 60.0, 90.0):
        b = math.radians(beta)
        me = bpy.data.meshes.new("Tilted %g" % beta)
        # 1 x 1 m square through the origin, normal (0, -sin b, cos b)
        v = [(-0.5, -0.5 * math.cos(b), -0.5 * math.sin(b)), (0.5, -0.5 * math.cos(b), -0.5 * math.sin(b)),
             (0.5, 0.5 * math.cos(b), 0.5 * math.sin(b)), (-0.5, 0.5 * math.cos(b), 0.5 * math.sin(b))]
        me.from_pydata(v, [], [(0, 1, 2, 3)])
        me.attributes.new("pv_cell", 'INT', 'FACE').data.foreach_set("value", [1])
        uvl = me.uv_layers.new(name="UVMap")
        uvl.data.foreach_set("uv", [0, 0, 1, 0, 1, 1, 0, 1])
        me.update()
        ob = bpy.data.objects.new("Tilted", me)
        scene.collection.objects.link(ob)
        n = 256
        report, images = bake.run_sync(bpy.context, options(1.0 / 16, samples=n), None, poll_seconds=0.001)
        im = images[0]
        target = cycles_target(ob, im["width"], im["height"], [1])
        px = cycles_bake(scene, ob, target, n, uv="UVMap")
        w = im["written"].reshape(-1)
        out.append(dict(beta=beta, samples=n, cycles=float(np.mean(px[w])),
                        acc=float(np.mean(im["acc"][..., 0].reshape(-1)[w])),
                        sf=float(report["cells"][0]["sf_mean"]), exact=(1 + math.cos(b)) / 2))
        log("tilted %g deg: Cycles %.4f, pvacc Acc %.4f SF %.4f, (1+cos)/2 %.4f"
            % (beta, out[-1]["cycles"], out[-1]["acc"], out[-1]["sf"], out[-1]["exact"]))
        bpy.data.objects.remove(ob)
    results["tilted"] = out


# ------------------------------------------------------------------- analysis

def curve(rows, fixture, engine_name, sampler, key):
    pts = [r for r in rows if r["fixture"] == fixture and r["engine"] == engine_name
           and r["sampler"] == sampler and r["kind"] == "fixed"]
    pts.sort(key=lambda r: r["samples"])
    return [(r[key], r["rms"]) for r in pts]


def speedups(rows, fixture, sampler, key):
    cyc = curve(rows, fixture, "Cycles", "Cycles AO (PMJ)", key)
    pv = curve(rows, fixture, "pvacc", sampler, key)
    ranges = []
    for c in (cyc, pv):
        errs = [e for _, e in c if e > 0]
        ranges.append((min(errs), max(errs)))
    lo, hi = max(ranges[0][0], ranges[1][0]), min(ranges[0][1], ranges[1][1])
    levels = sorted(set(REQUESTED_LEVELS) | {x for x in LEVELS if lo <= x <= hi}, reverse=True)
    out = []
    for lv in levels:
        tc, tp = interp_time(cyc, lv), interp_time(pv, lv)
        out.append(dict(level=lv, cycles=tc, pvacc=tp,
                        speedup=(tc / tp) if (tc and tp) else None))
    return out, ranges


# -------------------------------------------------------------------- writing

def fmt(x, f="%.4g"):
    return "n/a" if x is None else f % x


def noise_note(rows, info):
    """auto and cosine-stratified do the same work under the uniform dome (checked
    bitwise): the spread of their times is this run's timing noise."""
    if not info["identical"].get("auto"):
        return ""
    name = info["fixture"]
    pairs = []
    for r in rows:
        if r["fixture"] == name and r["sampler"] == "auto":
            t = next(q for q in rows if q["fixture"] == name and q["sampler"] == "cosine-stratified"
                     and q["setting"] == r["setting"])
            pairs.append((max(r["wall"], t["wall"]) / min(r["wall"], t["wall"]),
                          max(r["cpu"], t["cpu"]) / min(r["cpu"], t["cpu"])))
    return (" `auto` and `cosine-stratified` therefore do identical work; their times differ by up to %.2fx "
            "(wall) and %.2fx (CPU), the timing noise of this run on a shared machine (median %.2fx / %.2fx)."
            % (max(p[0] for p in pairs), max(p[1] for p in pairs), float(np.median([p[0] for p in pairs])),
               float(np.median([p[1] for p in pairs]))))


def band_label(bd):
    hi = "inf" if not math.isfinite(bd["hi"]) else "%.3g" % (bd["hi"] * 1000)
    return "%.3g-%s mm" % (bd["lo"] * 1000, hi)


def write(args, results, total_seconds):
    os.makedirs(args.out, exist_ok=True)
    rows, infos = results["rows"], results["infos"]
    cmd = ("PVACC_LIBRARY=build/libpvacc.so blender -b --factory-startup --python-exit-code 1 "
           "-P bench/cycles_compare.py -- --out %s" % os.path.relpath(args.out, ROOT))
    L = ["# pvacc and Cycles' AO bake, side by side", "",
         "Generated by `bench/run_cycles_compare.sh` (builds the library, then runs `%s`). **Every figure on "
         "this page was measured in the run that wrote it** (%s, Blender %s, pvacc library %s, %d cores, "
         "whole run %.0f s); nothing is copied from elsewhere." % (
             cmd, time.strftime("%Y-%m-%d %H:%M"), bpy.app.version_string, engine.version(), os.cpu_count(),
             total_seconds), ""]

    # ---- summary
    L += ["## Summary", ""]
    for i in infos:
        for key, what in (("cpu", "CPU time"), ("wall", "wall time")):
            table, _ = speedups(rows, i["fixture"], DEFAULT_SAMPLER, key)
            parts = ["%s at RMS %.3g" % (fmt(t["speedup"], "%.1fx"), t["level"]) for t in table
                     if t["level"] in REQUESTED_LEVELS]
            L.append("- %s, pvacc (`%s` sampler) vs Cycles at equal error, by %s: %s." % (
                i["fixture"], DEFAULT_SAMPLER, what, ", ".join(parts)))
    for i in infos:
        used = []
        for eng, smp in (("Cycles", "Cycles AO (PMJ)"), ("pvacc", DEFAULT_SAMPLER)):
            rs = [r for r in rows if r["fixture"] == i["fixture"] and r["engine"] == eng and r["sampler"] == smp
                  and r["kind"] == "fixed"]
            used.append("%s %.2f" % (eng, sum(r["cpu"] for r in rs) / sum(r["wall"] for r in rs)))
        L.append("- %s: cores effectively used over the fixed-count sweeps (CPU time / wall time): %s of %d "
                 "threads; where one engine got less than the other, its wall-time speed-up is distorted by "
                 "the other jobs on the machine, and the CPU-time figure is the one to quote." % (
                     i["fixture"], ", ".join(used), THREADS))
    for i in infos:
        c = i["cycles_check"]["centre"]
        L.append("- %s: Cycles at %d samples against the closed form: mean error %+.5f +- %.5f, RMS %.5f "
                 "with its own noise %.5f." % (i["fixture"], i["cycles_check"]["samples"], c["bias"],
                                               c["bias_se"], c["rms"], i["cycles_check"]["sigma"]))
    L += ["", "## Set-up", "",
          "- Both engines in one Blender process, %d threads each (Cycles: CPU device, `threads_mode` FIXED, "
          "%d threads; pvacc: `threads=%d`), uniform sky, horizontal PV faces." % (THREADS, THREADS, THREADS),
          "- Cycles: `bpy.ops.object.bake(type='AO')`, samples %s, seed 0, Cycles' default sampling pattern "
          "(progressive multi-jitter, stratified), adaptive sampling and denoising off, world AO distance 1e4, "
          "margin %d (extend), into a float Non-Color image of exactly the size pvacc uses for the object at "
          "the same texel size, through the same UV map (passed as `uv_layer`). The PV faces bake into that "
          "image; the object's other faces into a separate 8x8 image (on the calculator their UVs overlap the "
          "PV island). Rays = samples x PV texels." % ("/".join(map(str, SAMPLE_COUNTS)), MARGIN),
          "- pvacc: `bake.run_sync` (what the operator and the CLI run: gather the evaluated scene, rasterise "
          "the UVs, build the Embree scene, trace, make the images; polled every 1 ms) with fixed %s samples "
          "and the presets %s, for every sampler (%s; under the uniform dome `auto` is the stratified "
          "sampler), seed %d, margin %d. Samples/texel and rays are the engine's counts (they include the "
          "re-estimation of each cell's extreme texels)." % (
              "/".join(map(str, SAMPLE_COUNTS)), "/".join(PRESETS), ", ".join(SAMPLERS), SEED, MARGIN),
          "- Time: wall-clock time of the bake call (`bpy.ops.object.bake(...)` or `run_sync(...)`), not "
          "Blender's start-up, after one untimed warm-up bake of each engine; calls shorter than %.1f s are "
          "repeated (up to %d runs) and the least time is shown (other jobs only ever add time). CPU = process CPU time of the same call (all "
          "threads). Other jobs shared this 2-core machine during the run (the 1-minute load average at the "
          "start of each row is listed), which inflates wall times; CPU times are the steadier measure." % (
              args.min_total, args.max_runs),
          "- Error: RMS over the texels whose centres lie inside the PV faces (not the dilated margin), "
          "against the exact Acc at each texel centre; bias = mean error over those texels.", ""]

    # ---- conventions
    L += ["## Same texels, same positions", "",
          "| fixture | image | UV map | PV texels (pvacc) | helper: extra / missing | helper centres on an "
          "edge | Cycles-baked texels (margin 0): extra / missing | max position difference pvacc vs helper |",
          "|---|---|---|---:|---|---:|---|---:|"]
    for i in infos:
        L.append("| %s | %dx%d | %s | %d | %d / %d | %d | %d / %d | %.2g m |" % (
            i["fixture"], i["width"], i["height"], i["uv"], i["texels"], i["helper_only"], i["pvacc_only"],
            i["helper_edge_centres"], i["cycles_only"], i["pvacc_not_cycles"], i["max_position_diff"]))
    L += ["", "The helper (`texel_centres` in the script) recomputes, independently of pvacc's rasteriser and in "
          "float64, which texel centres ((i + 0.5)/W, (j + 0.5)/H) fall inside the PV triangles, and their "
          "world positions (the exact values use these). The Cycles columns come from a 1-sample bake with "
          "margin 0 into an image pre-filled with a sentinel: the pixels Cycles wrote. Centres on an edge are "
          "those on the diagonal shared by a quad's two triangles (same position either way).", ""]

    L += ["## Exact values", ""]
    for i in infos:
        L.append("- %s: %s." % (i["fixture"], i["exact"]))
        if "keys_check" in i:
            k = i["keys_check"]
            L.append("  The calculator's %d keys and the casing's top lie outside what the sunken floor can see "
                     "(a ray that clears the 1 mm rim rises too steeply to meet a 2 mm key 36 mm beyond it): "
                     "a 256-sample pvacc bake with the keys hidden differs by %.3g at most (bitwise equal when "
                     "0), so the recess closed form is exact for this fixture too." % (k["count"], k["max_diff"]))
    L.append("")
    L += ["### Cycles bakes a texel's footprint, pvacc its centre", "",
          "Cycles covers the same texels (pixel centres inside the triangle, above), but after its first "
          "sample it jitters the shading point within the texel (mirrored at the triangle's edges), so it "
          "estimates a filtered value around the centre rather than the centre value. Where Acc is curved "
          "(within a recess depth of a wall) that lowers the filtered value. Cycles at %d samples, mean "
          "error by distance from the nearest wall, against the centre value and against box means over "
          "half a texel and a whole texel around the centre (mirrored at the edges):" %
          infos[0]["cycles_check"]["samples"], "",
          "| fixture | distance from wall | texels | vs centre | vs 1/2-texel box | vs 1-texel box | Cycles sigma of the mean |",
          "|---|---|---:|---:|---:|---:|---:|"]
    for i in infos:
        c = i["cycles_check"]
        for k, bd in enumerate(c["centre"]["bands"]):
            L.append("| %s | %s | %d | %+.5f | %+.5f | %+.5f | %.5f |" % (
                i["fixture"], band_label(bd), bd["n"], bd["bias"], c["fp0.5"]["bands"][k]["bias"],
                c["fp1"]["bands"][k]["bias"], bd["se"]))
    L += ["", "RMS difference between the filtered and the centre values of the exact field (no noise), i.e. "
          "the part of Cycles' RMS error that is this convention: " + "; ".join(
              "%s: %.5f (1/2-texel box), %.5f (1-texel box)" % (i["fixture"], i["footprint_rms"][0.5],
                                                               i["footprint_rms"][1.0]) for i in infos) +
          ". The main tables score Cycles against the centre values, as pvacc.", ""]
    for i in infos:
        if "reference" not in i:
            continue
        r = i["reference"]
        L += ["### %s: the pvacc reference run against the closed form" % i["fixture"], "",
              "Reference: cosine-stratified, %d samples per texel, seed %d (independent of the compared runs), "
              "%.0f s; RMS reported sigma %.5f; RMS difference from the closed form %.5f, mean %+.6f. pvacc "
              "lifts every ray origin along the normal by 128 float ulps of (|p - centre| + face size) "
              "(csrc/ray_origin.c), here %.3g m on average, %.2g%% of the %.3g m recess depth; the closed "
              "form at the depth minus that lift predicts a mean shift of %+.6f:" % (
                  r["samples"], r["seed"], r["seconds"], r["sigma"], r["rms_vs_closed"], r["bias"], r["lift"],
                  100 * r["lift"] / i["opening"][2], i["opening"][2], r["lifted_bias"]), "",
              "| distance from wall | texels | reference - closed form | its sigma | lifted closed form - closed form |",
              "|---|---:|---:|---:|---:|"]
        for bd in r["bands"]:
            L.append("| %s | %d | %+.6f | %.6f | %+.6f |" % (band_label(bd), bd["n"], bd["ref"], bd["se"],
                                                           bd["lifted"]))
        L.append("")

    # ---- cosine weighting
    L += ["## Is Cycles' AO cosine-weighted like Acc?", ""]
    for i in infos:
        c = i["cycles_check"]
        z = c["centre"]["bias"] / c["centre"]["bias_se"]
        zf = c["fp0.5"]["bias"] / c["fp0.5"]["bias_se"]
        agree = abs(zf) < 3 and c["fp0.5"]["rms"] <= 1.1 * c["sigma"]
        L.append("- %s, Cycles at %d samples (noise per texel %.5f, from a second seed): against the centre "
                 "values RMS %.5f, mean %+.5f +- %.5f (z = %.1f); against the 1/2-texel box means RMS %.5f, mean "
                 "%+.5f (z = %.1f). Mean Acc: Cycles %.5f, cosine-weighted closed form %.5f, uniformly "
                 "(solid-angle) weighted closed form %.5f (RMS distance from Cycles %.4f). **%s**" % (
                     i["fixture"], c["samples"], c["sigma"], c["centre"]["rms"], c["centre"]["bias"],
                     c["centre"]["bias_se"], z, c["fp0.5"]["rms"], c["fp0.5"]["bias"], zf, c["mean_cycles"],
                     c["mean_exact"], c["mean_uniform_weight"], c["rms_vs_uniform_weight"],
                     "Agrees to its noise: Cycles' AO is (1/pi) integral of V cos over the hemisphere, the same "
                     "weighting as Acc." if agree else "Does NOT agree to its noise."))
    L.append("")

    # ---- tables
    for i in infos:
        name = i["fixture"]
        has_ref = "reference" in i
        L += ["## %s: every run" % name, "",
              "Object `%s`, texel %.6g m, %dx%d image, %d PV texels; largest normal tilt %.2g deg." % (
                  i["object"], i["texel"], i["width"], i["height"], i["texels"], i["max_normal_tilt_deg"]), "",
              "| engine | sampler | setting | samples/texel | rays | wall s | CPU s | runs | load | RMS error | "
              "bias | max abs error | RMS vs 1/2-texel box |" + (" RMS vs reference |" if has_ref else ""),
              "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---:|" if has_ref else "")]
        for r in rows:
            if r["fixture"] != name:
                continue
            line = "| %s | %s | %s | %.0f | %.3g | %.3f | %.3f | %d | %.1f | %.5f | %+.5f | %.4f | %.5f |" % (
                r["engine"], r["sampler"], r["setting"], r["samples"], r["rays"], r["wall"], r["cpu"], r["runs"],
                r["load"], r["rms"], r["bias"], r["max_abs"], r["rms_fp0.5"])
            if has_ref:
                line += " %.5f%s |" % (r["rms_ref"], "" if r["sigma_ref_ok"] else " (*)")
            L.append(line)
        if has_ref:
            L += ["", "RMS vs reference = sqrt(mean squared difference from the reference run - its variance). "
                  "(*): the reference's sigma (%.5f) is not 10x below that figure, so it leans on the variance "
                  "subtraction; the closed-form columns do not depend on the reference." % i["reference"]["sigma"]]
        slopes = []
        for s_ in ["Cycles AO (PMJ)"] + list(SAMPLERS):
            eng = "Cycles" if s_.startswith("Cycles") else "pvacc"
            fx = sorted([r for r in rows if r["fixture"] == name and r["engine"] == eng and r["sampler"] == s_
                         and r["kind"] == "fixed"], key=lambda r: r["samples"])
            slopes.append("%s %.2f" % (s_, loglog_slope([r["samples"] for r in fx], [r["rms"] for r in fx])))
        L += ["", "Convergence slope, log RMS error against log samples per texel over the fixed counts: "
              + ", ".join(slopes) + ". Cycles' fixed cost per bake call (a 1-sample bake: scene sync, BVH, "
              "image handling): %.3f s wall, %.3f s CPU." % i["cycles_1_sample"], "",
              "Same values as `cosine-stratified` (every texel, every setting, bitwise): " + ", ".join(
                  "%s %s" % (k, "yes" if v else "no") for k, v in i["identical"].items()) + "." + noise_note(rows, i), ""]

        # equal samples: where the speed-up comes from
        L += ["### %s: per sample and per second, at equal requested samples" % name, "",
              "| samples | Cycles RMS | pvacc %s RMS | RMS ratio pvacc/Cycles | Cycles rays per CPU s | pvacc rays "
              "per CPU s |" % DEFAULT_SAMPLER, "|---:|---:|---:|---:|---:|---:|"]
        for n in SAMPLE_COUNTS:
            c = next(r for r in rows if r["fixture"] == name and r["engine"] == "Cycles" and
                     r["setting"] == "%d samples" % n)
            pv = next(r for r in rows if r["fixture"] == name and r["engine"] == "pvacc" and
                      r["sampler"] == DEFAULT_SAMPLER and r["setting"] == "%d samples" % n)
            L.append("| %d | %.5f | %.5f | %.2f | %.3g | %.3g |" % (n, c["rms"], pv["rms"], pv["rms"] / c["rms"],
                                                                   c["rays"] / c["cpu"], pv["rays"] / pv["cpu"]))
        ind = {r["setting"]: r["rms"] for r in rows if r["fixture"] == name and r["sampler"] == "cosine"}
        st = {r["setting"]: r["rms"] for r in rows if r["fixture"] == name and r["sampler"] == "cosine-stratified"}
        nb = batch_count()
        L += ["", "pvacc's stratified sampler estimates its error bar from the spread of %d or more independently "
              "scrambled Sobol batches (csrc/job.c, csrc/estimator.c), so N samples are %d nets of N/%d, not one "
              "net of N: at %d samples each batch holds %s and the stratified RMS is %.2fx the independent "
              "sampler's; at %d samples it is %.2fx. Cycles' progressive multi-jitter stratifies all N samples of "
              "a texel together." % (
                  nb, nb, nb,
                  min(SAMPLE_COUNTS),
                  "one sample" if min(SAMPLE_COUNTS) <= nb else "%d samples" % (min(SAMPLE_COUNTS) // nb),
                  st["%d samples" % min(SAMPLE_COUNTS)] / ind["%d samples" % min(SAMPLE_COUNTS)],
                  max(SAMPLE_COUNTS), st["%d samples" % max(SAMPLE_COUNTS)] / ind["%d samples" % max(SAMPLE_COUNTS)]), ""]

        for key, what in (("wall", "wall time"), ("cpu", "CPU time")):
            table, ranges = speedups(rows, name, DEFAULT_SAMPLER, key)
            L += ["### %s: speed-up of pvacc (`%s` sampler) at equal RMS error, by %s" % (name, DEFAULT_SAMPLER, what),
                  "", "Measured error ranges: Cycles %.4f-%.4f, pvacc %.4f-%.4f; log-log interpolation between "
                  "neighbouring fixed-count points; n/a = outside a measured range." % (
                      ranges[0][0], ranges[0][1], ranges[1][0], ranges[1][1]), "",
                  "| RMS error | Cycles s | pvacc s | Cycles / pvacc |", "|---:|---:|---:|---:|"]
            for t in table:
                L.append("| %.3g | %s | %s | %s |" % (t["level"], fmt(t["cycles"], "%.3f"), fmt(t["pvacc"], "%.3f"),
                                                      fmt(t["speedup"], "%.1fx")))
            L.append("")
        L += ["### %s: Cycles' time for the error of each pvacc run" % name, "",
              "| sampler | setting | pvacc RMS | pvacc wall s | Cycles wall s at that RMS | speed-up (wall) | pvacc "
              "CPU s | Cycles CPU s at that RMS | speed-up (CPU) |", "|---|---|---:|---:|---:|---:|---:|---:|---:|"]
        cw = curve(rows, name, "Cycles", "Cycles AO (PMJ)", "wall")
        cc = curve(rows, name, "Cycles", "Cycles AO (PMJ)", "cpu")
        for r in rows:
            if r["fixture"] != name or r["engine"] != "pvacc":
                continue
            tw, tc = interp_time(cw, r["rms"]), interp_time(cc, r["rms"])
            L.append("| %s | %s | %.5f | %.3f | %s | %s | %.3f | %s | %s |" % (
                r["sampler"], r["setting"], r["rms"], r["wall"], fmt(tw, "%.3f"),
                fmt(tw / r["wall"] if tw else None, "%.1fx"), r["cpu"], fmt(tc, "%.3f"),
                fmt(tc / r["cpu"] if tc else None, "%.1fx")))
        L += ["", "n/a: the pvacc run's error is below Cycles' error at %d samples (or above it at %d)." % (
            max(SAMPLE_COUNTS), min(SAMPLE_COUNTS)), ""]

    # ---- definitions
    L += ["## Where the definitions differ", "",
          "Cycles' AO is (1/pi) times the integral of V cos over the hemisphere around the normal, counting every "
          "direction that hits nothing within the AO distance as open, below the horizon too. Acc counts only "
          "the sky over a black ground (DESIGN.md 1). For a horizontal face the two hemispheres coincide and so "
          "do the quantities (everything above); a tilted face sees the ground, which Cycles counts as light. "
          "Open planes alone in an empty scene, %d samples each:" % results["tilted"][0]["samples"], "",
          "| tilt | Cycles AO | pvacc Acc | (1 + cos tilt)/2 | pvacc SF |", "|---:|---:|---:|---:|---:|"]
    for t in results["tilted"]:
        L.append("| %g deg | %.4f | %.4f | %.4f | %.4f |" % (t["beta"], t["cycles"], t["acc"], t["exact"], t["sf"]))
    L += ["", "So for a tilted face Cycles' AO is neither Acc nor pvacc's shading factor SF in general: it equals "
          "SF only while no occluder lies below the horizon, and Acc only for horizontal faces under a uniform "
          "sky. Cycles has no sky model (no CIE skies, no sun), no ground albedo and no error bars; pvacc reports "
          "a standard error per texel and per cell.", "",
          "![RMS error versus wall time](cycles.png)", ""]
    path = os.path.join(args.out, "cycles.md")
    with open(path, "w") as f:
        f.write("\n".join(L))
    plot(args, results)
    return path


def plot(args, results):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    rows, infos = results["rows"], results["infos"]
    colours = {"cosine": "tab:blue", "cosine-stratified": "tab:orange", "sky-importance": "tab:green",
               "auto": "tab:red"}
    styles = {"cosine": "-", "cosine-stratified": "-", "sky-importance": "--", "auto": ":"}
    markers = {"draft": "s", "preview": "D", "final": "*"}
    keys = (("wall", "wall time of the bake call (s), %d threads" % THREADS),
            ("cpu", "CPU time of the bake call (s, all threads)"))
    fig, axes = plt.subplots(len(keys), len(infos), figsize=(6.2 * len(infos), 5.0 * len(keys)), squeeze=False)
    for row_axes, (key, xlabel) in zip(axes, keys):
        for ax, info in zip(row_axes, infos):
            name = info["fixture"]
            cyc = curve(rows, name, "Cycles", "Cycles AO (PMJ)", key)
            ax.loglog([t for t, _ in cyc], [e for _, e in cyc], "-o", color="k", lw=2, label="Cycles AO bake")
            for (t, e), n in zip(cyc, SAMPLE_COUNTS):
                ax.annotate(str(n), (t, e), textcoords="offset points", xytext=(4, 4), fontsize=7)
            for s_ in SAMPLERS:
                c = curve(rows, name, "pvacc", s_, key)
                ax.loglog([t for t, _ in c], [e for _, e in c], styles[s_], marker="o", ms=4, color=colours[s_],
                          label="pvacc %s" % s_)
                if s_ == DEFAULT_SAMPLER:
                    for (t, e), n in zip(c, SAMPLE_COUNTS):
                        ax.annotate(str(n), (t, e), textcoords="offset points", xytext=(4, -10), fontsize=7,
                                    color=colours[s_])
                for r in rows:
                    if r["fixture"] == name and r["engine"] == "pvacc" and r["sampler"] == s_ and r["kind"] == "preset":
                        ax.loglog([r[key]], [r["rms"]], markers[r["setting"]],
                                  ms=10 if r["setting"] == "final" else 7, color=colours[s_], mec="k")
            for p_, m in markers.items():
                ax.plot([], [], m, color="grey", mec="k", label="preset %s" % p_)
            ax.set_title("%s: %dx%d image, %d PV texels" % (name, info["width"], info["height"], info["texels"]))
            ax.set_xlabel(xlabel)
            ax.set_ylabel("RMS error of Acc over PV texels")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=7, loc="upper right")
    fig.suptitle("Cycles AO bake vs pvacc, uniform sky, horizontal PV faces, against the closed form "
                 "(numbers = samples per texel)")
    fig.tight_layout()
    fig.savefig(os.path.join(args.out, "cycles.png"), dpi=100)
    plt.close(fig)


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="bench/cycles_compare.py")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--well-texel", type=float, default=1.0 / 128, help="texel size on the well (m)")
    ap.add_argument("--calculator-texel", type=float, default=0.00025, help="texel size on the calculator (m)")
    ap.add_argument("--reference-samples", type=int, default=65536,
                    help="stratified samples per texel of the calculator's reference run")
    ap.add_argument("--reference-seed", type=int, default=987654321)
    ap.add_argument("--min-total", type=float, default=2.0,
                    help="repeat a timed call while its runs took less than this (s)")
    ap.add_argument("--max-runs", type=int, default=3)
    args = ap.parse_args(argv)
    args.out = os.path.abspath(args.out)
    t0 = time.perf_counter()
    log("Blender %s, %s, pvacc %s, %d cores" % (bpy.app.version_string, platform.platform(),
                                                engine.version(), os.cpu_count()))
    results = {"infos": [], "rows": []}
    study("well", "WellCell", "WellWalls", args.well_texel, args, results)
    study("calculator", "Calculator", "Calculator", args.calculator_texel, args, results)
    tilted_demo(results)
    path = write(args, results, time.perf_counter() - t0)
    log("wrote %s and %s (%.0f s)" % (path, os.path.join(args.out, "cycles.png"), time.perf_counter() - t0))


if __name__ == "__main__":   # bench/cycles_scenes.py imports the helpers above
    main()
