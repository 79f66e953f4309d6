"""Measured and indoor skies: an equirectangular image as pvacc's tabulated
radiance map (pure numpy, no bpy).

The image is read the way Blender's Environment Texture maps it onto the
world, so what a designer sees as the world in Blender is the sky pvacc
bakes with: +Z up, the image's rows from the nadir (first row of Blender's
pixel buffer, the bottom) to the zenith (last row), and its centre column
facing -X, the quarter column facing -Y (south), the three-quarter column
facing +Y (north).  Radiance is the luminance of the pixel's linear RGB
(Rec. 709 weights 0.2126, 0.7152, 0.0722); Acc is a ratio, so its unit does
not matter.  The lower half (below the horizon) is the ground the map sees.
"""
import numpy as np

LUMINANCE = np.array([0.2126, 0.7152, 0.0722])


def srgb_to_linear(values):
    """The sRGB transfer function undone (IEC 61966-2-1)."""
    v = np.asarray(values, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def luminance(pixels):
    """(H, W, 3 or 4) linear RGB(A) -> (H, W) luminance, negatives and NaN as 0."""
    p = np.asarray(pixels, dtype=np.float64)
    y = p[..., :3] @ LUMINANCE
    return np.where(np.isfinite(y) & (y > 0), y, 0.0)


def blender_uv(directions):
    """Blender's equirectangular (u, v) in [0, 1) of unit directions (N, 3)."""
    d = np.asarray(directions, dtype=np.float64)
    u = np.arctan2(d[:, 1], -d[:, 0]) / (2 * np.pi) + 0.5
    v = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1])) / np.pi + 0.5
    return np.mod(u, 1.0), np.clip(v, 0.0, 1.0)


def to_pvacc_map(image_luminance, width=None, height=None):
    """An equirectangular image (H, W) in Blender's pixel order (row 0 at the
    bottom) -> pvacc's map (height, width) float32: row 0 the zenith, rows of
    equal zenith-angle width, column 0 north, columns towards east (pvacc.h,
    pvacc_sky_create_tabulated).  Nearest-pixel resampling at the image's own
    resolution by default."""
    img = np.asarray(image_luminance, dtype=np.float64)
    h, w = img.shape
    width, height = width or w, height or h
    zenith = np.pi * (np.arange(height) + 0.5) / height
    azimuth = 2 * np.pi * (np.arange(width) + 0.5) / width
    z, a = np.meshgrid(zenith, azimuth, indexing="ij")
    d = np.stack([np.sin(z) * np.sin(a), np.sin(z) * np.cos(a), np.cos(z)], axis=-1).reshape(-1, 3)
    u, v = blender_uv(d)
    col = np.minimum((u * w).astype(np.intp), w - 1)
    row = np.minimum((v * h).astype(np.intp), h - 1)
    return np.ascontiguousarray(img[row, col].reshape(height, width), dtype=np.float32)
