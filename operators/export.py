"""Export Basis Lighting: the stored coefficients for another engine or tool."""
import json
import os

import bpy
from bpy.props import EnumProperty, StringProperty
from bpy_extras.io_utils import ExportHelper

from ..addon.blender import properties
from ..addon.blender import world as world_io
from ..addon.core import files
from ..addon.core.record import conversion, exports
from .common import ERRORS, stored_poll

KIND_ITEMS = [
    ("JSON", "Basis Lighting JSON", "The stored property group, as batch conversion writes it"),
    ("GLTF", "glTF EXT_lights_image_based", "A .gltf asset with the world's image-based light: irradiance "
     "coefficients and prefiltered specular cube maps (Y up)"),
    ("THREEJS", "three.js LightProbe", "ObjectLoader JSON with SphericalHarmonics3 radiance (Y up)"),
    ("FILAMENT", "Filament sh.txt", "cmgen's irradiance, pre-scaled coefficients (Y up)"),
    ("EXR", "EXR maps", "Lat-long radiance, irradiance and error maps, coefficients in the header"),
]
SUFFIX = {"JSON": ".json", "GLTF": ".gltf", "THREEJS": ".lightprobe.json", "FILAMENT": ".sh.txt", "EXR": ".exr"}
WRITER = {"THREEJS": "threejs", "FILAMENT": "filament"}
FROM_PIXELS = {"GLTF": "gltf", "EXR": "exr"}  # exports that need the world's radiance, not only the model


def with_suffix(path, kind):
    stem = path
    for suffix in sorted(SUFFIX.values(), key=len, reverse=True):
        if stem.lower().endswith(suffix):
            stem = stem[: -len(suffix)]
            break
    return stem + SUFFIX[kind]


class BASISLIGHT_OT_export(bpy.types.Operator, ExportHelper):
    """Export the World's stored coefficients for another engine or tool"""

    bl_idname = "basis_lighting.export"
    bl_label = "Export Basis Lighting"
    bl_options = {"REGISTER"}

    filename_ext = ".json"
    filter_glob: StringProperty(default="*.json;*.txt;*.exr;*.gltf", options={"HIDDEN"})
    kind: EnumProperty(name="Format", items=KIND_ITEMS, default="JSON")

    poll = classmethod(stored_poll)

    def check(self, context):
        path = with_suffix(self.filepath, self.kind)
        changed, self.filepath = path != self.filepath, path
        return changed

    def execute(self, context):
        world = context.scene.world
        group = properties.read(world)
        path = with_suffix(self.filepath, self.kind)
        try:
            if self.kind == "JSON":
                files.write_atomic(path, json.dumps(group, indent=1) + "\n")
            elif self.kind in FROM_PIXELS:
                light = world_io.read_world(world)  # the error map and the specular maps need the source
                opts = {"exports": [FROM_PIXELS[self.kind]], "out": os.path.dirname(path), "map_height": 128}
                conversion.write_exports(dict(group, layout=light.layout), light.pixels, light.layout, path, opts,
                                         light.image_from_world, light.strength)
            else:
                write, _ = exports.WRITERS[WRITER[self.kind]]
                files.write_atomic(path, write(group))
        except ERRORS + (OSError,) as err:
            self.report({"ERROR"}, f"Export failed: {err}")
            return {"CANCELLED"}
        self.report({"INFO"}, f"Exported {self.kind} of world '{world.name}' to {path}")
        return {"FINISHED"}
