"""PropertyGroups: bake settings and results (scene), exclusion (object)."""
import bpy
from bpy.props import (BoolProperty, CollectionProperty, EnumProperty, FloatProperty,
                       IntProperty, PointerProperty, StringProperty)

from ..core.options import BakeOptions

SKY_ITEMS = [("uniform", "Uniform Dome", "Uniform luminance over the sky (the paper's luminous dome)"),
             ("moon-spencer", "Moon & Spencer", "Traditional CIE overcast sky, L = Lz (1 + 2 cos Z) / 3"),
             ("cie", "CIE General Sky", "CIE General Sky Standard (ISO 15469), types 1-15"),
             ("map", "Image (Equirectangular)", "A measured or indoor sky: an HDRI or a luminance "
              "map, read as Blender's world maps it (+Z up, its centre column facing -X)"),
             ("world", "World", "A Blender World (e.g. a Sky Texture or an HDRI set up in its nodes), "
              "rendered by Cycles to an equirectangular luminance map and read like an image"),
             ("weather", "Weather File", "Irradiation (kWh/m2) over a period of an EPW weather file: "
              "each hour's Perez sky and sun (docs/annual.md)")]
PERIOD_ITEMS = [("annual", "Annual", "Every hour of the weather file")] + [
    ("month:%d" % m, name, "The hours of %s" % name) for m, name in enumerate(
        ("January", "February", "March", "April", "May", "June", "July", "August", "September",
         "October", "November", "December"), start=1)]
QUALITY_ITEMS = [("draft", "Draft", "Adaptive, target standard error 0.02 per texel"),
                 ("preview", "Preview", "Adaptive, target standard error 0.01 per texel"),
                 ("final", "Final", "Adaptive, target standard error 0.003 per texel"),
                 ("samples", "Fixed Samples", "A fixed number of directions per texel")]


class PVACC_PG_cell_result(bpy.types.PropertyGroup):
    object: StringProperty(name="Object")
    cell: IntProperty(name="Cell")
    faces: IntProperty(name="Faces")
    area: FloatProperty(name="Area", unit='AREA')
    acc_mean: FloatProperty(name="Acc Mean", precision=4)
    acc_mean_stderr: FloatProperty(name="Standard Error", precision=4)
    acc_min: FloatProperty(name="Acc Min", precision=4)
    acc_max: FloatProperty(name="Acc Max", precision=4)
    acc_min_over_max: FloatProperty(name="Min/Max", precision=4)
    mad_g: FloatProperty(name="MAD/G %", precision=3)
    sf_mean: FloatProperty(name="SF Mean", precision=4)
    irradiation_kwh_m2: FloatProperty(name="Irradiation", precision=2, default=-1.0,
                                      description="kWh/m2 over the weather period (-1: not a weather bake)")
    irradiation_kwh_m2_stderr: FloatProperty(name="Irradiation Error", precision=2)
    irradiation_open_kwh_m2: FloatProperty(name="Unshaded", precision=2,
                                           description="kWh/m2 the cell would receive unshaded")
    sf_period: FloatProperty(name="Shading Factor", precision=4,
                             description="Irradiation over its unshaded value, over the period")
    centre: bpy.props.FloatVectorProperty(name="Centre", size=3, subtype='XYZ',
                                          description="Area centroid of the cell (world)")


class PVACC_PG_scene(bpy.types.PropertyGroup):
    sky: EnumProperty(name="Sky", items=SKY_ITEMS, default="uniform")
    cie_type: IntProperty(name="CIE Type", min=1, max=15, default=12,
                          description="CIE General Sky type (1-5 overcast, 6-10 intermediate, 11-15 clear)")
    sun_altitude: FloatProperty(name="Sun Altitude", min=0.0, max=90.0, default=45.0,
                                description="Degrees above the horizon")
    sun_azimuth: FloatProperty(name="Sun Azimuth", min=0.0, max=360.0, default=180.0,
                               description="Degrees from north (+Y) towards east (+X)")
    albedo: FloatProperty(name="Ground Albedo", min=0.0, max=1.0, default=0.0)
    sky_image: StringProperty(name="Sky Image", subtype='FILE_PATH', default="",
                              description="Equirectangular image (EXR, HDR, PNG) of the sky and ground")
    sky_world: PointerProperty(type=bpy.types.World, name="Sky World",
                               description="The World whose luminance is the sky and ground")
    weather_file: StringProperty(name="Weather File", subtype='FILE_PATH', default="",
                                 description="An EnergyPlus weather file (.epw)")
    weather_period: EnumProperty(name="Period", items=PERIOD_ITEMS, default="annual")
    weather_albedo: FloatProperty(name="Ground Albedo", min=0.0, max=1.0, default=0.2,
                                  description="Ground reflectance under the weather file's skies "
                                              "(0.2 as gendaymtx and Ladybug)")
    sun_beam: BoolProperty(name="Sun Beam", default=False,
                           description="Add the direct beam of the sun (sampled over its disc)")
    sun_beam_ratio: FloatProperty(name="Direct/Diffuse", min=0.0, default=4.0,
                                  description="Direct normal over diffuse horizontal irradiance")
    quality: EnumProperty(name="Quality", items=QUALITY_ITEMS, default="preview")
    samples: IntProperty(name="Samples", min=1, default=256,
                         description="Directions per texel (Fixed Samples)")
    target_stderr: FloatProperty(name="Target Error", min=0.0, max=0.5, default=0.0, precision=4,
                                 description="Standard error of Acc per texel at which sampling "
                                             "stops (0 = the quality preset's)")
    paired_tiles: BoolProperty(name="Paired Tiles", default=True,
                               description="Quality presets: neighbouring texels share one run in tiles of up "
                                           "to 16 (fewer rays for the same texel error, noise correlated "
                                           "within a tile; --paired-tiles)")
    texel_size: FloatProperty(name="Texel Size", min=1e-6, default=0.01, unit='LENGTH',
                              precision=4, description="Side of a texel in world units")
    margin: IntProperty(name="Margin", min=0, max=64, default=2,
                        description="Texels of dilation around each UV island")
    uv_map: StringProperty(name="UV Map", default="",
                           description="UV map to bake into (empty: each object's active render UV map)")
    seed: IntProperty(name="Seed", min=0, default=1)
    threads: IntProperty(name="Threads", min=0, default=0, description="0 = all cores")
    show_preview: BoolProperty(name="Show on Model", default=True,
                               description="After a bake, put the false-colour result on the PV "
                                           "faces at once (the preview material; undo removes it)")
    show_overlay: BoolProperty(name="Values in Viewport", default=True,
                               description="Draw the legend and each cell's mean Acc over the 3D view")
    show_advanced: BoolProperty(name="Advanced", default=False,
                                description="Show the target override, margin, seed and threads")
    last_error: StringProperty(name="Last Error", default="",
                               description="Why the last bake was refused (cleared by a good one)")
    last_error_object: StringProperty(default="")
    last_error_faces: StringProperty(default="", description="Face indices the error names")
    electrical: EnumProperty(name="Wiring", default="off", items=[
        ("off", "Off", "No electrical model"),
        ("order", "Cells in Order", "The baked cells in series, in object and cell order, as equal modules "
                                    "of one string with bypass groups of a fixed size"),
        ("file", "Layout File", "Modules, bypass groups and strings from a LAYOUT.json (docs/electrical.md)")])
    layout_file: StringProperty(name="Layout File", subtype='FILE_PATH', default="",
                                description="LAYOUT.json: cells, bypass groups, modules, strings")
    cells_per_group: IntProperty(name="Cells per Bypass Diode", min=0, default=20,
                                 description="Cells behind each bypass diode (0 = no bypass diodes)")
    module_count: IntProperty(name="Modules", min=1, default=1, description="Equal modules in the string")
    irradiance_level: FloatProperty(name="Irradiance", min=1e-3, default=1000.0,
                                    description="One sky: a cell's irradiance is its Acc times this (W/m2)")
    electrical_report: StringProperty(default="", description="The electrical summary of the last bake (JSON)")
    legend_max: FloatProperty(default=1.0, description="Top of the false-colour scale of the last bake")
    legend_unit: StringProperty(default="Acc", description="Unit of the false-colour scale")
    results: CollectionProperty(type=PVACC_PG_cell_result)
    results_index: IntProperty()
    last_report: StringProperty()

    def to_options(self, context=None):
        weather = self.sky == "weather"
        sky = "cie:%d" % self.cie_type if self.sky == "cie" else self.sky
        if self.sky == "map":
            if not self.sky_image:
                raise ValueError("sky image: none chosen (Sky > Image)")
            sky = "map:" + bpy.path.abspath(self.sky_image)
        if self.sky == "world":
            if self.sky_world is None:
                raise ValueError("sky world: none chosen (Sky > World)")
            sky = "world:" + self.sky_world.name
        excluded = []
        if context is not None:
            excluded = [ob.name for ob in context.scene.objects
                        if getattr(ob, "pvacc", None) is not None and ob.pvacc.exclude]
        return BakeOptions(
            sky=sky, sun_altitude=self.sun_altitude, sun_azimuth=self.sun_azimuth,
            albedo=self.weather_albedo if weather else (0.0 if self.sky in ("map", "world") else self.albedo),
            sun_beam=self.sun_beam and not weather, sun_beam_ratio=self.sun_beam_ratio,
            weather=bpy.path.abspath(self.weather_file) if weather and self.weather_file else "",
            period=self.weather_period,
            samples=self.samples if self.quality == "samples" else 0,
            quality=self.quality if self.quality != "samples" else "preview",
            target_stderr=self.target_stderr, paired_tiles=-1 if self.paired_tiles else 0,
            texel_size=self.texel_size, margin=self.margin, uv_map=self.uv_map,
            seed=self.seed, threads=self.threads, excluded=excluded)


class PVACC_PG_object(bpy.types.PropertyGroup):
    exclude: BoolProperty(name="Exclude from PV Bake", default=False,
                          description="Do not use this object as an occluder")
    active_cell: IntProperty(name="Active Cell", min=0, default=0,
                             description="The PV cell that Add to Active Cell and Select Cell use")


classes = (PVACC_PG_cell_result, PVACC_PG_scene, PVACC_PG_object)


def register():
    for c in classes:
        bpy.utils.register_class(c)
    bpy.types.Scene.pvacc = PointerProperty(type=PVACC_PG_scene)
    bpy.types.Object.pvacc = PointerProperty(type=PVACC_PG_object)


def unregister():
    del bpy.types.Object.pvacc
    del bpy.types.Scene.pvacc
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
