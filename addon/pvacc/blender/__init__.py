"""The thin bpy glue: reading the scene, properties, operators, panels and
viewport drawing.  Everything here needs Blender; the science is in ../core."""
