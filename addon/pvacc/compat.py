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
