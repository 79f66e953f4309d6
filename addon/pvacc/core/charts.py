"""A cell's monthly irradiation as a bar chart image (pure numpy: Blender has
no matplotlib).  (H, W, 4) sRGB, row 0 at the bottom (bpy's pixel order)."""
import numpy as np

from .falsecolor import _draw_text, nice_maximum

BACKGROUND = 0.12
SHADED = np.array([0.993248, 0.906157, 0.143936])   # viridis' top: what the cell receives
OPEN = np.array([0.35, 0.35, 0.38])                  # the same cell unshaded


def monthly_chart(values_kwh, open_kwh=None, width=480, height=240):
    """12 bars (kWh/m2 per month), each over a grey bar of the unshaded
    value when given; y axis from 0 to a round maximum with 5 labelled ticks,
    months numbered 1..12 below."""
    values = np.asarray(values_kwh, dtype=np.float64).reshape(12)
    top = nice_maximum(max(values.max(), np.max(open_kwh) if open_kwh is not None else 0.0))
    img = np.empty((height, width, 4), dtype=np.float32)
    img[..., :3] = BACKGROUND
    img[..., 3] = 1.0
    x0, x1, y0, y1 = 64, width - 10, 22, height - 26
    _draw_text(img, "kWh/m2", 6, height - 16, 2, 1.0)
    for k in range(5):                                   # grid and labels
        f = k / 4
        y = int(round(y0 + f * (y1 - y0)))
        img[y, x0:x1, :3] = 0.3 if k else 0.8
        label = ("%.0f" % (f * top)) if top >= 10 else ("%.1f" % (f * top))
        _draw_text(img, label, 6, max(y - 5, 0), 2, 1.0)
    slot = (x1 - x0) / 12.0
    for m in range(12):
        left = int(round(x0 + m * slot + 0.15 * slot))
        right = int(round(x0 + (m + 1) * slot - 0.15 * slot))
        if open_kwh is not None:
            h = int(round((y1 - y0) * np.clip(open_kwh[m] / top, 0, 1)))
            img[y0 + 1:y0 + 1 + h, left - 2:right + 2, :3] = OPEN
        h = int(round((y1 - y0) * np.clip(values[m] / top, 0, 1)))
        img[y0 + 1:y0 + 1 + h, left:right, :3] = SHADED
        label = "%d" % (m + 1)
        _draw_text(img, label, int((left + right) / 2 - 2 * len(label)), 6, 2, 1.0)
    return img
