"""Tests under bpy: the extension built with Blender's own tool, installed and enabled as a user does."""
