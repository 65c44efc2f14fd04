"""The node group ("Basis Lighting (<world>)") and preview material of each World.

Every world has its own group and preview material, found by a tag naming the world (names
follow renames only loosely), so two scenes with different worlds each preview their own. The
group's sockets are never renamed or removed; a new model (SH or Haar, any size) rebuilds only its
inside.

    common      drivers, the live-rotated lookup normal, sockets, tags
    sh_group    SH as Math nodes whose coefficients drivers read from the World
    haar_group  Haar as an irradiance map sampled by normal
    specular    the Specular output: SH band sums times the lobe's factors, prefiltered maps below
    preview     the preview material showing a group's lighting
    materials   the artist's materials' twins, lit by a group (the Materials shading)

Both groups turn their lookup normal with the world's Mapping rotation (common.py), so
turning the world needs no new projection.
"""
from ...core.record import storage
from .. import properties
from . import common, haar_group, materials, preview, sh_group, specular

__all__ = ["store", "ensure_model_group", "common", "haar_group", "materials", "preview", "sh_group", "specular"]


def store(world, group, maps=()):
    """Writes a new property group (and its prefiltered `maps`) and brings its node group live:
    (tree, rebuilt)."""
    specular.write_maps(world, maps)
    if group["method"] == "HAAR":
        tree, rebuilt = haar_group.ensure(world, group)
        properties.write(world, group)
        common.revalidate(tree)
        haar_group.sync(world)
    else:
        tree, rebuilt = sh_group.ensure(world, group)
        properties.write(world, group)
        common.revalidate(tree)
    preview.follow(tree)
    return tree, rebuilt


def ensure_model_group(world):
    """The node group of the world's stored model; a StorageError when nothing usable is stored."""
    group = properties.read(world)
    if group is not None and group.get("method") == "HAAR":
        storage.haar_terms(group)
        return haar_group.ensure(world, group)[0]
    storage.sh_coefficients(group)
    return sh_group.ensure(world, group)[0]
