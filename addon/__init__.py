"""Basis Lighting engine: a bpy-free numeric core plus a thin bpy layer (world, properties, nodes)."""
