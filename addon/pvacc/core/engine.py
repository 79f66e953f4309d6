"""ctypes binding of the native pvacc library (include/pvacc.h, include/pvacc_texels.h).

Pure Python + numpy: no bpy here, so it is testable outside Blender.  ctypes.CDLL
releases the GIL during every call, so a job running in the library does not
freeze Blender's UI thread while we poll its progress.
"""
import ctypes
import math
import os

import numpy as np

__all__ = (
    "PvaccError", "find_library", "load", "Context", "Scene", "Sky", "Settings", "Job",
    "Weather", "PerezSky", "WeatherSky", "perez_parameters", "sky_patch",
    "rasterize", "extra_samples", "fragments", "dilate", "SAMPLERS",
)

_HERE = os.path.dirname(os.path.abspath(__file__))
LIBRARY_NAME = "libpvacc.so"

# pvacc_status
OK = 0
ERROR_INVALID_ARGUMENT = 1
ERROR_OUT_OF_MEMORY = 2
ERROR_EMBREE = 3
ERROR_INVALID_STATE = 4
ERROR_CANCELLED = 5
ERROR_THREAD = 6

MIN_BATCHES = 4   # PVACC_MIN_BATCHES
MAX_PAIR_FACTOR = 64   # PVACC_MAX_PAIR_FACTOR
SAMPLERS = {"auto": 0, "cosine": 1, "cosine-stratified": 2, "sky-importance": 3}
SAMPLER_NAMES = {v: k for k, v in SAMPLERS.items()}


class PvaccError(RuntimeError):
    """A failure reported by the library (status code and message)."""

    def __init__(self, message, status=None):
        super().__init__(message)
        self.status = status


class CancelledError(PvaccError):
    pass


def find_library():
    """Where libpvacc.so is: $PVACC_LIBRARY, else next to this package (the
    installable zip), else build/libpvacc.so of the source tree."""
    env = os.environ.get("PVACC_LIBRARY")
    if env:
        if not os.path.isfile(env):
            raise PvaccError("PVACC_LIBRARY=%s: no such file" % env)
        return env
    package = os.path.dirname(_HERE)          # addon/pvacc (core/ is in it)
    candidates = [
        os.path.join(package, LIBRARY_NAME),
        os.path.join(os.path.dirname(os.path.dirname(package)), "build", LIBRARY_NAME),
    ]
    for c in candidates:
        if os.path.isfile(c):
            return c
    raise PvaccError("the pvacc library was not found (looked for $PVACC_LIBRARY, %s); "
                     "build it with tools/build.sh" % ", ".join(candidates))


# ----------------------------------------------------------------- structures

class SettingsStruct(ctypes.Structure):
    _fields_ = [("sampler", ctypes.c_int), ("samples", ctypes.c_uint32),
                ("target_stderr", ctypes.c_double), ("min_samples", ctypes.c_uint32),
                ("max_samples", ctypes.c_uint32), ("sun_samples_per_batch", ctypes.c_uint32),
                ("seed", ctypes.c_uint64), ("threads", ctypes.c_uint32),
                ("extreme_refinement", ctypes.c_uint32)]


class PointsStruct(ctypes.Structure):
    _fields_ = [("count", ctypes.c_size_t),
                ("positions", ctypes.POINTER(ctypes.c_double)),
                ("normals", ctypes.POINTER(ctypes.c_double)),
                ("weights", ctypes.POINTER(ctypes.c_double)),
                ("cells", ctypes.POINTER(ctypes.c_uint32)),
                ("sizes", ctypes.POINTER(ctypes.c_double)),
                ("cell_count", ctypes.c_uint32)]


class CellResultStruct(ctypes.Structure):
    _fields_ = [("point_count", ctypes.c_uint64), ("weight", ctypes.c_double),
                ("acc_mean", ctypes.c_double), ("acc_mean_stderr", ctypes.c_double),
                ("acc_min", ctypes.c_double), ("acc_max", ctypes.c_double),
                ("acc_min_over_max", ctypes.c_double), ("mad_g", ctypes.c_double),
                ("sf_mean", ctypes.c_double), ("sf_mean_stderr", ctypes.c_double),
                ("acc_min_stderr", ctypes.c_double), ("acc_max_stderr", ctypes.c_double)]


class JobStatsStruct(ctypes.Structure):
    _fields_ = [("points", ctypes.c_uint64), ("hemisphere_samples", ctypes.c_uint64),
                ("sky_rays", ctypes.c_uint64), ("ground_rays", ctypes.c_uint64),
                ("sun_rays", ctypes.c_uint64), ("skipped_samples", ctypes.c_uint64),
                ("seconds", ctypes.c_double), ("sampler", ctypes.c_int)]


class SceneInfoStruct(ctypes.Structure):
    _fields_ = [("mesh_count", ctypes.c_uint32), ("instance_count", ctypes.c_uint32),
                ("flattened_instance_count", ctypes.c_uint32),
                ("embree_instance_count", ctypes.c_uint32),
                ("stored_triangle_count", ctypes.c_uint64),
                ("world_triangle_count", ctypes.c_uint64),
                ("center", ctypes.c_double * 3), ("half_extent", ctypes.c_double),
                ("embree_bytes", ctypes.c_uint64)]


class OverlapStruct(ctypes.Structure):
    _fields_ = [("texels", ctypes.c_uint64), ("first_triangle", ctypes.c_uint32),
                ("second_triangle", ctypes.c_uint32)]


class FragmentsInfoStruct(ctypes.Structure):
    _fields_ = [("fragment_count", ctypes.c_uint64), ("vertex_count", ctypes.c_uint64),
                ("outside_fraction_max", ctypes.c_double), ("outside_triangle", ctypes.c_uint32),
                ("overlap", OverlapStruct)]


CELL_FIELDS = [f[0] for f in CellResultStruct._fields_]

_vp = ctypes.c_void_p
_u32 = ctypes.c_uint32
_int = ctypes.c_int
_dbl = ctypes.c_double
_P = ctypes.POINTER

_PROTOTYPES = {
    "pvacc_status_string": (ctypes.c_char_p, [_int]),
    "pvacc_version_string": (ctypes.c_char_p, []),
    "pvacc_context_create": (_int, [_P(_vp)]),
    "pvacc_context_destroy": (None, [_vp]),
    "pvacc_context_last_error": (ctypes.c_char_p, [_vp]),
    "pvacc_context_embree_version": (ctypes.c_char_p, [_vp]),
    "pvacc_sun_position": (_int, [_int, _int, _int, ctypes.c_double, ctypes.c_double, ctypes.c_double,
                                  _P(ctypes.c_double), _P(ctypes.c_double)]),
    "pvacc_weather_read_epw": (_int, [_vp, ctypes.c_char_p, _P(_vp)]),
    "pvacc_weather_destroy": (None, [_vp]),
    "pvacc_weather_get_info": (_int, [_vp, _vp]),
    "pvacc_weather_get_hours": (_int, [_vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp]),
    "pvacc_weather_get_sun_positions": (_int, [_vp, _vp, _vp]),
    "pvacc_perez_get_parameters": (_int, [_dbl, _dbl, _dbl, _int, _vp]),
    "pvacc_sky_create_perez": (_int, [_vp, _dbl, _dbl, _dbl, _dbl, _int, _P(_vp)]),
    "pvacc_weather_sky_options_init": (None, [_vp]),
    "pvacc_sky_create_weather": (_int, [_vp, _vp, _u32, _u32, _vp, _P(_vp)]),
    "pvacc_sky_get_weather_info": (_int, [_vp, _vp]),
    "pvacc_sky_write_weather": (_int, [_vp, ctypes.c_char_p]),
    "pvacc_sky_read_weather": (_int, [_vp, ctypes.c_char_p, _P(_vp)]),
    "pvacc_sky_patch_of_direction": (_int, [_dbl, _dbl, _dbl]),
    "pvacc_sky_get_patch_shares": (_int, [_vp, _vp]),
    "pvacc_sky_get_sun_hours": (_int, [_vp, _vp]),
    "pvacc_job_enable_cell_tallies": (_int, [_vp]),
    "pvacc_job_get_cell_tallies": (_int, [_vp, _vp]),
    "pvacc_job_run_cell_suns": (_int, [_vp, _u32]),
    "pvacc_job_get_cell_suns": (_int, [_vp, _vp, _vp]),
    "pvacc_scene_create": (_int, [_vp, _P(_vp)]),
    "pvacc_scene_destroy": (None, [_vp]),
    "pvacc_scene_add_mesh": (_int, [_vp, ctypes.c_char_p, _vp, _u32, _vp, _u32, _P(_u32)]),
    "pvacc_scene_add_instance": (_int, [_vp, _u32, _vp, _P(_u32)]),
    "pvacc_scene_commit": (_int, [_vp]),
    "pvacc_scene_set_occluder_bounds": (_int, [_vp, _int]),
    "pvacc_scene_get_occluder_bounds_bytes": (_int, [_vp, _P(ctypes.c_uint64)]),
    "pvacc_scene_get_info": (_int, [_vp, _P(SceneInfoStruct)]),
    "pvacc_sky_create_uniform": (_int, [_vp, _P(_vp)]),
    "pvacc_sky_create_cie": (_int, [_vp, _int, _dbl, _dbl, _P(_vp)]),
    "pvacc_sky_create_moon_spencer": (_int, [_vp, _P(_vp)]),
    "pvacc_sky_create_tabulated": (_int, [_vp, _vp, _u32, _u32, _P(_vp)]),
    "pvacc_sky_destroy": (None, [_vp]),
    "pvacc_sky_set_ground_albedo": (_int, [_vp, _dbl]),
    "pvacc_sky_set_sun_beam": (_int, [_vp, _dbl, _dbl, _dbl]),
    "pvacc_sky_radiance": (_dbl, [_vp, _dbl, _dbl, _dbl]),
    "pvacc_sky_reference_irradiance": (_dbl, [_vp]),
    "pvacc_sky_open_accessibility": (_dbl, [_vp, _dbl, _dbl, _dbl]),
    "pvacc_settings_init": (None, [_P(SettingsStruct)]),
    "pvacc_job_create": (_int, [_vp, _vp, _vp, _P(PointsStruct), _P(SettingsStruct), _P(_vp)]),
    "pvacc_job_destroy": (None, [_vp]),
    "pvacc_job_set_point_targets": (_int, [_vp, _vp]),
    "pvacc_job_set_cell_targets": (_int, [_vp, _vp]),
    "pvacc_job_set_point_pairing": (_int, [_vp, _vp]),
    "pvacc_job_set_point_footprints": (_int, [_vp, _vp, _vp]),
    "pvacc_job_set_stderr_pooling": (_int, [_vp, ctypes.c_int]),
    "pvacc_job_set_batches": (_int, [_vp, ctypes.c_uint32]),
    "pvacc_job_set_paired_tiles": (_int, [_vp, ctypes.c_uint32]),
    "pvacc_job_get_batches": (_int, [_vp, _P(ctypes.c_uint32)]),
    "pvacc_job_get_stderr_pooling": (_int, [_vp, _P(ctypes.c_uint64), _P(ctypes.c_uint64), _P(_dbl)]),
    "pvacc_job_set_extreme_budget": (_int, [_vp, _dbl]),
    "pvacc_job_get_cell_extreme_refinement": (_int, [_vp, _P(ctypes.c_uint32)]),
    "pvacc_job_run": (_int, [_vp]),
    "pvacc_job_start": (_int, [_vp]),
    "pvacc_job_wait": (_int, [_vp]),
    "pvacc_job_cancel": (None, [_vp]),
    "pvacc_job_progress": (None, [_vp, _P(ctypes.c_uint64), _P(ctypes.c_uint64)]),
    "pvacc_job_get_point_results": (_int, [_vp, _vp, _vp, _vp, _vp, _vp]),
    "pvacc_job_get_cell_results": (_int, [_vp, _P(CellResultStruct)]),
    "pvacc_job_get_point_open_accessibility": (_int, [_vp, _vp]),
    "pvacc_job_get_stats": (_int, [_vp, _P(JobStatsStruct)]),
    "pvacc_texels_rasterize": (_int, [_u32, _u32, _vp, _u32, _vp, _vp, _P(OverlapStruct)]),
    "pvacc_texels_extra_samples": (_int, [_u32, _u32, _vp, _u32, _vp, _u32, _vp, _vp, _vp,
                                          _vp, _vp, _P(ctypes.c_size_t)]),
    "pvacc_texels_dilate": (_int, [_u32, _u32, _u32, _vp, _vp, _u32]),
    "pvacc_texels_fragments_create": (_int, [_u32, _u32, _vp, _u32, _P(_vp)]),
    "pvacc_texels_fragments_destroy": (None, [_vp]),
    "pvacc_texels_fragments_get_info": (_int, [_vp, _P(FragmentsInfoStruct)]),
    "pvacc_texels_fragments_get": (_int, [_vp, _vp, _vp, _vp, _vp, _vp]),
}

_lib = None
_lib_path = None


def load(path=None):
    """Loads (once) and returns the library; prototypes that the library does not
    export are simply absent (so the texel functions can be tested alone)."""
    global _lib, _lib_path
    if _lib is not None and (path is None or path == _lib_path):
        return _lib
    path = path or find_library()
    # RTLD_DEEPBIND: the library's rtc* calls bind to the Embree it was linked
    # with, never to another Embree the host process holds (Blender 4.x links
    # Embree 4, whose functions have the same names); RTLD_LOCAL keeps our
    # Embree's symbols out of the host's lookups.
    mode = ctypes.RTLD_LOCAL | getattr(os, "RTLD_DEEPBIND", 0)
    lib = ctypes.CDLL(path, mode=mode)
    for name, (restype, argtypes) in _PROTOTYPES.items():
        try:
            fn = getattr(lib, name)
        except AttributeError:
            continue
        fn.restype = restype
        fn.argtypes = argtypes
    _lib, _lib_path = lib, path
    return lib


def library_path():
    load()
    return _lib_path


def sun_position(year, month, day, hour_ut, latitude, longitude):
    """(altitude, azimuth) in degrees of the sun's centre, geometric (no
    refraction), azimuth from north towards east (pvacc_weather.h)."""
    alt, az = ctypes.c_double(), ctypes.c_double()
    st = load().pvacc_sun_position(int(year), int(month), int(day), float(hour_ut), float(latitude),
                                   float(longitude), ctypes.byref(alt), ctypes.byref(az))
    if st != OK:
        raise ValueError("sun position: date %04d-%02d-%02d %g h UT at (%g, %g) is out of range"
                         % (year, month, day, hour_ut, latitude, longitude))
    return alt.value, az.value


def version():
    return load().pvacc_version_string().decode()


def _status_string(status):
    lib = load()
    try:
        return lib.pvacc_status_string(status).decode()
    except AttributeError:
        return "status %d" % status


def _ptr(a):
    return None if a is None else a.ctypes.data_as(ctypes.c_void_p)


def _dptr(a):
    return None if a is None else a.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


# -------------------------------------------------------------------- handles

class _Handle:
    """An opaque library handle: released once by close() (or when the
    Python object goes away); subclasses say how in _release(handle)."""
    handle = None

    def close(self):
        if self.handle:
            self._release(self.handle)
            self.handle = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass


# -------------------------------------------------------------------- context

class WeatherInfoStruct(ctypes.Structure):
    _fields_ = [("location", ctypes.c_char * 128), ("latitude_deg", ctypes.c_double),
                ("longitude_deg", ctypes.c_double), ("time_zone_hours", ctypes.c_double),
                ("elevation_m", ctypes.c_double), ("hour_count", ctypes.c_uint32)]


class PerezParametersStruct(ctypes.Structure):
    _fields_ = [("epsilon", ctypes.c_double), ("delta", ctypes.c_double), ("bin", ctypes.c_int32),
                ("a", ctypes.c_double), ("b", ctypes.c_double), ("c", ctypes.c_double),
                ("d", ctypes.c_double), ("e", ctypes.c_double), ("air_mass", ctypes.c_double),
                ("extraterrestrial_normal", ctypes.c_double)]


class WeatherSkyOptionsStruct(ctypes.Structure):
    _fields_ = [("albedo", ctypes.c_double), ("pixels_per_degree", ctypes.c_uint32)]


class WeatherSkyInfoStruct(ctypes.Structure):
    _fields_ = [("hour_count", ctypes.c_uint32), ("sun_count", ctypes.c_uint32),
                ("patch_count", ctypes.c_uint32), ("bin_count", ctypes.c_uint32),
                ("reference_wh_m2", ctypes.c_double), ("diffuse_horizontal_wh_m2", ctypes.c_double),
                ("beam_horizontal_wh_m2", ctypes.c_double)]


def perez_parameters(sun_altitude, dhi, dni, day_of_year):
    """The Perez (1993) parameters of an hour as a dict (pvacc_weather.h)."""
    p = PerezParametersStruct()
    if load().pvacc_perez_get_parameters(float(sun_altitude), float(dhi), float(dni), int(day_of_year),
                                         ctypes.byref(p)) != OK:
        raise ValueError("Perez parameters: sun altitude %r, DHI %r, DNI %r, day %r out of range"
                         % (sun_altitude, dhi, dni, day_of_year))
    return {f[0]: getattr(p, f[0]) for f in PerezParametersStruct._fields_}


def sky_patch(direction):
    """Tregenza patch (0..144) of a direction above the horizon, -1 below."""
    return load().pvacc_sky_patch_of_direction(*[float(x) for x in direction])


class Context(_Handle):
    """Owns the Embree device and the last error message."""

    def __init__(self):
        self.lib = load()
        h = ctypes.c_void_p()
        st = self.lib.pvacc_context_create(ctypes.byref(h))
        if st == ERROR_EMBREE:
            raise PvaccError("Embree could not create a device, or another Embree in this process "
                             "answered (pvacc is built against %s)" % version(), st)
        if st != OK:
            raise PvaccError("pvacc_context_create failed: %s" % _status_string(st), st)
        self.handle = h

    def embree_version(self):
        """The Embree that answers at run time (pvacc's own, not the host's)."""
        return self.lib.pvacc_context_embree_version(self.handle).decode()

    def check(self, status, what):
        if status == OK:
            return
        msg = self.lib.pvacc_context_last_error(self.handle)
        msg = msg.decode(errors="replace") if msg else ""
        text = "%s: %s" % (what, msg or _status_string(status))
        if status == ERROR_CANCELLED:
            raise CancelledError(text, status)
        raise PvaccError(text, status)

    def _release(self, handle):
        self.lib.pvacc_context_destroy(handle)


class Weather(_Handle):
    """An EPW weather file (pvacc_weather.h): .info (location, latitude,
    longitude, time zone, elevation) and .hours(), .sun() as numpy arrays."""

    def __init__(self, ctx, path):
        self.ctx, self.lib = ctx, ctx.lib
        h = ctypes.c_void_p()
        ctx.check(self.lib.pvacc_weather_read_epw(ctx.handle, os.fsencode(path), ctypes.byref(h)),
                  "weather file")
        self.handle = h
        info = WeatherInfoStruct()
        ctx.check(self.lib.pvacc_weather_get_info(h, ctypes.byref(info)), "weather info")
        self.info = {"location": info.location.decode(errors="replace"),
                     "latitude": info.latitude_deg, "longitude": info.longitude_deg,
                     "time_zone": info.time_zone_hours, "elevation": info.elevation_m,
                     "hours": int(info.hour_count)}

    def hours(self):
        """year, month, day, hour (1-24), ghi, dni, dhi: one value per record."""
        n = self.info["hours"]
        ints = {k: np.empty(n, np.int32) for k in ("year", "month", "day", "hour")}
        reals = {k: np.empty(n, np.float64) for k in ("ghi", "dni", "dhi")}
        self.ctx.check(self.lib.pvacc_weather_get_hours(
            self.handle, *[_ptr(ints[k]) for k in ("year", "month", "day", "hour")],
            *[_ptr(reals[k]) for k in ("ghi", "dni", "dhi")]), "weather hours")
        return dict(ints, **reals)

    def sun(self):
        """(altitude, azimuth) in degrees at the middle of each record's hour."""
        n = self.info["hours"]
        alt, az = np.empty(n), np.empty(n)
        self.ctx.check(self.lib.pvacc_weather_get_sun_positions(self.handle, _ptr(alt), _ptr(az)),
                       "sun positions")
        return alt, az

    def _release(self, handle):
        self.lib.pvacc_weather_destroy(handle)


class Scene(_Handle):
    def __init__(self, ctx, occluder_bounds=True):
        """occluder_bounds: bound where occluders can be, so that open sky
        needs no ray (pvacc_scene_set_occluder_bounds); False traces every ray."""
        self.ctx = ctx
        h = ctypes.c_void_p()
        ctx.check(ctx.lib.pvacc_scene_create(ctx.handle, ctypes.byref(h)), "creating the scene")
        self.handle = h
        if not occluder_bounds:
            ctx.check(ctx.lib.pvacc_scene_set_occluder_bounds(h, 0), "turning the occluder bounds off")

    def add_mesh(self, name, vertices, triangles):
        v = np.ascontiguousarray(vertices, dtype=np.float32).reshape(-1, 3)
        t = np.ascontiguousarray(triangles, dtype=np.uint32).reshape(-1, 3)
        out = ctypes.c_uint32()
        self.ctx.check(self.ctx.lib.pvacc_scene_add_mesh(
            self.handle, (name or "").encode(), _ptr(v), len(v), _ptr(t), len(t),
            ctypes.byref(out)), "mesh %r" % name)
        return out.value

    def add_instance(self, mesh_id, matrix=None):
        """matrix: 4x4 or 3x4 affine transform (row-major), None = identity."""
        m = None
        if matrix is not None:
            m = np.ascontiguousarray(np.asarray(matrix, dtype=np.float64)[:3, :4])
        out = ctypes.c_uint32()
        self.ctx.check(self.ctx.lib.pvacc_scene_add_instance(
            self.handle, mesh_id, _ptr(m), ctypes.byref(out)), "instance of mesh %d" % mesh_id)
        return out.value

    def commit(self):
        self.ctx.check(self.ctx.lib.pvacc_scene_commit(self.handle), "committing the scene")

    def info(self):
        s = SceneInfoStruct()
        self.ctx.check(self.ctx.lib.pvacc_scene_get_info(self.handle, ctypes.byref(s)),
                       "scene info")
        d = {f[0]: getattr(s, f[0]) for f in SceneInfoStruct._fields_}
        d["center"] = list(s.center)
        b = ctypes.c_uint64()
        self.ctx.check(self.ctx.lib.pvacc_scene_get_occluder_bounds_bytes(self.handle, ctypes.byref(b)),
                       "occluder bounds")
        d["occluder_bounds_bytes"] = b.value
        return d

    def _release(self, handle):
        self.ctx.lib.pvacc_scene_destroy(handle)


class Sky(_Handle):
    """kind: 'uniform', 'moon-spencer' or 'cie:N' (N = 1..15)."""

    def __init__(self, ctx, kind="uniform", sun_altitude=45.0, sun_azimuth=180.0, albedo=0.0,
                 sun_beam_ratio=0.0, radiance_map=None):
        self.ctx = ctx
        lib = ctx.lib
        h = ctypes.c_void_p()
        kind = parse_sky(kind)
        if kind.startswith("map:"):   # radiance_map: (height, width) pvacc layout (core/skymap.py)
            m = np.ascontiguousarray(radiance_map, dtype=np.float32)
            if m.ndim != 2:
                raise ValueError("sky %s: the radiance map must be 2-D" % kind)
            st = lib.pvacc_sky_create_tabulated(ctx.handle, _ptr(m), m.shape[1], m.shape[0], ctypes.byref(h))
        elif kind == "uniform":
            st = lib.pvacc_sky_create_uniform(ctx.handle, ctypes.byref(h))
        elif kind == "moon-spencer":
            st = lib.pvacc_sky_create_moon_spencer(ctx.handle, ctypes.byref(h))
        else:
            st = lib.pvacc_sky_create_cie(ctx.handle, int(kind[4:]), float(sun_altitude),
                                          float(sun_azimuth), ctypes.byref(h))
        ctx.check(st, "sky %s" % kind)
        self.handle = h
        self.kind = kind
        if albedo:
            ctx.check(lib.pvacc_sky_set_ground_albedo(h, float(albedo)),
                      "ground albedo %r" % albedo)
        if sun_beam_ratio:
            ctx.check(lib.pvacc_sky_set_sun_beam(h, float(sun_altitude), float(sun_azimuth),
                                                 float(sun_beam_ratio)),
                      "sun beam at altitude %r" % sun_altitude)

    def open_accessibility(self, normal):
        n = [float(x) for x in normal]
        return self.ctx.lib.pvacc_sky_open_accessibility(self.handle, *n)

    def reference_irradiance(self):
        return self.ctx.lib.pvacc_sky_reference_irradiance(self.handle)

    def _release(self, handle):
        self.ctx.lib.pvacc_sky_destroy(handle)


class PerezSky(Sky):
    """The sky of one hour: Perez (1993) scaled to DHI and the sun as DNI over its
    disc (W/m2/sr for W/m2 input; pvacc_sky_create_perez)."""

    def __init__(self, ctx, sun_altitude, sun_azimuth, dhi, dni, day_of_year):
        self.ctx = ctx
        h = ctypes.c_void_p()
        ctx.check(ctx.lib.pvacc_sky_create_perez(ctx.handle, float(sun_altitude), float(sun_azimuth),
                                                 float(dhi), float(dni), int(day_of_year),
                                                 ctypes.byref(h)), "Perez sky")
        self.handle = h
        self.kind = "perez"

    def radiance(self, direction):
        return self.ctx.lib.pvacc_sky_radiance(self.handle, *[float(x) for x in direction])


class WeatherSky(Sky):
    """Hours first..first+count-1 of a Weather as one cumulative sky
    (pvacc_sky_create_weather): a job on it gives Acc = H / H_ref."""

    def __init__(self, ctx, weather, first_hour, hour_count, albedo=0.2, pixels_per_degree=1, path=None):
        """Built from the weather's hours, or (path) read from a file that
        write() made (pvacc_sky_read_weather)."""
        self.ctx = ctx
        if path is not None:
            h = ctypes.c_void_p()
            ctx.check(ctx.lib.pvacc_sky_read_weather(ctx.handle, os.fsencode(path), ctypes.byref(h)),
                      "weather sky file")
            self._adopt(h)
            return
        o = WeatherSkyOptionsStruct()
        ctx.lib.pvacc_weather_sky_options_init(ctypes.byref(o))
        o.albedo = float(albedo)
        o.pixels_per_degree = int(pixels_per_degree)
        h = ctypes.c_void_p()
        ctx.check(ctx.lib.pvacc_sky_create_weather(ctx.handle, weather.handle, int(first_hour),
                                                   int(hour_count), ctypes.byref(o), ctypes.byref(h)),
                  "weather sky")
        self._adopt(h)

    @classmethod
    def read(cls, ctx, path):
        return cls(ctx, None, 0, 0, path=path)

    def write(self, path):
        self.ctx.check(self.ctx.lib.pvacc_sky_write_weather(self.handle, os.fsencode(path)), "weather sky file")

    def _adopt(self, h):
        self.handle = h
        self.kind = "weather"
        i = WeatherSkyInfoStruct()
        self.ctx.check(self.ctx.lib.pvacc_sky_get_weather_info(h, ctypes.byref(i)), "weather sky info")
        self.info = {f[0]: getattr(i, f[0]) for f in WeatherSkyInfoStruct._fields_}

    def patch_shares(self):
        """(patch_count + 1, hour_count) float32: each hour's share of each
        patch's (and, last row, the ground's) cumulative radiance."""
        i = self.info
        out = np.empty((i["patch_count"] + 1, i["hour_count"]), np.float32)
        self.ctx.check(self.ctx.lib.pvacc_sky_get_patch_shares(self.handle, _ptr(out)), "patch shares")
        return out

    def sun_hours(self):
        out = np.empty(self.info["sun_count"], np.uint32)
        self.ctx.check(self.ctx.lib.pvacc_sky_get_sun_hours(self.handle, _ptr(out)), "sun hours")
        return out


def parse_sky(kind):
    """Normalises and validates a sky name; raises ValueError with the reason."""
    if str(kind).strip().lower().startswith("map:"):   # a measured or indoor sky: an image file
        path = str(kind).strip()[4:]
        if not path:
            raise ValueError("sky %r: map:FILE needs an image file (equirectangular)" % kind)
        return "map:" + path
    if str(kind).strip().lower().startswith("world:"):   # a Blender World, rendered to such a map
        name = str(kind).strip()[6:]
        if not name:
            raise ValueError("sky %r: world:NAME needs the name of a World of the .blend file" % kind)
        return "world:" + name
    k = str(kind).strip().lower()
    if k in ("uniform", "moon-spencer"):
        return k
    if k.startswith("cie:"):
        try:
            n = int(k[4:])
        except ValueError:
            n = 0
        if 1 <= n <= 15:
            return "cie:%d" % n
        raise ValueError("sky %r: the CIE type must be an integer 1..15" % kind)
    raise ValueError("sky %r: expected uniform, moon-spencer, cie:N (N = 1..15) or map:FILE (an image) "
                     "or world:NAME (a World of the file)" % kind)


from .quality import QUALITY_PRESETS  # noqa: E402  (re-exported)


class Settings:
    """Plain Python mirror of pvacc_settings."""

    def __init__(self, samples=None, quality=None, target_stderr=None, min_samples=None,
                 max_samples=None, seed=1, threads=0, sampler="auto", sun_samples_per_batch=None):
        lib = load()
        s = SettingsStruct()
        lib.pvacc_settings_init(ctypes.byref(s))
        s.sampler = SAMPLERS[sampler]
        self.cell_target_stderr = None
        if quality is not None:
            p = QUALITY_PRESETS[quality]
            s.target_stderr = p["target_stderr"]
            self.cell_target_stderr = p["cell_target_stderr"]
            s.min_samples = p["min_samples"]
            s.max_samples = p["max_samples"]
        if samples is not None:
            s.samples = int(samples)
            s.target_stderr = 0.0
            self.cell_target_stderr = None
        if target_stderr is not None:
            s.target_stderr = float(target_stderr)
        if min_samples is not None:
            s.min_samples = int(min_samples)
        if max_samples is not None:
            s.max_samples = int(max_samples)
        if sun_samples_per_batch is not None:
            s.sun_samples_per_batch = int(sun_samples_per_batch)
        s.seed = int(seed)
        s.threads = int(threads)
        self.struct = s
        self.quality = quality

    def describe(self):
        s = self.struct
        if s.target_stderr > 0:
            return {"mode": "adaptive", "quality": self.quality, "target_stderr": s.target_stderr,
                    "cell_target_stderr": self.cell_target_stderr, "min_samples": s.min_samples, "max_samples": s.max_samples,
                    "seed": s.seed, "threads": s.threads,
                    "sampler": SAMPLER_NAMES.get(s.sampler, s.sampler)}
        return {"mode": "fixed", "samples": s.samples, "seed": s.seed, "threads": s.threads,
                "sampler": SAMPLER_NAMES.get(s.sampler, s.sampler)}


class Job(_Handle):
    """A bake job over sample points.  Arrays: positions (N,3), normals (N,3),
    weights (N,), cells (N,) uint32 < cell_count, sizes (N,)."""

    def __init__(self, ctx, scene, sky, positions, normals, weights=None, cells=None,
                 cell_count=1, sizes=None, settings=None):
        self.ctx = ctx
        self.scene, self.sky = scene, sky  # must outlive the job
        pos = np.ascontiguousarray(positions, dtype=np.float64).reshape(-1, 3)
        nrm = np.ascontiguousarray(normals, dtype=np.float64).reshape(-1, 3)
        n = len(pos)
        if len(nrm) != n:
            raise ValueError("normals: %d rows for %d points" % (len(nrm), n))
        w = None if weights is None else np.ascontiguousarray(weights, dtype=np.float64)
        c = None if cells is None else np.ascontiguousarray(cells, dtype=np.uint32)
        sz = None if sizes is None else np.ascontiguousarray(sizes, dtype=np.float64)
        for name, a in (("weights", w), ("cells", c), ("sizes", sz)):
            if a is not None and a.shape != (n,):
                raise ValueError("%s: shape %s for %d points" % (name, a.shape, n))
        pts = PointsStruct(n, _dptr(pos), _dptr(nrm), _dptr(w),
                           None if c is None else c.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32)),
                           _dptr(sz), int(cell_count))
        self.count = n
        self.cell_count = int(cell_count)
        self.settings = settings or Settings()
        h = ctypes.c_void_p()
        ctx.check(ctx.lib.pvacc_job_create(ctx.handle, scene.handle, sky.handle,
                                           ctypes.byref(pts), ctypes.byref(self.settings.struct),
                                           ctypes.byref(h)), "creating the job")
        self.handle = h
        self.started = False

    def set_point_targets(self, targets):
        """Adaptive jobs: a target standard error per point (replaces the
        settings' single target)."""
        t = np.ascontiguousarray(targets, dtype=np.float64)
        if t.shape != (self.count,):
            raise ValueError("point targets: shape %s for %d points" % (t.shape, self.count))
        self._targets = t
        self.ctx.check(self.ctx.lib.pvacc_job_set_point_targets(self.handle, _ptr(t)), "point targets")

    def set_cell_targets(self, targets):
        """A target standard error per cell mean (0: none), which adaptive
        paired tiles keep their covariance within (pvacc.h)."""
        t = np.ascontiguousarray(targets, dtype=np.float64)
        if t.shape != (self.cell_count,):
            raise ValueError("cell targets: shape %s for %d cells" % (t.shape, self.cell_count))
        self._cell_targets = t
        self.ctx.check(self.ctx.lib.pvacc_job_set_cell_targets(self.handle, _ptr(t)), "cell targets")

    def set_point_pairing(self, may_pair):
        """Paired tiles: per point, whether it may join a tile (False: on its
        own; the parts of one texel, whose covariance no error bar of theirs
        counts)."""
        m = np.ascontiguousarray(may_pair, dtype=np.uint8)
        if m.shape != (self.count,):
            raise ValueError("point pairing: shape %s for %d points" % (m.shape, self.count))
        self._may_pair = m
        self.ctx.check(self.ctx.lib.pvacc_job_set_point_pairing(self.handle, _ptr(m)), "point pairing")

    def set_stderr_pooling(self, enabled=True):
        """Each point's standard error pooled with its neighbours' (pvacc.h)."""
        self.ctx.check(self.ctx.lib.pvacc_job_set_stderr_pooling(self.handle, 1 if enabled else 0), "stderr pooling")

    def stderr_pooling(self):
        """After the run: {"pooled", "kept_own", "prior_dof"} (prior_dof None: unbounded)."""
        pooled, kept, dof = ctypes.c_uint64(), ctypes.c_uint64(), ctypes.c_double()
        self.ctx.check(self.ctx.lib.pvacc_job_get_stderr_pooling(
            self.handle, ctypes.byref(pooled), ctypes.byref(kept), ctypes.byref(dof)), "stderr pooling")
        return {"pooled": pooled.value, "kept_own": kept.value,
                "prior_dof": dof.value if math.isfinite(dof.value) else None}

    def set_batches(self, batches):
        """The batches behind each point's estimate and error bar (pvacc.h; 16 by default).  A library
        from before pvacc_job_set_batches (bench/compare_builds.py's baselines) always bakes 16:
        batches() then says so."""
        if not hasattr(self.ctx.lib, "pvacc_job_set_batches"):
            return
        self.ctx.check(self.ctx.lib.pvacc_job_set_batches(self.handle, int(batches)), "batches")

    def set_paired_tiles(self, reference_factor):
        """Paired tiles (pvacc.h): neighbours share their reference's random numbers and its extra
        samples as a control variate (adaptive jobs: the reference's run sized for its members,
        set_cell_targets and set_point_pairing).  0 turns them off."""
        self.ctx.check(self.ctx.lib.pvacc_job_set_paired_tiles(self.handle, int(reference_factor)), "paired tiles")

    def batches(self):
        if not hasattr(self.ctx.lib, "pvacc_job_get_batches"):
            return 16
        out = ctypes.c_uint32()
        self.ctx.check(self.ctx.lib.pvacc_job_get_batches(self.handle, ctypes.byref(out)), "batches")
        return out.value

    def set_extreme_budget(self, budget):
        """Caps each cell's extremes at budget x its main pass (pvacc.h; 0: no cap)."""
        self.ctx.check(self.ctx.lib.pvacc_job_set_extreme_budget(self.handle, float(budget)), "extreme budget")

    def cell_extreme_refinement(self):
        """After the run: each cell's refinement multiplier (0: no candidates)."""
        out = np.zeros(max(self.cell_count, 1), dtype=np.uint32)
        self.ctx.check(self.ctx.lib.pvacc_job_get_cell_extreme_refinement(
            self.handle, out.ctypes.data_as(ctypes.POINTER(ctypes.c_uint32))), "cell extreme refinement")
        return out[:self.cell_count]

    def set_point_footprints(self, first_triangle, triangles):
        """The area each point stands for: point i's samples start uniformly
        over triangles[first_triangle[i]:first_triangle[i+1]] (world space,
        (K, 9) or (K, 3, 3)); first_triangle has count + 1 entries."""
        f = np.ascontiguousarray(first_triangle, dtype=np.uint64)
        t = np.ascontiguousarray(triangles, dtype=np.float64).reshape(-1, 9)
        if f.shape != (self.count + 1,):
            raise ValueError("footprints: first_triangle has shape %s for %d points"
                             % (f.shape, self.count))
        if int(f[-1]) != len(t):
            raise ValueError("footprints: first_triangle ends at %d but there are %d triangles"
                             % (int(f[-1]), len(t)))
        self.ctx.check(self.ctx.lib.pvacc_job_set_point_footprints(self.handle, _ptr(f), _ptr(t)),
                       "point footprints")

    def enable_cell_tallies(self):
        """Weather skies: record each cell mean's split over sky patches, the
        ground and the suns (call before running)."""
        self.ctx.check(self.ctx.lib.pvacc_job_enable_cell_tallies(self.handle), "cell tallies")
        self.tally_bins = self.sky.info["bin_count"]

    def cell_tallies(self):
        """(cell_count, bin_count): each row sums to the cell's acc_mean."""
        out = np.empty((self.cell_count, self.tally_bins))
        self.ctx.check(self.ctx.lib.pvacc_job_get_cell_tallies(self.handle, _ptr(out)), "cell tallies")
        return out

    def cell_suns(self, rays_per_cell_and_sun):
        """Weather skies, after run(): (mean, stderr), each (cell_count,
        sun_count), of each cell's irradiance from each hour's sun (relative
        to E_ref), by its own rays (pvacc_job_run_cell_suns)."""
        self.ctx.check(self.ctx.lib.pvacc_job_run_cell_suns(self.handle, int(rays_per_cell_and_sun)),
                       "cell suns")
        n = (self.cell_count, self.sky.info["sun_count"])
        mean, err = np.empty(n), np.empty(n)
        self.ctx.check(self.ctx.lib.pvacc_job_get_cell_suns(self.handle, _ptr(mean), _ptr(err)), "cell suns")
        return mean, err

    def run(self):
        self.ctx.check(self.ctx.lib.pvacc_job_run(self.handle), "running the job")

    def start(self):
        self.ctx.check(self.ctx.lib.pvacc_job_start(self.handle), "starting the job")
        self.started = True

    def wait(self):
        st = self.ctx.lib.pvacc_job_wait(self.handle)
        self.started = False
        self.ctx.check(st, "job")

    def cancel(self):
        self.ctx.lib.pvacc_job_cancel(self.handle)

    def progress(self):
        done, total = ctypes.c_uint64(), ctypes.c_uint64()
        self.ctx.lib.pvacc_job_progress(self.handle, ctypes.byref(done), ctypes.byref(total))
        return done.value, total.value

    def point_results(self):
        n = self.count
        acc, err, sf, sferr = (np.empty(n) for _ in range(4))
        samples = np.empty(n, dtype=np.uint32)
        self.ctx.check(self.ctx.lib.pvacc_job_get_point_results(
            self.handle, _ptr(acc), _ptr(err), _ptr(sf), _ptr(sferr), _ptr(samples)),
            "point results")
        return {"acc": acc, "acc_stderr": err, "sf": sf, "sf_stderr": sferr, "samples": samples}

    def point_open_accessibility(self):
        """E_open(n)/E_ref per point: what its orientation receives unobstructed."""
        out = np.empty(self.count)
        self.ctx.check(self.ctx.lib.pvacc_job_get_point_open_accessibility(self.handle, _ptr(out)),
                       "point open accessibility")
        return out

    def cell_results(self):
        arr = (CellResultStruct * max(self.cell_count, 1))()
        self.ctx.check(self.ctx.lib.pvacc_job_get_cell_results(self.handle, arr), "cell results")
        return [{f: getattr(arr[i], f) for f in CELL_FIELDS} for i in range(self.cell_count)]

    def stats(self):
        s = JobStatsStruct()
        self.ctx.check(self.ctx.lib.pvacc_job_get_stats(self.handle, ctypes.byref(s)), "job stats")
        d = {f[0]: getattr(s, f[0]) for f in JobStatsStruct._fields_}
        d["sampler"] = SAMPLER_NAMES.get(d["sampler"], d["sampler"])
        return d

    def _release(self, handle):
        if self.started:  # a running job is stopped first
            self.ctx.lib.pvacc_job_cancel(handle)
            self.ctx.lib.pvacc_job_wait(handle)
            self.started = False
        self.ctx.lib.pvacc_job_destroy(handle)


# ------------------------------------------------------------------- texels

def _texel_check(status, what):
    if status != OK:
        raise PvaccError("%s: %s" % (what, _status_string(status)), status)


def rasterize(width, height, uvs):
    """uvs: (T, 3, 2) or (T, 6) UV triangles.  Returns (triangle (H, W) int32,
    bary (H, W, 3) float32, overlap dict)."""
    lib = load()
    uv = np.ascontiguousarray(uvs, dtype=np.float32).reshape(-1, 6)
    tri = np.empty((height, width), dtype=np.int32)
    bary = np.empty((height, width, 3), dtype=np.float32)
    ov = OverlapStruct()
    _texel_check(lib.pvacc_texels_rasterize(width, height, _ptr(uv), len(uv), _ptr(tri),
                                            _ptr(bary), ctypes.byref(ov)),
                 "rasterizing %d UV triangles into %dx%d texels" % (len(uv), width, height))
    return tri, bary, {"texels": ov.texels, "first_triangle": ov.first_triangle,
                       "second_triangle": ov.second_triangle}


def extra_samples(width, height, uvs, texel_triangle, groups=None, group_count=None):
    """Sample points for groups (faces) that own no texel.  Returns
    (group_texels (G,), triangles (K,), bary (K,3), texels (K,))."""
    lib = load()
    uv = np.ascontiguousarray(uvs, dtype=np.float32).reshape(-1, 6)
    t = len(uv)
    g = None if groups is None else np.ascontiguousarray(groups, dtype=np.uint32)
    if group_count is None:
        group_count = t if g is None else (int(g.max()) + 1 if len(g) else 0)
    tt = np.ascontiguousarray(texel_triangle, dtype=np.int32)
    gt = np.zeros(group_count, dtype=np.uint32)
    etri = np.zeros(group_count, dtype=np.uint32)
    ebary = np.zeros((group_count, 3), dtype=np.float32)
    etex = np.zeros(group_count, dtype=np.uint32)
    count = ctypes.c_size_t()
    _texel_check(lib.pvacc_texels_extra_samples(width, height, _ptr(uv), t, _ptr(g), group_count,
                                                _ptr(tt), _ptr(gt), _ptr(etri), _ptr(ebary),
                                                _ptr(etex), ctypes.byref(count)),
                 "extra samples")
    k = count.value
    return gt, etri[:k].copy(), ebary[:k].copy(), etex[:k].copy()


def fragments(width, height, uvs):
    """Texel footprints of UV triangles (T, 3, 2): every texel square clipped to
    every triangle it overlaps.  Returns a dict of arrays - texel (F,),
    triangle (F,), area_fraction (F,), first_vertex (F+1,), bary (V, 3) - and
    outside_fraction_max, outside_triangle, overlap (as rasterize)."""
    lib = load()
    uv = np.ascontiguousarray(uvs, dtype=np.float32).reshape(-1, 6)
    h = ctypes.c_void_p()
    _texel_check(lib.pvacc_texels_fragments_create(width, height, _ptr(uv), len(uv), ctypes.byref(h)),
                 "clipping %d UV triangles to %dx%d texels" % (len(uv), width, height))
    try:
        info = FragmentsInfoStruct()
        _texel_check(lib.pvacc_texels_fragments_get_info(h, ctypes.byref(info)), "fragment info")
        f, v = int(info.fragment_count), int(info.vertex_count)
        out = {"texel": np.empty(f, dtype=np.uint32), "triangle": np.empty(f, dtype=np.uint32),
               "area_fraction": np.empty(f), "first_vertex": np.empty(f + 1, dtype=np.uint64),
               "bary": np.empty((v, 3))}
        _texel_check(lib.pvacc_texels_fragments_get(
            h, _ptr(out["texel"]), _ptr(out["triangle"]), _ptr(out["area_fraction"]),
            _ptr(out["first_vertex"]), _ptr(out["bary"])), "fragments")
    finally:
        lib.pvacc_texels_fragments_destroy(h)
    out["outside_fraction_max"] = info.outside_fraction_max
    out["outside_triangle"] = int(info.outside_triangle)
    ov = info.overlap
    out["overlap"] = {"texels": ov.texels, "first_triangle": ov.first_triangle,
                      "second_triangle": ov.second_triangle}
    return out


def dilate(pixels, mask, margin):
    """Dilates pixels (H, W, C) float32 in place where mask (H, W) is False, by
    margin texels.  Returns (pixels, mask) (mask updated)."""
    lib = load()
    if pixels.dtype != np.float32 or not pixels.flags.c_contiguous:
        raise ValueError("pixels must be a C-contiguous float32 array")
    h, w, c = pixels.shape
    m = np.ascontiguousarray(mask, dtype=np.uint8)
    _texel_check(lib.pvacc_texels_dilate(w, h, c, _ptr(pixels), _ptr(m), int(margin)),
                 "dilating %dx%d texels" % (w, h))
    return pixels, m.astype(bool)
