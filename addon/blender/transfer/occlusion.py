"""Texel bakes as glTF occlusion textures, the form in which an engine's own loader takes baked
shadows: glTF's occlusionTexture darkens a material's image-based light (three.js's aoMap,
Babylon.js's ambient texture). Its value at a texel is the share of the unshadowed diffuse
that reaches it under the world's stored model as the preview shows it now (L . T over L . T
unoccluded, in luminance, 0-1), so an engine lighting the glTF with the same light (the
exported EXT_lights_image_based) shows the preview's diffuse shadows."""
import bpy
import numpy as np

from ...core.image.image_io import png
from ...core.image.pixels import LUMINANCE
from ...core.transfer import haar as haar_transfer
from ...core.transfer import sh as sh_transfer
from . import instances, lightmap, relight

__all__ = ["shares", "texture"]

_DARK = 1e-6  # unshadowed luminance under which a texel counts as open (a black world, a normal facing no light)


def _open(texel_bake, light, depsgraph):
    """(samples, 3) unshadowed diffuse of a TexelBake's samples: at the normals Haar stores, or
    for SH at those of its texels sampled again (the bake's own sampling of the same surface,
    where its instance places it)."""
    holder, name, rec = texel_bake
    if light.method == "HAAR":
        normals = np.frombuffer(rec["normals"], np.float32).reshape(-1, 3)
        return haar_transfer.Unshadowed(normals, light.size)(light.index, light.rgb)
    matrix = None
    if holder.name != name:
        target = next((t for t in instances.of_instancer(holder, depsgraph) if t.obj.name == name), None)
        if target is None:
            raise ValueError(f"'{holder.name}' no longer instances it")
        matrix = target.matrix
    texels = lightmap.Surface(bpy.data.objects[name], depsgraph, matrix).texels(int(rec["side"]))
    if not np.array_equal(texels.index, np.frombuffer(rec["texels"], np.int32)):
        raise ValueError("its surface changed since the bake (bake it again)")
    return sh_transfer.relight(sh_transfer.unshadowed(texels.normals, int(rec["bands"])), light.rgb)


def shares(texel_bake, depsgraph=None):
    """(side, side) float32, top row first: the share of the unshadowed diffuse each texel of a
    bake.TexelBake gets (1 outside its lightmap's islands and their margins); a ValueError saying
    why it has none."""
    holder, name, rec = texel_bake
    scene = bpy.data.scenes.get(rec.get("scene", ""))
    light = relight.lighting(scene.world) if scene is not None else None
    shadowed = relight.relit((holder.session_uid, name), rec, light)
    if shadowed is None:
        raise ValueError(f"its bake does not fit the model of the world of scene '{rec.get('scene', '')}'")
    unshadowed = _open(texel_bake, light, depsgraph or bpy.context.evaluated_depsgraph_get())
    lit, open_ = shadowed @ LUMINANCE, unshadowed @ LUMINANCE
    share = np.where(open_ > _DARK, np.clip(lit / np.maximum(open_, _DARK), 0.0, 1.0), 1.0)
    n, shows = int(rec["side"]), np.frombuffer(rec["fill"], np.int32)
    texels = np.where(shows >= 0, share[np.maximum(shows, 0)], 1.0).astype(np.float32)
    return texels.reshape(n, n)[::-1]  # the lightmap's rows are bottom first, an image's top first


def texture(share):
    """8-bit PNG bytes of shares (H, W), grey in RGB (glTF's occlusion reads R; linear values)."""
    grey = np.round(255.0 * np.clip(share, 0.0, 1.0)).astype(np.uint8)
    return png(np.stack([grey, grey, grey, np.full_like(grey, 255)], axis=-1))
