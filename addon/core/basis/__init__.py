"""The bases: real spherical harmonics (projection, exact rotation, windows, irradiance, the
shader program) and Haar wavelets on cube maps. No `bpy` module use."""
