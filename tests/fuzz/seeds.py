"""Seed inputs for the fuzz targets, in the byte layout of fuzz_input.h, taken
from the C tests' scenes: the well, a unit quad in two triangles, touching UV
islands, every CIE sky type, cells with and without weights.

    python3 tests/fuzz/seeds.py OUT_DIR      # writes OUT_DIR/<target>/seed_*
"""
import os
import struct
import sys


def u8(*v):
    return bytes(x & 0xFF for x in v)


def grid(*coords):
    """Small-mode coordinates: value = (byte - 128) / 32."""
    return bytes(max(0, min(255, int(round(c * 32 + 128)))) for c in coords)


def f64(*v):
    return struct.pack("<%dd" % len(v), *v)


def u32(*v):
    return struct.pack("<%dI" % len(v), *v)


def scene_seeds():
    well_v = [0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0, 0, .5, 1, 0, .5, 1, 1, .5, 0, 1, .5]
    well_t = [0, 1, 5, 0, 5, 4, 1, 2, 6, 1, 6, 5, 2, 3, 7, 2, 7, 6, 3, 0, 4, 3, 4, 7]
    add = u8(0, 8, 8) + grid(*well_v) + u8(*well_t)
    place = u8(1, 0, 1) + grid(*[0] * 12)
    moved = u8(1, 0, 0) + grid(1, 0, 0, 2, 0, 1, 0, 0, 0, 0, 1, -3)
    pts = grid(*[0.5, 0.5, 0] * 4) + grid(*[0, 0, 1] * 4)
    return {
        "well": u8(0) + add + place + u8(2) + pts,
        "instanced": u8(0) + add + place + moved + u8(3, 2, 3) + pts,
        "late_add": u8(0) + add + place + u8(2) + add,
        "bad_index": u8(0, 0, 3, 1) + grid(0, 0, 0, 1, 0, 0, 0, 1, 0) + u8(0, 1, 3),
    }


def sky_seeds():
    seeds = {"uniform": u8(0, 0, 40, 1, 64, 0) + grid(0, 0, 1, 0.5, 0.5, 0.5)}
    for t in range(1, 16):
        seeds["cie_%d" % t] = u8(0, 1) + u32(t) + u8(85) + grid(1.0) + u8(20, 1, 120) + grid(2.0) + u8(24) \
            + grid(0, 0, 1, 0.3, -0.2, 0.9, 0, 1, 0.01, 0, 0, -1)
    seeds["moon_spencer"] = u8(0, 2, 0, 0) + grid(0, 0, 1)
    seeds["tabulated"] = u8(0, 3, 4, 2) + u8(*range(16, 24)) + u8(50, 1, 200) + grid(-1.0) + u8(8) + grid(0, 0, 1)
    return seeds


def job_seeds():
    def points(n, cells):
        out = b""
        for i in range(n):
            u, v = ((i % 7) + 0.5) / 7, ((i * 3 % 5) + 0.5) / 5
            # positions are stored as (value - 0.5) * 8 in small mode
            out += grid((u - 0.5) * 8, (v - 0.5) * 8, -4.0) + grid(0, 0.25 if i % 3 == 0 else 0, 1)
            out += u8(64, 16, i % cells)
        return out

    def settings(sampler, samples):
        return u8(sampler, 0, 2) + struct.pack("<Q", 7) + u8(samples, 32, 64, 4)

    square = lambda x, y, s: grid(*[(c - 0.5) * 8 for c in (x, y, 0, x + s, y, 0, x + s, y + s, 0)]) + \
        grid(*[(c - 0.5) * 8 for c in (x, y, 0, x + s, y + s, 0, x, y + s, 0)])
    foot = u8(*[2] * 6) + b"".join(square(i / 7, 0.2, 0.1) for i in range(6))
    return {
        "fixed_uniform": u8(4 | 8 | 16, 6, 3) + points(6, 3) + settings(2, 32) + u8(0, 0),
        "adaptive_cie_beam": u8(2 | 4 | 8 | 32, 6, 3) + points(6, 3) + settings(3, 0)[:-4] + u8(0, 20, 16, 64, 4)
        + u8(1) + u8(*[10] * 6) + u8(0),
        "footprints": u8(4 | 8, 6, 3) + points(6, 3) + settings(1, 16) + u8(0, 1) + foot,
        "defaults": u8(64, 2, 1) + points(2, 1),
    }


def texel_seeds():
    quad = [0, 0, 1, 0, 1, 1, 0, 0, 1, 1, 0, 1]
    uv = lambda *c: bytes(int(round(x * 128 + 64)) for x in c)
    return {
        "quad_4x4": u8(0, 4, 4, 2) + uv(*quad) + u8(2, 0, 1) + u8(1, 2),
        "quad_aligned_8x8": u8(2, 8, 8, 2) + uv(*[x * 0.5 for x in quad]) + u8(1, 0, 0) + u8(3, 1),
        "touching_islands": u8(4, 5, 3, 4) + uv(0, 0, .5, 0, .5, .5, 0, 0, .5, .5, 0, .5,
                                              .5, 0, 1, 0, 1, .5, .5, 0, 1, .5, .5, .5) + u8(0, 2, 1),
        "outside": u8(0, 6, 6, 1) + uv(-.4, -.4, 1.3, 0.1, 0.2, 1.4) + u8(1, 0, 1, 4),
    }


def cell_seeds():
    vals = lambda n: b"".join(u8(100 + 7 * i, 5, 90 + 3 * i, 5, 16 + i, i % 3) for i in range(n))
    return {"three_cells": u8(0, 0x3F, 12, 3) + vals(12),
            "acc_only": u8(0, 1, 5, 1) + vals(5),
            "empty_cell": u8(0, 0x31, 4, 4) + vals(4)}


def weather_seeds():
    """The first records of the TMY3 file the tests read, behind a date/place prefix."""
    here = os.path.dirname(os.path.abspath(__file__))
    with open(os.path.join(here, "..", "data", "chicago.epw"), "rb") as f:
        head = b"".join(f.readline() for _ in range(40))
    prefix = u8(103, 6, 21) + grid(0.0, 41.98 / 25, -87.92 / 50)
    return {"chicago_head": prefix + head, "location_only": prefix + head.split(b"\n")[0] + b"\n"}


def electrical_seeds():
    """Default cells (every field byte 0): a 60-cell module in 3 groups with
    one shaded cell, two strings of two modules, a module without bypass
    diodes; layout as in tests/fuzz/fuzz_electrical.c."""
    models = u8(*[0] * 26)  # two models, every field at its default (13 bytes each)
    head = u8(0) + models + grid(0.5) + u8(125) + grid(1.0, -1.0) + u8(32)
    module60 = u8(24, 3, 8, 8, 0x7F & 8, 0)  # 24 cells (the target's maximum), groups 8, 8, rest
    one = head + u8(0) + module60 + u8(1, 1, 0) + u8(0x30) + u8(125) * 23 + u8(60) + u8(8)
    two = head + u8(3) + module60 * 4 + u8(2, 2, 0, 1, 2, 2, 3) + u8(0x3C) + u8(120, 125) * 60 + u8(8)
    chain = head + u8(0) + u8(12, 0, 0) + u8(1, 1, 0) + u8(0x2C) + u8(125) * 5 + u8(40) + u8(125) * 6 + u8(4)
    return {"module_one_shaded": one, "two_strings": two, "no_bypass": chain}


def sky_file_seeds():
    """The smallest weather sky file pvacc_sky_read_weather takes (csrc/sky_file.c):
    one column, a row above and one below the horizon, one hour, one sun."""
    import struct
    header = b"PVACC-WEATHER-SKY".ljust(24, b"\0") + struct.pack("<8I", 1, 0x01020304, 1, 2, 1, 145, 1, 0)
    body = struct.pack("<3d", 1.0, 0.0, -1.0) + struct.pack("<2f", 10.0, 2.0) + struct.pack("<h", 144)
    body += struct.pack("<3d", 0.6, 0.0, 0.8) + struct.pack("<d", 500.0) + struct.pack("<I", 0)
    body += struct.pack("<146f", *([0.0] * 144 + [1.0, 1.0]))
    return {"smallest": header + body}


TARGETS = {"fuzz_scene": scene_seeds, "fuzz_sky": sky_seeds, "fuzz_job": job_seeds,
           "fuzz_texels": texel_seeds, "fuzz_cells": cell_seeds, "fuzz_weather": weather_seeds,
           "fuzz_electrical": electrical_seeds, "fuzz_sky_file": sky_file_seeds}


def main(out):
    for target, make in TARGETS.items():
        d = os.path.join(out, target)
        os.makedirs(d, exist_ok=True)
        for name, data in make().items():
            with open(os.path.join(d, "seed_%s" % name), "wb") as f:
                f.write(data)


if __name__ == "__main__":
    main(sys.argv[1])
