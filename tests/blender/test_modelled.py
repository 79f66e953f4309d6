"""Model only what the scene requires, and show it (issue 4, item 6): the
bake report says what went into the ray-tracing scene and what was left out
(hidden, excluded, unable to shade any PV face), and rays are spent only on
the sky terms that carry light."""
import bpy
import numpy as np
import pytest

from conftest import open_fixture
from test_extremes import K, add_plate, assert_finite, combined, run_points
from pvacc.core.options import BakeOptions

SCENE_KEYS = ("mesh_count", "instance_count", "world_triangle_count", "stored_triangle_count",
              "embree_bytes")


def scene_info(report):
    return {k: report["modelled"]["scene"][k] for k in SCENE_KEYS}


# ------------------------------------------------ a ground plane below the PV faces

def _curved(ground, albedo):
    open_fixture("curved")
    if ground:
        add_plate("Ground", 200.0, 0.0)       # the element's lowest edge is at z = 0.05
    return run_points(BakeOptions(samples=128, texel_size=0.004, albedo=albedo, seed=3))


def test_ground_plane_below_pv_is_culled_over_black_ground():
    without, _, without_pts = _curved(False, 0.0)
    culled, _, culled_pts = _curved(True, 0.0)
    m = culled["modelled"]
    assert m["objects_unable_to_shade"] == ["Ground"]
    assert "Ground" not in m["objects_included"] and m["objects_included"] == ["CurvedPV"]
    # not in the ray-tracing scene: the scene is the one without the plane ...
    assert scene_info(culled) == scene_info(without)
    # ... so the results are the same, texel by texel
    assert np.array_equal(culled_pts["acc"], without_pts["acc"])
    assert np.array_equal(culled_pts["acc_stderr"], without_pts["acc_stderr"])
    assert [c["acc_mean"] for c in culled["cells"]] == [c["acc_mean"] for c in without["cells"]]
    assert culled["rays"]["ground_rays"] == 0


def test_ground_plane_is_kept_when_the_ground_reflects():
    """With albedo > 0 rays go down, and the plane (an occluder, black) blocks
    the light of the model's reflecting ground: it is kept, and it matters."""
    without, _, _ = _curved(False, 0.3)
    kept, _, _ = _curved(True, 0.3)
    black, _, _ = _curved(False, 0.0)
    m = kept["modelled"]
    assert m["objects_unable_to_shade"] == []
    assert "Ground" in m["objects_included"]
    assert scene_info(kept)["world_triangle_count"] == scene_info(without)["world_triangle_count"] + 2
    # rays go down only where something can block them: the plane (without
    # it, the half cylinder alone, the ground's light is known: no ray)
    assert kept["rays"]["ground_rays"] > 0 and without["rays"]["ground_rays"] == 0
    for a, b, c in zip(without["cells"], kept["cells"], black["cells"]):
        # the reflecting ground adds light to the tilted facets ...
        assert a["acc_mean"] > c["acc_mean"] + K * combined(a, c)
        # ... which the plane takes away again: with it, as over a black ground
        assert b["acc_mean"] < a["acc_mean"] - K * combined(a, b)
        assert abs(b["acc_mean"] - c["acc_mean"]) <= K * combined(b, c)
        print("cell %d: albedo 0.3 open %.4f, with the ground plane %.4f, albedo 0 %.4f"
              % (a["cell"], a["acc_mean"], b["acc_mean"], c["acc_mean"]))


# -------------------------------------------------------- hidden and excluded
# One rule, Cycles' bake's (issue 11): what renders is modelled.  Hidden in
# the viewport still renders; disabled in renders does not.

def _hide_viewport(ob):
    ob.hide_viewport = True


def _hide_eye(ob):
    ob.hide_set(True)


def _hide_render(ob):
    ob.hide_render = True


def _move_to_new_collection(ob):
    coll = bpy.data.collections.new("Hidden stuff")
    bpy.context.scene.collection.children.link(coll)
    for c in list(ob.users_collection):
        c.objects.unlink(ob)
    coll.objects.link(ob)
    return coll


def _excluded_collection(ob):
    coll = _move_to_new_collection(ob)
    bpy.context.view_layer.layer_collection.children[coll.name].exclude = True


def _collection_render_off(ob):
    _move_to_new_collection(ob).hide_render = True


def _collection_viewport_off(ob):
    _move_to_new_collection(ob).hide_viewport = True


def _collection_eye(ob):
    coll = _move_to_new_collection(ob)
    bpy.context.view_layer.layer_collection.children[coll.name].hide_viewport = True


NOT_RENDERED = {"hide_render": _hide_render, "excluded collection": _excluded_collection,
                "collection disabled in renders": _collection_render_off}
VIEWPORT_ONLY = {"viewport (monitor)": _hide_viewport, "viewport (eye)": _hide_eye,
                 "collection disabled in viewports": _collection_viewport_off,
                 "collection hidden (eye)": _collection_eye}
HIDE = dict(NOT_RENDERED, **VIEWPORT_ONLY)


def _well_with_lid(hide=None, **kw):
    """The well with a large lid above it (a heavy occluder), hidden by `hide`."""
    open_fixture("well")
    if hide is not None:
        lid = add_plate("Lid", 3.0, 1.2, centre=(0.5, 0.5))
        lid.data.vertices.foreach_set("co", np.array(
            [v.co[:] for v in lid.data.vertices][::-1], np.float32).ravel())  # facing down
        lid.data.update()
        if hide:
            HIDE[hide](lid)
        bpy.context.view_layer.update()
    return run_points(BakeOptions(samples=64, texel_size=1.0 / 16, seed=2, **kw))


def test_visible_lid_shades():
    base, _, _ = _well_with_lid(None)
    lid, _, _ = _well_with_lid("")
    assert "Lid" in lid["modelled"]["objects_included"]
    assert lid["modelled"]["objects_hidden"] == []
    assert lid["cells"][0]["acc_mean"] < base["cells"][0]["acc_mean"] - 0.1


@pytest.mark.parametrize("how", sorted(NOT_RENDERED))
def test_objects_not_rendered_are_not_traced_and_are_listed(how):
    base, _, base_pts = _well_with_lid(None)
    rep, _, pts = _well_with_lid(how)
    m = rep["modelled"]
    assert "Lid" not in m["objects_included"] and "Lid" not in m["instances_included"]
    assert m["objects_hidden"] == ["Lid"], m
    assert any("'Lid'" in n and "not rendered" in n for n in m["notes"]), m["notes"]
    assert scene_info(rep) == scene_info(base)
    assert np.array_equal(pts["acc"], base_pts["acc"])


@pytest.mark.parametrize("how", sorted(VIEWPORT_ONLY))
def test_objects_hidden_in_the_viewport_still_occlude(how):
    """They render, so they shade the PV cells: the bake equals the visible lid's, ray for ray."""
    visible, _, visible_pts = _well_with_lid("")
    rep, _, pts = _well_with_lid(how)
    m = rep["modelled"]
    assert "Lid" in m["objects_included"] and m["objects_hidden"] == []
    assert scene_info(rep) == scene_info(visible)
    assert np.array_equal(pts["acc"], visible_pts["acc"])


def test_excluded_objects_are_not_traced_and_are_listed():
    base, _, base_pts = _well_with_lid(None)
    for kw in ({"excluded": ["Lid"]}, {}):
        open_fixture("well")
        lid = add_plate("Lid", 3.0, 1.2, centre=(0.5, 0.5))
        if not kw:
            lid.pvacc.exclude = True
        rep, _, pts = run_points(BakeOptions(samples=64, texel_size=1.0 / 16, seed=2, **kw))
        m = rep["modelled"]
        assert m["objects_excluded"] == ["Lid"] and "Lid" not in m["objects_included"]
        assert m["objects_hidden"] == []
        assert scene_info(rep) == scene_info(base)
        assert np.array_equal(pts["acc"], base_pts["acc"])


# ------------------------------------------------------- rays per sky term

def test_rays_are_spent_only_where_light_comes_from():
    open_fixture("curved")
    runs = {}
    for name, kw in {"black ground": dict(albedo=0.0),
                     "albedo 0.3": dict(albedo=0.3),
                     "sun beam": dict(albedo=0.0, sun_beam=True, sun_beam_ratio=4.0,
                                      sun_altitude=40.0)}.items():
        # The half cylinder alone cannot shade itself: with the occluder
        # bounds no direction needs a ray, and every texel is its open value.
        bounded, _, bounded_pts = run_points(BakeOptions(samples=64, texel_size=0.004, seed=1, **kw))
        assert bounded["rays_traced"] == 0, name
        # (only the few cells that cross the horizon are sampled, without rays;
        # 16 batches: t with 15 degrees of freedom, 0.12 % beyond 4 sigma)
        z = np.abs(bounded_pts["sf"] - 1) / np.maximum(bounded_pts["sf_stderr"], 1e-300)
        print("%s: share within 2 sigma %.4f, within 4 sigma %.5f, largest %.2f, of %d texels"
              % (name, np.mean(z <= 2), np.mean(z <= 4), z.max(), len(z)))
        assert 0.9 <= np.mean(z <= 2) and np.mean(z <= 4) >= 0.995, name
        # Which sky terms cost rays: traced as without the bounds.
        rep, _, pts = run_points(BakeOptions(samples=64, texel_size=0.004, seed=1, occluder_bounds=False, **kw))
        assert_finite(rep, pts)
        r = rep["rays"]
        assert rep["rays_traced"] == r["sky_rays"] + r["ground_rays"] + r["sun_rays"]
        assert r["sky_rays"] > 0
        runs[name] = r
        print("%s: %s, %d texels" % (name, r, rep["modelled"]["texels_traced"]))
    # a black ground costs no rays; the tilted facets' downward directions are skipped
    assert runs["black ground"]["ground_rays"] == 0
    assert runs["black ground"]["skipped_samples"] > 0
    assert runs["albedo 0.3"]["ground_rays"] > 0
    # the same hemisphere directions: the ground's share is traced instead of skipped
    assert runs["albedo 0.3"]["ground_rays"] + runs["albedo 0.3"]["sky_rays"] >= \
        runs["black ground"]["sky_rays"] + runs["black ground"]["ground_rays"]
    # the sun beam costs rays only when it is on
    assert runs["black ground"]["sun_rays"] == 0 and runs["albedo 0.3"]["sun_rays"] == 0
    assert runs["sun beam"]["sun_rays"] > 0 and runs["sun beam"]["ground_rays"] == 0


def test_horizontal_face_spends_no_ground_rays_even_with_albedo():
    """An upward face sees no ground: albedo > 0 adds no ground rays to the
    well's cell (and its texel count is the number of texels traced)."""
    open_fixture("well")
    rep, prep, _ = run_points(BakeOptions(samples=32, texel_size=1.0 / 16, seed=1, albedo=0.5))
    assert rep["rays"]["ground_rays"] == 0 and rep["rays"]["sun_rays"] == 0
    assert rep["modelled"]["texels_traced"] == 16 * 16 == len(prep.plans[0].covered)
    assert rep["rays"]["sky_rays"] >= 32 * 16 * 16
    assert rep["rays"]["skipped_samples"] == 0      # no direction of an upward face is below the horizon


# ------------------------------------------- identical evaluated geometry is stored once

def test_linked_duplicates_with_modifiers_share_one_mesh():
    """Linked duplicates of an object with a modifier (a subdivided tree crown,
    say) evaluate to the same mesh: stored once, placed many times; a copy
    with a different modifier setting is stored on its own; a text object
    occludes too (its evaluated mesh)."""
    open_fixture("well")
    bpy.ops.mesh.primitive_cube_add(size=0.2, location=(3.0, 0.0, 0.5))
    first = bpy.context.active_object
    first.modifiers.new("Subdivision", 'SUBSURF').render_levels = 2
    for k in range(1, 6):
        dup = first.copy()              # linked: same mesh data, same modifier stack
        dup.location = (3.0 + k, 0.0, 0.5)
        bpy.context.collection.objects.link(dup)
    other = first.copy()
    other.modifiers["Subdivision"].levels = 1
    other.modifiers["Subdivision"].render_levels = 1   # the bake evaluates render settings
    other.location = (3.0, 2.0, 0.5)
    bpy.context.collection.objects.link(other)
    bpy.ops.object.text_add(location=(0.5, 0.5, 3.0))
    bpy.context.view_layer.update()
    report, _, _ = run_points(BakeOptions(samples=16, texel_size=0.25, seed=1))
    s = report["modelled"]["scene"]
    m = report["modelled"]
    cube = 6 * 16 * 2            # subdivided twice: 16 quads a side, 2 triangles each
    cube1 = 6 * 4 * 2
    # WellCell, WellWalls, one shared crown, the level-1 copy, the text
    assert s["mesh_count"] == 5
    assert s["instance_count"] == 2 + 6 + 1 + 1
    assert s["world_triangle_count"] - s["stored_triangle_count"] == 5 * cube
    assert "Text" in m["objects_included"]
    assert s["stored_triangle_count"] > 2 + 8 + cube + cube1   # + the text's triangles
