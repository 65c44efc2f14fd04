"""Tests of the bpy-free core: no Blender is imported (only the bpy wheel's data files are read)."""
