"""Measured skies: an equirectangular image in Blender's world mapping as
pvacc's radiance map (core/skymap.py), checked through the library."""
import numpy as np
import pytest

from pvacc.core import engine, skymap


def blender_image(radiance_of, width=256, height=128):
    """An (H, W, 4) image in Blender's pixel order whose pixel shows radiance_of(direction),
    by the inverse of Blender's equirectangular mapping."""
    u = (np.arange(width) + 0.5) / width
    v = (np.arange(height) + 0.5) / height
    vv, uu = np.meshgrid(v, u, indexing="ij")
    phi, el = (uu - 0.5) * 2 * np.pi, (vv - 0.5) * np.pi
    d = np.stack([-np.cos(el) * np.cos(phi), np.cos(el) * np.sin(phi), np.sin(el)], axis=-1)
    img = np.zeros((height, width, 4))
    img[..., :3] = radiance_of(d)[..., None]
    img[..., 3] = 1
    return img, d


def test_blender_uv_inverts_the_image_mapping():
    _, d = blender_image(lambda d: d[..., 0])
    u, v = skymap.blender_uv(d.reshape(-1, 3))
    assert np.allclose(u.reshape(d.shape[:2])[0], (np.arange(256) + 0.5) / 256)
    assert np.allclose(v.reshape(d.shape[:2])[:, 0], (np.arange(128) + 0.5) / 128)


def test_north_sky_lights_the_north_wall_only():
    img, _ = blender_image(lambda d: ((d[..., 1] > 0) & (d[..., 2] > 0)).astype(float))
    m = skymap.to_pvacc_map(skymap.luminance(img))
    assert m.shape == (128, 256) and m.dtype == np.float32
    ctx = engine.Context()
    sky = engine.Sky(ctx, "map:north.exr", radiance_map=m)
    north, south = sky.open_accessibility((0, 1, 0)), sky.open_accessibility((0, -1, 0))
    east = sky.open_accessibility((1, 0, 0))
    # E_ref = pi/2 (half the sky), the north wall sees it all at cos: pi/2 -> Acc 1
    assert north == pytest.approx(1.0, abs=0.02)
    assert south == pytest.approx(0.0, abs=0.02)
    assert east == pytest.approx(0.5, abs=0.02)   # int of x over the x, y, z > 0 octant: pi/4, over pi/2


def test_luminance_and_srgb():
    assert skymap.luminance([[[1.0, 1.0, 1.0, 1.0]]])[0, 0] == pytest.approx(1.0)
    assert skymap.luminance([[[np.nan, -1, 0, 1]]])[0, 0] == 0
    assert skymap.srgb_to_linear(0.5) == pytest.approx(0.21404, abs=1e-5)


def test_map_names_are_parsed():
    assert engine.parse_sky("map:/tmp/Sky.exr") == "map:/tmp/Sky.exr"
    with pytest.raises(ValueError, match="map:FILE"):
        engine.parse_sky("map:")
