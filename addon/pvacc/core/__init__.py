"""The Blender-free core of the add-on: numpy, ctypes and the standard library
only (the native library's bindings, texel planning, options, outputs,
statistics I/O).  Tested without Blender: tests/python/."""
