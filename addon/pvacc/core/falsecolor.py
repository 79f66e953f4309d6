"""False-colour views of Acc and their legend (pure numpy, no bpy)."""
import numpy as np

# viridis, sampled at 9 evenly spaced stops (matplotlib's colormap, sRGB)
_STOPS = np.array([
    [0.267004, 0.004874, 0.329415], [0.278826, 0.175490, 0.483397],
    [0.229739, 0.322361, 0.545706], [0.172719, 0.448791, 0.557885],
    [0.127568, 0.566949, 0.550556], [0.157851, 0.683765, 0.501686],
    [0.369214, 0.788888, 0.382914], [0.678489, 0.863742, 0.189503],
    [0.993248, 0.906157, 0.143936]])

DEFAULT_RANGE = (0.0, 1.0)
NO_DATA = np.array([0.5, 0.5, 0.5])  # grey where no PV texel was written


def colormap(values, vmin=0.0, vmax=1.0):
    """values (...) -> sRGB colours (..., 3) in [0, 1]."""
    v = np.asarray(values, dtype=np.float64)
    t = np.clip((v - vmin) / (vmax - vmin), 0.0, 1.0) * (len(_STOPS) - 1)
    t = np.where(np.isfinite(t), t, 0.0)
    i = np.minimum(t.astype(int), len(_STOPS) - 2)
    f = (t - i)[..., None]
    return _STOPS[i] * (1 - f) + _STOPS[i + 1] * f


def false_colour(acc_rgba, vmin=0.0, vmax=1.0):
    """(H, W, 4) Acc image (RGB = Acc, A = written) -> (H, W, 4) sRGB colours,
    opaque, grey where nothing was written."""
    acc = acc_rgba[..., 0]
    written = acc_rgba[..., 3] > 0.5
    out = np.empty(acc.shape + (4,), dtype=np.float32)
    out[..., :3] = NO_DATA
    out[written, :3] = colormap(acc[written], vmin, vmax)  # only the written texels: a fraction of the image
    out[..., 3] = 1.0
    return out


# 3x5 bitmap digits for the legend labels
_FONT = {
    "0": "111101101101111", "1": "010110010010111", "2": "111001111100111",
    "3": "111001111001111", "4": "101101111001001", "5": "111100111001111",
    "6": "111100111101111", "7": "111001010010010", "8": "111101111101111",
    "9": "111101111001111", ".": "000000000000010", "-": "000000111000000",
    # for units and titles (kWh/m2, Acc)
    "k": "100101110101101", "W": "101101101111101", "h": "100100111101101",
    "/": "001001010100100", "m": "000000111111101", "A": "010101111101101",
    "c": "000000111100111", " ": "000000000000000",
}


def _draw_text(img, text, x, y, scale, colour):
    """Draws text with its bottom-left corner at (x, y) (row 0 = bottom)."""
    for ch in text:
        bits = _FONT.get(ch)
        if bits is None:
            x += 4 * scale
            continue
        g = np.array([int(b) for b in bits], dtype=bool).reshape(5, 3)[::-1]  # bottom row first
        block = np.kron(g, np.ones((scale, scale), dtype=bool))
        h, w = block.shape
        sub = img[y:y + h, x:x + w]
        sub[block[:sub.shape[0], :sub.shape[1]]] = colour
        x += 4 * scale
    return x


def nice_maximum(value):
    """The smallest 1, 2 or 5 times a power of ten that is >= value (> 0)."""
    value = float(value)
    if not value > 0 or not np.isfinite(value):
        return 1.0
    power = 10.0 ** np.floor(np.log10(value))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * power >= value * (1 - 1e-12):
            return m * power
    return 10.0 * power


def legend(vmin=0.0, vmax=1.0, width=96, height=320, ticks=5, unit=None, digits=2):
    """A vertical colour bar with labelled ticks, (height, width, 4) sRGB,
    row 0 at the bottom (bpy's pixel order); unit (e.g. 'kWh/m2') on top."""
    if unit:
        height += 16
    img = np.ones((height, width, 4), dtype=np.float32)
    img[..., :3] = 0.12
    bar_x0, bar_x1 = 8, 32
    y0, y1 = 12, height - 12 - (16 if unit else 0)
    if unit:
        _draw_text(img, unit, 6, height - 14, 2, 1.0)
    t = (np.arange(y1 - y0) + 0.5) / (y1 - y0)
    colours = colormap(vmin + t * (vmax - vmin), vmin, vmax)
    img[y0:y1, bar_x0:bar_x1, :3] = colours[:, None, :]
    scale = 2
    for k in range(ticks):
        f = k / (ticks - 1)
        y = int(round(y0 + f * (y1 - y0 - 1)))
        img[y, bar_x1:bar_x1 + 6, :3] = 1.0
        label = ("%.*f" % (digits, vmin + f * (vmax - vmin)))
        ty = min(max(y - 5, 0), height - 5 * scale - 1)
        _draw_text(img, label, bar_x1 + 9, ty, scale, 1.0)
    return img
