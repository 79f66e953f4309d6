"""Bake options as a plain object (shared by the panel, the operators and the
CLI; no bpy)."""
from dataclasses import dataclass, field, asdict

from . import engine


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

    def validate(self):
        self.sky = engine.parse_sky(self.sky)
        if self.samples < 0:
            raise ValueError("samples %d: must be positive" % self.samples)
        if self.samples == 0 and self.quality not in engine.QUALITY_PRESETS:
            raise ValueError("quality %r: expected one of %s"
                             % (self.quality, ", ".join(engine.QUALITY_PRESETS)))
        if self.sampler not in engine.SAMPLERS:
            raise ValueError("sampler %r: expected one of %s" % (self.sampler, ", ".join(engine.SAMPLERS)))
        if not 0.0 <= self.albedo <= 1.0:
            raise ValueError("albedo %r: must be in [0, 1]" % self.albedo)
        if self.sky.startswith("cie:") or self.sun_beam:
            if not 0.0 <= self.sun_altitude <= 90.0:
                raise ValueError("sun altitude %r: must be in [0, 90] degrees" % self.sun_altitude)
        if not self.texel_size > 0:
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
        d = {"model": self.sky, "albedo": self.albedo}
        if self.sky.startswith("cie:") or self.sun_beam:
            d.update(sun_altitude=self.sun_altitude, sun_azimuth=self.sun_azimuth)
        d["sun_beam"] = self.sun_beam_ratio if self.sun_beam else None
        return d

    def as_dict(self):
        return asdict(self)
