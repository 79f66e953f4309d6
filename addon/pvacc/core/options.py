"""Bake options as a plain object (shared by the panel, the operators and the
CLI; no bpy)."""
import math
from dataclasses import dataclass, field, asdict

import os

from . import engine, irradiation
from .quality import EXTREME_BUDGET, PAIR_FACTOR, batch_count, pair_factor

MAX_SAMPLES = 1 << 30       # directions per texel: far beyond any preset, well inside 32 bits
MAX_MARGIN = 4096
MAX_IMAGE_SIDE = 65536      # PVACC_TEXELS_MAX_SIDE
MIN_IMAGE_SIDE = 8          # geometry.MIN_SIDE: the smallest image baked


def _integer(name, value, low, high, note=""):
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ValueError("%s %r: must be an integer in %d..%d%s"
                         % (name, value, low, high, " (%s)" % note if note else ""))


@dataclass
class BakeOptions:
    sky: str = "uniform"            # uniform | moon-spencer | cie:N
    sun_altitude: float = 45.0      # degrees above the horizon
    sun_azimuth: float = 180.0      # degrees from north towards east
    albedo: float = 0.0
    sun_beam: bool = False
    sun_beam_ratio: float = 4.0     # direct normal / diffuse horizontal
    samples: int = 0                # > 0: fixed sample count per point
    quality: str = "preview"        # draft | preview | final | reference (adaptive), if samples == 0
    sampler: str = "auto"           # auto | cosine | cosine-stratified | sky-importance
    target_stderr: float = 0.0      # > 0 overrides the preset's target
    texel_size: float = 0.01        # metres
    margin: int = 2                 # texels of dilation around each island
    uv_map: str = ""                # "" = each object's active render UV map
    seed: int = 1
    threads: int = 0
    max_image_side: int = 8192
    excluded: list = field(default_factory=list)  # object names not used as occluders
    write_images: bool = True
    weather: str = ""               # EPW file: irradiation over a period instead of one sky
    period: str = "annual"          # annual | month:N
    series_rays: int = 32           # rays per cell and daylight hour for the hourly series
    occluder_bounds: bool = True    # open sky needs no ray (False: trace every ray, as before)
    pooled_stderr: bool = True      # texel error bars pooled with their neighbours' (False: each its own batches')
    batches: int = 0                # batches per estimate: 0 = 16 (quality.batch_count); fewer stratify better
    extreme_budget: float = EXTREME_BUDGET  # a cell's extremes cost at most this x its main pass (0: no cap)
    paired_tiles: int = -1          # paired tiles' reference factor (--paired-tiles); 0: off;
                                    # -1: the default (quality.PAIR_FACTOR under a preset, off otherwise)

    def batch_count(self):
        """The batches behind each point's estimate (quality.batch_count)."""
        return batch_count(self.batches)

    def pair_factor(self):
        """The paired tiles' reference factor this bake runs with (0: none;
        quality.pair_factor)."""
        return pair_factor(self.paired_tiles, self.samples == 0)

    def validate(self):
        """Checks every value before any work starts; raises ValueError naming it.
        Integers are range-checked here because the library takes them as
        fixed-width integers (a sample count of 2^32 would wrap to 0)."""
        if self.sky == "weather":   # the panel's choice: the file gives the skies
            if not self.weather:
                raise ValueError("weather file: none chosen (Sky > Weather File)")
            self.sky = "uniform"
        self.sky = engine.parse_sky(self.sky)
        _integer("samples", self.samples, 0, MAX_SAMPLES, "0 = a quality preset")
        _integer("margin", self.margin, 0, MAX_MARGIN)
        _integer("seed", self.seed, 0, 2 ** 64 - 1)
        _integer("threads", self.threads, 0, 1024, "0 = all cores")
        if self.batches:
            _integer("batches", self.batches, engine.MIN_BATCHES, 16, "0 = the default, 16")
        _integer("paired tiles", self.paired_tiles, -1, engine.MAX_PAIR_FACTOR,
                 "0 = off, -1 = the default: %d under a preset" % PAIR_FACTOR)
        _integer("max image side", self.max_image_side, MIN_IMAGE_SIDE, MAX_IMAGE_SIDE)
        if self.sun_beam and not (self.sun_beam_ratio > 0 and math.isfinite(self.sun_beam_ratio)):
            raise ValueError("sun beam ratio %r: must be a finite number > 0 (direct normal / diffuse "
                             "horizontal)" % self.sun_beam_ratio)
        if not (self.target_stderr >= 0 and math.isfinite(self.target_stderr)):
            raise ValueError("target stderr %r: must be a finite number >= 0 (0 = the preset's)"
                             % self.target_stderr)
        if not (self.extreme_budget >= 0 and math.isfinite(self.extreme_budget)):
            raise ValueError("extreme budget %r: must be a finite number >= 0 (0 = no cap)" % self.extreme_budget)
        if not math.isfinite(self.sun_azimuth):
            raise ValueError("sun azimuth %r: must be a finite angle in degrees" % self.sun_azimuth)
        if self.samples == 0 and self.quality not in engine.QUALITY_PRESETS:
            raise ValueError("quality %r: expected one of %s"
                             % (self.quality, ", ".join(engine.QUALITY_PRESETS)))
        if self.sampler not in engine.SAMPLERS:
            raise ValueError("sampler %r: expected one of %s" % (self.sampler, ", ".join(engine.SAMPLERS)))
        if not 0.0 <= self.albedo <= 1.0:
            raise ValueError("albedo %r: must be in [0, 1]" % self.albedo)
        if self.sky.startswith("map:"):
            if not os.path.isfile(self.sky[4:]):
                raise ValueError("sky map %r: no such image file" % self.sky[4:])
        if self.sky.startswith(("map:", "world:")) and self.albedo:
            raise ValueError("albedo %r: a sky map or world carries its own ground (its lower half)" % self.albedo)
        if self.weather:
            if not os.path.isfile(self.weather):
                raise ValueError("weather file %r: no such file" % self.weather)
            irradiation.parse_period(self.period)
            _integer("series rays", self.series_rays, 1, MAX_SAMPLES)
            if self.sky != "uniform" or self.sun_beam:
                raise ValueError("a weather file gives the skies and the sun: leave out the sky (%s) "
                                 "and the sun beam" % self.sky)
        if self.sky.startswith("cie:") or self.sun_beam:
            if not 0.0 <= self.sun_altitude <= 90.0:
                raise ValueError("sun altitude %r: must be in [0, 90] degrees" % self.sun_altitude)
        if not (self.texel_size > 0 and math.isfinite(self.texel_size)):
            raise ValueError("texel size %r: must be a positive length in metres" % self.texel_size)
        if self.margin < 0:
            raise ValueError("margin %r: must be >= 0" % self.margin)
        if self.threads < 0:
            raise ValueError("threads %r: must be >= 0" % self.threads)
        return self

    def settings(self):
        if self.samples > 0:
            return engine.Settings(samples=self.samples, seed=self.seed, threads=self.threads,
                                   sampler=self.sampler)
        return engine.Settings(quality=self.quality, seed=self.seed, threads=self.threads,
                               target_stderr=self.target_stderr or None, sampler=self.sampler)

    def sky_description(self):
        if self.weather:
            return {"model": "weather", "albedo": self.albedo, "period": self.period,
                    "sun_beam": "DNI of each hour"}
        d = {"model": self.sky, "albedo": self.albedo}
        if self.sky.startswith("cie:") or self.sun_beam:
            d.update(sun_altitude=self.sun_altitude, sun_azimuth=self.sun_azimuth)
        d["sun_beam"] = self.sun_beam_ratio if self.sun_beam else None
        return d

    def as_dict(self):
        return asdict(self)
