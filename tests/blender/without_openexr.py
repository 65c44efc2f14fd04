"""Run by test_extension.py as `python -S` with a site folder that lacks OpenEXR, as in a real
Blender's Python: installs the built zip, then writes the EXR maps through the wheel it brought."""
import sys

import bpy

from tests.data import extension_package

extension_package()
from tests.blender.scene import disable_extension, environment_world, load_bundled  # noqa: E402

zip_path, base = sys.argv[1:]
try:
    import OpenEXR
    sys.exit(f"OpenEXR is importable before the zip is installed: {OpenEXR.__file__}")
except ImportError:
    pass
assert bpy.ops.extensions.package_install_files(filepath=zip_path, repo="user_default",
                                                enable_on_install=True) == {"FINISHED"}
environment_world(load_bundled("sunset"))
assert bpy.ops.basis_lighting.project_world(bands=3) == {"FINISHED"}
assert bpy.ops.basis_lighting.export(filepath=base + ".json", kind="EXR") == {"FINISHED"}
import OpenEXR  # noqa: E402  (what the export used)

print("OpenEXR from", OpenEXR.__file__)
disable_extension()
