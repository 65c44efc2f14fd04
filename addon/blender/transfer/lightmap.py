"""Lightmap UVs and texel samples for per-texel transfer (core.transfer.atlas).

A mesh's lightmap is a corner vector attribute (storage.LIGHTMAP), not a UV map: the artist's UV
maps, their active and render flags and Blender's glTF export (which writes every UV map) stay as
they were. It is the mesh's own render UV map where that lies in 0-1 and does not fold over
itself, else a Smart UV Project of the mesh's faces into a UV map made for it and removed again.
Modifiers carry it like any attribute, so texels are sampled on the evaluated surface."""
import contextlib
import math

import bpy
import numpy as np

from ...core.record.storage import LIGHTMAP
from ...core.transfer import atlas

__all__ = ["has", "ensure", "remove", "Surface"]

_CHECK = 256  # texels a side at which an own UV map is checked for folds
_FOLDS = 0.002  # a UV map folding over more of its texels than this is not a lightmap
_MARGIN = 2.0  # Smart UV Project's island margin, % of the map: 2 MARGIN texels apart at 200 texels a side


def has(mesh):
    found = mesh.attributes.get(LIGHTMAP)
    return found is not None and (found.data_type, found.domain) == ("FLOAT_VECTOR", "CORNER")


def _corner_uv(mesh, layer):
    uv = np.empty(2 * len(mesh.loops), np.float32)
    layer.data.foreach_get("uv", uv)
    return uv.reshape(-1, 2)


def _triangles(mesh):
    mesh.calc_loop_triangles()
    loops = np.empty(3 * len(mesh.loop_triangles), np.int32)
    mesh.loop_triangles.foreach_get("loops", loops)
    return loops.reshape(-1, 3)


def _fits(mesh, uv):
    """Whether corner UVs (L, 2) serve as a lightmap: inside 0-1, and folding over none of it."""
    if not len(uv) or uv.min() < 0.0 or uv.max() > 1.0:
        return False
    tris = _triangles(mesh)
    zeros = np.zeros((len(tris), 3, 3))
    return atlas.sample(uv[tris], zeros, zeros, _CHECK).overlap <= _FOLDS


_SELECTION = (("vertices", "select"), ("edges", "select"), ("polygons", "select"))
_MADE = "Basis Lighting lightmap"


def _packed(obj):
    """Corner UVs from Blender's Smart UV Project of every face (islands of faces within 66 degrees
    of each other, so a smooth surface is sampled smoothly across its faces, where Lightmap Pack
    makes every face an island), in a UV map made for it and removed again; the mesh's active and
    render UV maps and its selection are given back."""
    mesh = obj.data
    layers = mesh.uv_layers
    active, render = layers.active_index, next((k for k, u in enumerate(layers) if u.active_render), -1)
    selected = {}
    for kind, flag in _SELECTION:
        selected[kind] = np.empty(len(getattr(mesh, kind)), bool)
        getattr(mesh, kind).foreach_get(flag, selected[kind])
    made = layers.new(name=_MADE, do_init=False).name  # by name: Edit Mode makes the layers anew
    try:
        layers.active = layers[made]
        with _in_view_layer(obj), bpy.context.temp_override(active_object=obj, object=obj, selected_objects=[obj],
                                                            selected_editable_objects=[obj]):
            bpy.ops.object.mode_set(mode="EDIT")
            bpy.ops.mesh.select_all(action="SELECT")
            bpy.ops.uv.smart_project(angle_limit=math.radians(66), island_margin=_MARGIN / 100, area_weight=0.0,
                                     correct_aspect=True, scale_to_bounds=False)
            bpy.ops.object.mode_set(mode="OBJECT")
        return _corner_uv(mesh, layers[made])
    finally:
        if layers.get(made) is not None:
            layers.remove(layers[made])
        if active >= 0:
            layers.active_index = active
        if render >= 0:
            layers[render].active_render = True
        for kind, flag in _SELECTION:
            getattr(mesh, kind).foreach_set(flag, selected[kind])


@contextlib.contextmanager
def _in_view_layer(obj):
    """The object linked into the scene for a while if the view layer lacks it (a collection
    instance's objects often live in an excluded collection), so that Edit Mode can take it."""
    scene = bpy.context.scene
    if bpy.context.view_layer.objects.get(obj.name) is not None:
        yield
        return
    scene.collection.objects.link(obj)
    try:
        yield
    finally:
        scene.collection.objects.unlink(obj)


def ensure(obj):
    """Gives the object's mesh its lightmap if it has none (its render UV map where it fits, else
    _packed()); whether it made one."""
    mesh = obj.data
    if has(mesh):
        return False
    own = next((u for u in mesh.uv_layers if u.active_render), None)
    uv = _corner_uv(mesh, own) if own is not None else None
    if uv is None or not _fits(mesh, uv):
        uv = _packed(obj)
    vectors = np.zeros((len(uv), 3), np.float32)
    vectors[:, :2] = uv
    mesh.attributes.new(LIGHTMAP, "FLOAT_VECTOR", "CORNER").data.foreach_set("vector", vectors.ravel())
    mesh.update_tag()
    return True


def remove(mesh):
    if mesh.attributes.get(LIGHTMAP) is not None:
        mesh.attributes.remove(mesh.attributes[LIGHTMAP])
        mesh.update_tag()


class Surface:
    """An object's evaluated surface with its lightmap, per triangle corner in world space (placed
    by `matrix`, an instance's, or by its own): `uv` (T, 3, 2), `points` and `normals` (T, 3, 3)
    (corner normals: smooth, flat and custom alike), and the surface's `area` in world units and
    its lightmap's in the unit square."""

    def __init__(self, obj, depsgraph, matrix=None):
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            tris = _triangles(mesh)
            n = len(mesh.vertices)
            co, vertex = np.empty(3 * n, np.float32), np.empty(len(mesh.loops), np.int32)
            mesh.vertices.foreach_get("co", co)
            mesh.loops.foreach_get("vertex_index", vertex)
            normals = np.empty(3 * len(mesh.loops), np.float32)
            mesh.corner_normals.foreach_get("vector", normals)
            found = mesh.attributes.get(LIGHTMAP)
            uv = np.zeros(3 * len(mesh.loops), np.float32)
            if found is not None:
                found.data.foreach_get("vector", uv)
        finally:
            evaluated.to_mesh_clear()
        matrix = np.array(obj.matrix_world if matrix is None else matrix, dtype=np.float64)
        points = co.reshape(-1, 3)[vertex] @ matrix[:3, :3].T + matrix[:3, 3]
        turned = normals.reshape(-1, 3) @ np.linalg.inv(matrix[:3, :3])  # the inverse transpose
        self.uv, self.points, self.normals = uv.reshape(-1, 3)[tris][..., :2], points[tris], turned[tris]
        edge = lambda p: np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
        self.area = 0.5 * float(np.linalg.norm(edge(self.points), axis=1).sum())
        flat = np.concatenate([self.uv, np.zeros(self.uv.shape[:2] + (1,))], axis=2)
        self.uv_area = 0.5 * float(np.abs(edge(flat)[:, 2]).sum())

    def side(self, texel):
        """The side of this surface's square at `texel` world units a texel."""
        return atlas.side(self.area, self.uv_area, texel)

    def texels(self, n):
        """The Texels of this surface on a square of n x n."""
        return atlas.sample(self.uv, self.points, self.normals, n)
