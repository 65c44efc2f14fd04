"""Environment images in: reading and checking files, sanitising pixels, and the layouts'
directions and exact solid angles (sphere, cube map). No `bpy` module use."""
