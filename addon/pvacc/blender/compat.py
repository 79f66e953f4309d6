"""The Blender API differences between the versions the add-on runs on
(3.4 to 5.x), in one place: the rest of the code calls these and never tests
bpy.app.version itself."""
import bpy

VERSION = bpy.app.version


def use_material_nodes(material):
    """A material whose node tree is used.  5.0 deprecates Material.use_nodes
    (materials always use nodes there, and it is removed in 6.0)."""
    if VERSION < (5, 0, 0):
        material.use_nodes = True
    return material.node_tree


def set_equirectangular(camera_data):
    """A panoramic camera of the equirectangular kind: Cycles' own property
    until 4.0, the camera's from 4.0 on."""
    camera_data.type = 'PANO'
    if hasattr(camera_data, "panorama_type"):
        camera_data.panorama_type = 'EQUIRECTANGULAR'
    else:
        camera_data.cycles.panorama_type = 'EQUIRECTANGULAR'


def builtin_shader(name):
    """gpu's built-in shaders lost their "2D_"/"3D_" prefixes in 4.0."""
    import gpu
    if VERSION < (4, 0, 0):
        return gpu.shader.from_builtin("2D_" + name)
    return gpu.shader.from_builtin(name)


def blf_size(font_id, size):
    """blf.size lost its dpi argument in 4.0."""
    import blf
    if VERSION < (4, 0, 0):
        blf.size(font_id, size, 72)
    else:
        blf.size(font_id, size)
