"""The model kept: the stored property group and its keys, pictures rebuilt from it, exports for
other engines, the batch's per-file records and its run index. No `bpy` module use."""
