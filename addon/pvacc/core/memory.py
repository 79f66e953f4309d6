"""What a bake will need in memory, checked against what the machine has,
before any large array is made (pure Python; no bpy).

The figures are measured peaks of this code (docs/addon.md, "Memory"): the
planning of a PV object's texel footprints, the native job's copy of the
points and the result images, per texel.
"""
import math
import os

# Peak bytes per sample point (a covered texel): footprint planning in numpy
# and the native fragments, then the job's own arrays and the per-point
# results.  Measured: planning's traced peak 650 bytes per point
# (tests/python/test_geometry.py, made a chunk of fragments at a time); a
# whole headless bake of the dwelling at 1 cm texels, its images included,
# about 630 bytes per point beyond Blender's idle (docs/memory.md; 1500
# before the chunks and the hand-over of the job's inputs).  Rounded up to
# cover the planning of one large object.
BYTES_PER_POINT = 900
# Per texel of an image, covered or not: float RGBA Acc and colour images, the
# dilation's copy and Blender's own pixel buffers.
BYTES_PER_IMAGE_TEXEL = 96


def estimate(points, image_texels):
    return int(points * BYTES_PER_POINT + image_texels * BYTES_PER_IMAGE_TEXEL)


def _read_int(path):
    try:
        with open(path) as f:
            text = f.read().strip()
        return None if text == "max" else int(text)
    except (OSError, ValueError):
        return None


def available_bytes():
    """Memory this process may still take: the kernel's MemAvailable, bounded
    by the cgroup's limit when there is one (containers, CI).  None if unknown
    (not Linux)."""
    avail = None
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    avail = int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    limit = _read_int("/sys/fs/cgroup/memory.max")
    used = _read_int("/sys/fs/cgroup/memory.current")
    if limit is not None and used is not None:
        room = max(limit - used, 0)
        avail = room if avail is None else min(avail, room)
    return avail


def fitting_texel_size(texel_size, needed, budget):
    """Points scale with 1/texel^2: the texel size at which `needed` bytes
    shrink to `budget`."""
    return texel_size * math.sqrt(needed / max(budget, 1)) * 1.01


def gigabytes(n):
    return "%.1f GB" % (n / 1e9) if n >= 1e8 else "%.0f MB" % (n / 1e6)


def environment_override():
    """PVACC_MEMORY_LIMIT (bytes) replaces the machine's figure: for tests, and
    for users who share the machine with other work."""
    v = os.environ.get("PVACC_MEMORY_LIMIT")
    try:
        return int(float(v)) if v else None
    except ValueError:
        return None
