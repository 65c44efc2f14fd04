"""The bpy-free engine: no `bpy` module use, so it imports, runs and tests in plain Python.

    image/   pixels, files and layouts in: sanitised radiance, directions and solid angles
    basis/   SH and Haar: projection, rotation, windows, irradiance, the shader program
    model/   one fitted model, its error against brute force, and the smallest that will do
    record/  the stored property group, its summary, pictures, exports and batch records
    files, progress   atomic outputs and cancellable progress, shared by all of them
"""
