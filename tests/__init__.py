"""Basis Lighting's tests: core/ without Blender (seconds), blender/ under bpy with the built extension.

Importing this package makes the repository importable as `basis_lighting` (tests.data)."""
from .data import extension_package

extension_package()
