"""Export Basis Lighting: the stored coefficients for another engine or tool. Exports that need
the world's radiance (specular chains, EXR maps) run in a background job from the UI."""
import json

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ..addon.blender import exporting, properties
from ..addon.blender.transfer import relight
from ..addon.core import files
from ..addon.core.record import exports
from .common import ERRORS, BackgroundJob, stored_poll

KIND_ITEMS = [
    ("JSON", "Basis Lighting JSON", "The stored property group, as batch conversion writes it"),
    ("GLTF", "glTF EXT_lights_image_based", "A .gltf asset with the world's image-based light: irradiance "
     "coefficients and prefiltered specular cube maps, and the scene's baked meshes with their transfer (Y up)"),
    ("THREEJS", "three.js LightProbe", "ObjectLoader JSON with SphericalHarmonics3 radiance (Y up)"),
    ("FILAMENT", "Filament sh.txt", "cmgen's irradiance, pre-scaled coefficients (Y up)"),
    ("KTX", "Filament KTX1 IBL", "cmgen's _ibl.ktx: the prefiltered specular cube mip chain, the coefficients in its "
     "metadata (Y up)"),
    ("EXR", "EXR maps", "Lat-long radiance, irradiance and error maps, coefficients in the header"),
]
SUFFIX = {"JSON": ".json", "GLTF": ".gltf", "THREEJS": ".lightprobe.json", "FILAMENT": ".sh.txt", "KTX": "_ibl.ktx",
          "EXR": ".exr"}
WRITER = {"THREEJS": "threejs", "FILAMENT": "filament"}
FROM_PIXELS = {"GLTF": "gltf", "KTX": "ktx", "EXR": "exr"}  # exports that need the world's radiance, not only the model


def with_suffix(path, kind):
    stem = path
    for suffix in sorted(SUFFIX.values(), key=len, reverse=True):
        if stem.lower().endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    return stem + SUFFIX[kind]


class BASISLIGHT_OT_export(BackgroundJob, bpy.types.Operator, ExportHelper):
    """Export the World's stored coefficients for another engine or tool"""

    bl_idname = "basis_lighting.export"
    bl_label = "Export Basis Lighting"
    bl_options = {"REGISTER"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json;*.txt;*.exr;*.gltf;*.ktx", options={"HIDDEN"})
    kind: EnumProperty(name="Format", items=KIND_ITEMS, default="JSON")

    poll = classmethod(stored_poll)

    def check(self, context):
        path = with_suffix(self.filepath, self.kind)
        changed, self.filepath = path != self.filepath, path
        return changed

    def invoke(self, context, event):
        """From the UI: the file browser, then a background job for the slow exports."""
        self._from_ui = context.window is not None
        return ExportHelper.invoke(self, context, event)

    def execute(self, context):
        world = context.scene.world
        # the stored group as JSON; the engines' files as the world lights now (a later turn included)
        group = properties.current(world) if self.kind == "JSON" else relight.lit_group(world)
        path = self._path = with_suffix(self.filepath, self.kind)
        self._what = f"{self.kind} of world '{world.name}'"
        try:
            if self.kind == "JSON":
                files.write_atomic(path, json.dumps(group, indent=1) + "\n")
            elif self.kind in FROM_PIXELS:
                base = with_suffix(self.filepath, "JSON")  # the files' stem, as the batch names them
                baked = exporting.shadows(context.scene) if self.kind == "GLTF" else None
                if getattr(self, "_from_ui", False):  # the prefilter and the maps take seconds
                    return self.start_job(context, exporting.start(world, group, FROM_PIXELS[self.kind], base, baked))
                exporting.run(world, group, FROM_PIXELS[self.kind], base, baked)
            else:
                write, _ = exports.WRITERS[WRITER[self.kind]]
                files.write_atomic(path, write(group))
        except ERRORS + (OSError,) as err:
            self.report({"ERROR"}, f"Export failed: {err}")
            return {"CANCELLED"}
        return self.job_finished(context, None)

    def job_text(self):
        return f"exporting {self._what}"

    def job_cancelled(self):
        self.report({"WARNING"}, "Export cancelled; nothing was written")

    def job_finished(self, context, result):
        self.report({"INFO"}, f"Exported {self._what} to {self._path}")
        return {"FINISHED"}
