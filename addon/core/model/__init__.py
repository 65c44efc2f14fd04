"""From image to model: the settings with their limits, fitting one model, its error against a
brute-force reference, and choosing the smallest that meets a tolerance. No `bpy` module use."""
