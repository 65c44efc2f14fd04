"""The model kept: the stored property group and its keys, pictures rebuilt from it, exports for
other engines, and the batch's per-file records. No `bpy` module use."""
