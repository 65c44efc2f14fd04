"""The Blender side of shadows by precomputed transfer (core.transfer): what a bake sees and
stores (bake), where it samples (lightmap: texels of a lightmap over the evaluated surface), the
rays it casts (rays), the relit values the node group shows (relight), the handlers that keep
them in step with the world (live), and texel bakes as glTF occlusion textures (occlusion)."""
