"""The presets' paired tiles (quality.PAIR_FACTOR, the default under a preset)
on a fixture whose texels mostly see open sky past occluders the bounds cannot
rule out (the calculator's keys): each texel keeps its preset's target about
as well as without tiles, and an estimate past its physical bound (a member's
control variate can push a nearly open texel above 1) is so by its noise only."""
import numpy as np
import pytest

from conftest import open_fixture
from test_extremes import add_plate, cells_by_key, run_points
from pvacc.core.options import BakeOptions
from pvacc.core.quality import PAIR_FACTOR, QUALITY_PRESETS


def bake(quality, paired_tiles):
    scene = open_fixture("calculator")
    opts = BakeOptions(quality=quality, texel_size=scene.pvacc.texel_size, seed=3, paired_tiles=paired_tiles)
    report, _, pts = run_points(opts)
    return report, pts


@pytest.mark.parametrize("quality", ["draft", "preview"])
def test_paired_presets_keep_the_texel_target(quality):
    """Open texels keep their whole rare-event floor (nothing says which of their possible events the
    reference shares), so the reference must size their shared run for it: sized for the floor scaled by
    the tiles' variance ratio instead, 15 % of the calculator's texels came out above twice the draft target
    (0.6 % without tiles), each with the 32 samples of the reference's shortest run."""
    target = QUALITY_PRESETS[quality]["target_stderr"]
    report, paired = bake(quality, -1)
    assert report["samples"]["paired_tiles"] == PAIR_FACTOR
    _, plain = bake(quality, 0)
    over = {name: float(np.mean(p["acc_stderr"] > 2 * target)) for name, p in (("paired", paired), ("plain", plain))}
    assert over["paired"] <= max(2 * over["plain"], 0.005), over
    # and the tiles do what they are for: smaller texel errors than without them
    assert np.sqrt(np.mean(paired["acc_stderr"] ** 2)) < np.sqrt(np.mean(plain["acc_stderr"] ** 2))


def test_paired_estimates_past_the_bound_only_by_their_noise():
    """A member's estimate is its own mean plus its reference's correction (mean 0), which can lie past
    1 where the texel is nearly open; that is noise, not bias: within 4 of the texel's own sigma.  Without
    tiles every estimate is a mean of values in [0, 1]."""
    _, paired = bake("draft", -1)
    _, plain = bake("draft", 0)
    assert 0 <= plain["acc"].min() and plain["acc"].max() <= 1 + 1e-9
    acc, s = paired["acc"], paired["acc_stderr"]
    past = (acc > 1) | (acc < 0)
    excess = np.maximum(acc - 1, -acc)[past]
    assert np.all(excess <= 4 * s[past]), (excess.max(), s[past].min())


def test_panel_toggle_turns_the_tiles_off():
    """The panel's Paired Tiles (Advanced, presets only): on by default, the preset's factor in the bake's
    report; off, the bake runs without tiles (the operator, headless, as a user presses Bake)."""
    import json
    import bpy
    scene = open_fixture("well")
    scene.pvacc.quality = "draft"
    assert scene.pvacc.paired_tiles and scene.pvacc.to_options(bpy.context).validate().pair_factor() == PAIR_FACTOR
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert json.loads(scene.pvacc.last_report)["samples"]["paired_tiles"] == PAIR_FACTOR
    scene.pvacc.paired_tiles = False
    assert scene.pvacc.to_options(bpy.context).validate().pair_factor() == 0
    assert bpy.ops.pvacc.bake() == {'FINISHED'}
    assert json.loads(scene.pvacc.last_report)["samples"]["paired_tiles"] == 0


@pytest.mark.parametrize("alt", [0.0, 1.0, 45.0])
def test_paired_presets_with_the_sun_near_the_horizon(alt):
    """CIE 12 with the sun's beam from the horizon up, at draft (tiles on, the default) and with the tiles
    off: every cell agrees within 4 combined sigma, an open plate stays at Acc = 1 within 4 of its sigma,
    and the tiles keep the texel target about as well as without them."""
    open_fixture("well")
    add_plate("OpenPlate", 0.5, 1.5, cell=1, centre=(3.0, 0.5))
    res, pts = {}, {}
    for factor in (-1, 0):
        report, _, p = run_points(BakeOptions(sky="cie:12", sun_altitude=alt, sun_azimuth=200.0, sun_beam=True,
                                              sun_beam_ratio=5.0, quality="draft", texel_size=1.0 / 16, seed=4,
                                              paired_tiles=factor))
        assert report["samples"]["paired_tiles"] == (PAIR_FACTOR if factor else 0)
        res[factor], pts[factor] = cells_by_key(report), p
    for key, a in res[-1].items():
        b = res[0][key]
        combined = np.hypot(a["acc_mean_stderr"], b["acc_mean_stderr"])
        assert abs(a["acc_mean"] - b["acc_mean"]) <= 4 * combined + 1e-12, (alt, key, a["acc_mean"], b["acc_mean"])
        assert a["acc_mean_stderr"] <= QUALITY_PRESETS["draft"]["cell_target_stderr"] + 1e-12, (alt, key)
    plate = res[-1][("OpenPlate", 1)]
    assert abs(plate["acc_mean"] - 1.0) <= 4 * plate["acc_mean_stderr"] + 1e-9, (alt, plate)
    target = QUALITY_PRESETS["draft"]["target_stderr"]
    over = [float(np.mean(pts[f]["acc_stderr"] > 2 * target)) for f in (-1, 0)]
    assert over[0] <= max(2 * over[1], 0.005), (alt, over)
