"""Occlusion rays, cast by Geometry Nodes' Raycast node in a scene of their own: Blender's BVH in
multithreaded C++, the same on every platform and line, with no wheel to ship (bench/transfer.py
measures it against mathutils' BVHTree and embreex). One call casts one chunk of rays; each hit
also names the occluder vertex nearest to it (for the interreflected bounce)."""
import bpy
import numpy as np

from .. import versions

__all__ = ["Occluders"]

_NAME = "Basis Lighting rays"


def _tree(target, nearest):
    """Geometry nodes: each point of the input is a ray from its position along its 'dir'; its
    'hit' is 1 where the ray meets `target`; with `nearest`, 'vid' is the target's 'vid' (its
    vertex index) at the vertex nearest to the hit."""
    tree = bpy.data.node_groups.new(_NAME, "GeometryNodeTree")
    for io in ("INPUT", "OUTPUT"):
        tree.interface.new_socket("Geometry", in_out=io, socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    inp, out = nodes.new("NodeGroupInput"), nodes.new("NodeGroupOutput")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = target
    ray = nodes.new("GeometryNodeRaycast")
    ray.inputs["Ray Length"].default_value = 1e30
    direction = nodes.new("GeometryNodeInputNamedAttribute")
    direction.data_type = "FLOAT_VECTOR"
    direction.inputs["Name"].default_value = "dir"
    hit = nodes.new("GeometryNodeStoreNamedAttribute")
    hit.data_type = "FLOAT"
    hit.inputs["Name"].default_value = "hit"
    links.new(info.outputs["Geometry"], ray.inputs["Target Geometry"])
    links.new(direction.outputs["Attribute"], ray.inputs["Ray Direction"])
    links.new(inp.outputs[0], hit.inputs["Geometry"])
    links.new(ray.outputs["Is Hit"], hit.inputs["Value"])
    last = hit
    if nearest:
        vid = nodes.new("GeometryNodeInputNamedAttribute")
        vid.data_type = "FLOAT"
        vid.inputs["Name"].default_value = "vid"
        versions.raycast_nearest(ray)
        last = nodes.new("GeometryNodeStoreNamedAttribute")
        last.data_type = "FLOAT"
        last.inputs["Name"].default_value = "vid"
        links.new(vid.outputs["Attribute"], ray.inputs["Attribute"])
        links.new(hit.outputs["Geometry"], last.inputs["Geometry"])
        links.new(ray.outputs["Attribute"], last.inputs["Value"])
    links.new(last.outputs["Geometry"], out.inputs[0])
    return tree


class Occluders:
    """The occluding triangles (world-space vertices (V, 3), triangles (T, 3)) ready for rays,
    with `nearest` also the vertex nearest each hit; close() removes everything it made."""

    def __init__(self, vertices, triangles, nearest=False):
        self.scene = bpy.data.scenes.new(_NAME)
        mesh = bpy.data.meshes.new(_NAME)
        mesh.vertices.add(len(vertices))
        mesh.vertices.foreach_set("co", np.ascontiguousarray(vertices, np.float32).ravel())
        mesh.loops.add(3 * len(triangles))
        mesh.loops.foreach_set("vertex_index", np.ascontiguousarray(triangles, np.int32).ravel())
        mesh.polygons.add(len(triangles))
        mesh.polygons.foreach_set("loop_start", np.arange(0, 3 * len(triangles), 3, dtype=np.int32))
        mesh.polygons.foreach_set("loop_total", np.full(len(triangles), 3, np.int32))
        mesh.attributes.new("vid", "FLOAT", "POINT").data.foreach_set("value", np.arange(len(vertices), dtype=np.float32))
        mesh.update()
        self.target = bpy.data.objects.new(_NAME + " target", mesh)
        self.rays = bpy.data.objects.new(_NAME, bpy.data.meshes.new(_NAME))
        for obj in (self.target, self.rays):
            self.scene.collection.objects.link(obj)
        self.tree, self.nearest = _tree(self.target, nearest), nearest
        self.rays.modifiers.new("rays", "NODES").node_group = self.tree

    def occluded(self, origins, directions):
        """Whether each ray (origins (N, 3), unit directions (N, 3)) meets an occluder: bool (N,)."""
        return self.hits(origins, directions)[0]

    def hits(self, origins, directions):
        """(whether each ray meets an occluder, with `nearest` the occluder vertex nearest its hit
        (-1 for a miss), else None)."""
        old, mesh = self.rays.data, bpy.data.meshes.new(_NAME)
        mesh.vertices.add(len(origins))
        mesh.vertices.foreach_set("co", np.ascontiguousarray(origins, np.float32).ravel())
        mesh.attributes.new("dir", "FLOAT_VECTOR", "POINT").data.foreach_set(
            "vector", np.ascontiguousarray(directions, np.float32).ravel())
        self.rays.data = mesh
        bpy.data.meshes.remove(old)
        # Only the context's scene has a depsgraph to evaluate; this one gets its own by override.
        with bpy.context.temp_override(scene=self.scene, view_layer=self.scene.view_layers[0]):
            depsgraph = bpy.context.evaluated_depsgraph_get()
        attributes = self.rays.evaluated_get(depsgraph).data.attributes
        hit = np.empty(len(origins), np.float32)
        attributes["hit"].data.foreach_get("value", hit)
        if not self.nearest:
            return hit > 0.5, None
        vid = np.empty(len(origins), np.float32)
        attributes["vid"].data.foreach_get("value", vid)
        return hit > 0.5, np.where(hit > 0.5, np.rint(vid), -1).astype(np.int64)

    def close(self):
        meshes = [self.rays.data, self.target.data]
        for obj in (self.rays, self.target):
            bpy.data.objects.remove(obj)
        for mesh in meshes:
            bpy.data.meshes.remove(mesh)
        bpy.data.node_groups.remove(self.tree)
        bpy.data.scenes.remove(self.scene)
