"""Transfer bakes of meshes (core.transfer): what a bake sees (the selected meshes after their
modifiers, in world space, and the scene's visible meshes as occluders, with their albedo for
the bounce), the bake itself (SH or Haar, with Auto Bands or Auto basis), the record stored on
each mesh, and what went stale since.

A bake samples each target at its mesh's own vertices, or at the texels of a lightmap over its
evaluated surface (lightmap.py, core.transfer.atlas): texels where the vertices are sparser than
the texels would be (a 4-vertex floor, a Subdivision cage), where objects share the mesh (each
object gets its own shadows) or where modifiers copy vertices (refused where the copies keep the
same lightmap texels). A vertex bake's record
(storage.TRANSFER_KEY) is on the mesh, a texel bake's on the object. It holds the transfer (SH:
sample-major float32, n*n per sample; Haar: int32 packed terms, core.transfer.haar, K per
sample, on texels only for the samples something blocks), how it was baked, the name of the
scene baked in (whose world relights it), and digests of the surface, its transform and each
occluder, which tell the panel what changed."""
import functools
import hashlib
import time
from typing import NamedTuple

import bpy
import numpy as np

from ...core.basis import sh
from ...core.image import pixels as px
from ...core.image.pixels import LUMINANCE
from ...core.basis import haar
from ...core.model import fit
from ...core.progress import within
from ...core.record import storage
from ...core.transfer import choose, reference
from ...core.transfer import haar as haar_transfer
from ...core.transfer import sh as sh_transfer
from ...core.transfer import atlas
from ...core.transfer import rays as transfer_rays
from .. import properties
from .. import world as world_io
from . import instances, lightmap
from .instances import Target
from .rays import Occluders

__all__ = ["BakeError", "Geometry", "keeps_vertices", "surface", "targets_of", "refusal", "bakeable", "record",
           "record_of", "TexelBake", "texel_bakes", "samples_of", "method_of", "transfer_of", "haar_of", "texel_size",
           "sun_direction", "sun_moved", "Bake", "stale", "forget", "remove"]

OFFSET = 1e-4  # rays leave this fraction of the scene's size along the normal, off their own faces
# What a bake's estimate assumes, measured on 2 cores (bench/transfer.py): the rays a second of the
# whole bake, casting and numpy together (SH at 3 bands; Haar at face 32 and 256 terms), and the
# working memory of one chunk of rays (peak traced) besides the records.
RAYS_PER_S = {"SH": 1.0e6, "HAAR": 1.6e6}
CHUNK_BYTES = 110 << 20
# Auto density: TEXELS_PER_PIXEL texels across a rendered pixel where the camera sees the targets
# (shown closest, one a pixel leaves a flat-shaded face's edge on its neighbour's texel: a scanned
# character's self-shadowing read 10.8 % off Cycles at 1, 5.7 % at 2, 6.3 % at 3), within this
# much bake time (texels cut evenly past it); an asked-for density is refused past MAX_TEXELS.
TEXELS_PER_PIXEL = 2.0
AUTO_SECONDS = {"SH": 40.0, "HAAR": 200.0}
MAX_TEXELS = 1 << 22
FOLDED = 0.01  # the share of an object's texels its evaluated faces may cover twice
# How far the world's sun may turn from where a bake cast its rays to it before they stop
# shadowing its glint: a shadow's edge moves by this angle times the occluder's distance.
SUN_TURN = np.radians(1.0)


class BakeError(ValueError):
    """A bake that cannot start, in words naming the object and what to do."""


class Geometry:
    """An object's evaluated mesh in world space (placed by `matrix`, an instance's, or by its
    own): points, unit normals, triangles (their faces and area worked out when asked), and
    digests of its shape and of its transform. The first `own` points are the mesh's own
    vertices where its modifiers keep them first (keeps_vertices()): a bake samples those, on
    the surface the modifiers make, and the modifiers interpolate the shadows between them."""

    def __init__(self, obj, depsgraph, matrix=None):
        evaluated = obj.evaluated_get(depsgraph)
        mesh = evaluated.to_mesh()
        try:
            n = len(mesh.vertices)
            local, normals = np.empty(3 * n, np.float32), np.empty(3 * n, np.float32)
            mesh.vertices.foreach_get("co", local)
            mesh.vertices.foreach_get("normal", normals)
            mesh.calc_loop_triangles()
            triangles = np.empty(3 * len(mesh.loop_triangles), np.int32)
            mesh.loop_triangles.foreach_get("vertices", triangles)
        finally:
            evaluated.to_mesh_clear()
        matrix = Target(obj, matrix=matrix).world_matrix()
        self.local, self.triangles = local.reshape(-1, 3), triangles.reshape(-1, 3)
        self.points = self.local @ matrix[:3, :3].T + matrix[:3, 3]
        turned = normals.reshape(-1, 3) @ np.linalg.inv(matrix[:3, :3])  # the inverse transpose
        length = np.linalg.norm(turned, axis=1, keepdims=True)
        lit = (length[:, 0] > 1e-12) & _on_a_face(self.points, self.triangles)
        self.normals = np.where(lit[:, None], turned / np.maximum(length, 1e-30), 0.0)
        self.shape = hashlib.sha1(self.local.tobytes() + self.triangles.tobytes()).hexdigest()[:16]
        self.transform = hashlib.sha1(matrix.astype(np.float32).tobytes()).hexdigest()[:16]
        self.own = min(len(obj.data.vertices), len(self.points))

    @functools.cached_property
    def faces(self):
        """Each triangle's (b - a) x (c - a): its normal at twice its area."""
        a, b, c = (self.points[self.triangles[:, k]] for k in range(3))
        return np.cross(b - a, c - a)

    @property
    def area(self):
        return 0.5 * float(np.linalg.norm(self.faces, axis=1).sum())


_PROBE = "basis_lighting_probe"


def keeps_vertices(obj):
    """Whether the object's modifiers keep its mesh's vertices first and in order, and add only
    vertices interpolated between them (Subdivision Surface does; Mirror, Array and Solidify copy
    them). Told by a probe: distinct random values on the mesh's vertices, read back after the
    modifiers; the probe is removed again."""
    mesh = obj.data
    if not any(m.show_viewport for m in obj.modifiers):
        return True
    values = (1.0 + np.random.default_rng(7).random(len(mesh.vertices))).astype(np.float32)
    mesh.attributes.new(_PROBE, "FLOAT", "POINT").data.foreach_set("value", values)
    mesh.update_tag()
    try:
        evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
        probe = evaluated.attributes.get(_PROBE)
        if probe is None or len(probe.data) < len(values):
            return False
        seen = np.empty(len(probe.data), np.float32)
        probe.data.foreach_get("value", seen)
        # A copying modifier repeats most values; an interpolation meets one by float32 chance
        # (2 of 7,451 subdivided monkey vertices, measured), so copies count past 1 %.
        copies = np.isin(seen[len(values) :], values).sum()
        return bool(np.array_equal(seen[: len(values)], values) and copies <= 0.01 * len(values))
    finally:
        mesh.attributes.remove(mesh.attributes[_PROBE])
        mesh.update_tag()


def surface(obj, depsgraph):
    """(points, normals, triangles) of the mesh's own vertices as a bake samples them: where its
    modifiers put them, with the mesh's own faces (what an export of the baked mesh holds)."""
    g = Geometry(obj, depsgraph)
    if g.own == len(g.points):
        return g.points, g.normals, g.triangles
    obj.data.calc_loop_triangles()
    triangles = np.empty(3 * len(obj.data.loop_triangles), np.int32)
    obj.data.loop_triangles.foreach_get("vertices", triangles)
    return g.points[: g.own], g.normals[: g.own], triangles.reshape(-1, 3)


def _on_a_face(points, triangles):
    """Whether each vertex belongs to a face of non-zero area: Blender gives the vertices of a
    degenerate face a normal anyway, but there is no surface there to shadow."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    area = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    scale = np.maximum(np.linalg.norm(b - a, axis=1) * np.linalg.norm(c - a, axis=1), 1e-300)
    on = np.zeros(len(points), bool)
    on[triangles[area > 1e-9 * scale].ravel()] = True
    return on


def record(holder):
    """The bake record (an ID-property group) of a mesh (per vertex) or an object (per texel), or None."""
    found = holder.get(storage.TRANSFER_KEY) if holder is not None else None
    return found if hasattr(found, "keys") else None


def record_of(obj):
    """An object's bake record: its own (per texel), else its mesh's (per vertex); or None."""
    if obj.type != "MESH":
        return None
    return record(obj) or record(obj.data)


class TexelBake(NamedTuple):
    """A texel bake as the atlas shows it: the object or instancer holding its record, the
    baked object's name and the record."""
    holder: object
    obj_name: str
    rec: object

    @property
    def name(self):  # its Target's
        return self.obj_name if self.holder.name == self.obj_name else f"{self.holder.name} > {self.obj_name}"


def texel_bakes(obj):
    """The TexelBakes an object holds: its own, and those of the meshes it instances."""
    own = record(obj)
    found = [TexelBake(obj, obj.name, own)] if own is not None else []
    return found + [TexelBake(obj, name, rec) for name, rec in sorted(instances.records(obj).items())]


def _sides(targets, wanted):
    """The square side of each texel Target: the one it wants, except that all squares of an
    object some collection instance places share one, since the group reads one size of it
    (storage.RECT): that of a bake of it this one keeps, else the largest wanted."""
    bakes = [b for o in bpy.data.objects for b in texel_bakes(o)]
    instanced = {t.obj.name for t in targets if t.instancer is not None} | \
        {b.obj_name for b in bakes if b.name != b.obj_name}
    baking = {t.name for t in targets}
    kept = {b.obj_name: int(b.rec["side"]) for b in bakes if b.name not in baking}
    largest = {}
    for t, n in zip(targets, wanted):
        largest[t.obj.name] = max(largest.get(t.obj.name, 0), n)
    return [kept.get(t.obj.name, largest[t.obj.name]) if t.obj.name in instanced else n for t, n in zip(targets, wanted)]


def samples_of(rec):
    return int(rec.get("samples", rec.get("vertices", 0)))


def method_of(rec):
    return rec.get("method", "SH")


def transfer_of(rec):
    """A record's SH transfer vectors (samples, n*n) float32 (a view of the property), or None."""
    if rec is None or method_of(rec) != "SH":
        return None
    return np.frombuffer(rec["transfer"], dtype=np.float32).reshape(samples_of(rec), -1)


def haar_of(rec):
    """A record's Haar transfer: (face size, packed terms (rows, K) int32, a view, the samples the
    rows belong to (None: every sample, in order)), or None."""
    if rec is None or method_of(rec) != "HAAR":
        return None
    rows = np.frombuffer(rec["rows"], dtype=np.int32) if "rows" in rec else None
    count = samples_of(rec) if rows is None else len(rows)
    return int(rec["face_size"]), np.frombuffer(rec["haar"], dtype=np.int32).reshape(count, int(rec["terms"])), rows


def targets_of(objects, depsgraph):
    """The Targets a bake of `objects` samples: each mesh object, and each mesh a collection
    instance among them places; a BakeError for an instancer that places none."""
    found = []
    for obj in objects:
        if obj.type == "MESH":
            found.append(Target(obj))
        elif instances.is_instancer(obj):
            placed = instances.of_instancer(obj, depsgraph)
            if not placed:
                raise BakeError(f"'{obj.name}' instances no visible mesh of '{obj.instance_collection.name}'")
            found += placed
    return found


def _sharing(obj):
    return [o.name for o in bpy.data.objects if o.data == obj.data and o != obj]


def refusal(target, geometry, texels=True):
    """Why a Target (with its Geometry) cannot be baked, at texels or at its mesh's vertices, in
    words naming it and what to do; or None."""
    obj, mesh = target.obj, target.obj.data
    if not len(geometry.triangles):
        return f"'{target.name}' has no faces: there is no surface to shadow"
    if mesh.library is not None:
        return f"'{target.name}': its mesh is linked from '{mesh.library.filepath}'; make it local first"
    if texels:
        return None
    if target.instancer is not None:
        return (f"'{target.name}' is an instance of '{target.instancer.instance_collection.name}', and Vertices "
                "stores the shadows per mesh, shared by every instance: bake with Sampling Texels or Auto")
    sharing = _sharing(obj)
    if sharing:
        return (f"'{obj.name}' shares its mesh '{mesh.name}' with {', '.join(sharing)}, and Vertices stores the "
                "shadows per mesh: bake with Sampling Texels or Auto, which give each object its own")
    if not keeps_vertices(obj):
        changing = ", ".join(f"'{m.name}'" for m in obj.modifiers if m.show_viewport)
        return (f"'{obj.name}': {changing} copy, drop or reorder the mesh's vertices ({len(mesh.vertices)} in the "
                f"mesh, {len(geometry.points)} after them), and Vertices stores the shadows per mesh vertex: bake "
                "with Sampling Texels or Auto, or apply them first")
    return None


def _at_vertices(target, geometry, sampling, texel):
    """Whether Auto (or the asked-for sampling) bakes a Target at its mesh's vertices: where they
    are at least as many as its texels would be, it is no instance, its mesh is its own and its
    modifiers keep them."""
    if sampling != "AUTO":
        return sampling == "VERTICES"
    obj = target.obj
    return (target.instancer is None and geometry.own >= geometry.area / texel ** 2 and not _sharing(obj)
            and obj.data.library is None and keeps_vertices(obj))


def texel_size(scene, geometries):
    """Auto's texel in world units: a rendered pixel of the scene's camera at the targets' centre
    (orthographic: its view width over the pixels) over TEXELS_PER_PIXEL, else the targets'
    extent over 512."""
    corners = np.concatenate([g.points for g in geometries])
    centre, extent = corners.mean(axis=0), float(np.linalg.norm(np.ptp(corners, axis=0)))
    camera, r = scene.camera, scene.render
    pixels = max(r.resolution_x, r.resolution_y) * r.resolution_percentage / 100.0 * TEXELS_PER_PIXEL
    if camera is None or camera.type != "CAMERA":
        return max(extent, 1e-3) / 512.0
    data = camera.data
    if data.type == "ORTHO":
        return data.ortho_scale / pixels
    distance = float(np.linalg.norm(centre - np.array(camera.matrix_world.translation)))
    return 2.0 * max(distance, 1e-3) * np.tan(data.angle / 2.0) / pixels


def _model(world):
    """The method and band count (0 for Haar) of the world's stored model; a BakeError without one."""
    group = properties.read(world)
    if group is None or group.get("method") not in ("SH", "HAAR"):
        raise BakeError(f"World '{getattr(world, 'name', '')}' has no model: project it first (Spherical Harmonics "
                        "or Haar Wavelets), or bake with Auto")
    return group["method"], int(group.get("bands", 0))


DEFAULT_ALBEDO = 0.8  # Blender's default surface, for a mesh without a material


def _colour(mat):
    """A material's diffuse colour: its Principled or Diffuse BSDF's unlinked colour, else its viewport colour."""
    tree = mat.node_tree if getattr(mat, "use_nodes", True) else None
    for node in tree.nodes if tree else ():
        socket = node.inputs.get("Base Color" if node.type == "BSDF_PRINCIPLED" else "Color") \
            if node.type in ("BSDF_PRINCIPLED", "BSDF_DIFFUSE") else None
        if socket is not None and not socket.is_linked:
            return socket.default_value[:3]
    return mat.diffuse_color[:3]


def albedo(obj):
    """The grey albedo (luminance) the object reflects the bounce with: its first material's
    diffuse colour (its own material under a preview), DEFAULT_ALBEDO without one."""
    saved = obj.get(storage.MATERIALS_KEY)
    mat = saved.get("0") if saved is not None else (obj.material_slots[0].material if obj.material_slots else None)
    return float(np.dot(_colour(mat), LUMINANCE)) if mat is not None else DEFAULT_ALBEDO


def bakeable(scene):
    """The scene's visible meshes that can be baked, and {name: why} of those that cannot."""
    depsgraph, fine, skipped = bpy.context.evaluated_depsgraph_get(), [], {}
    for target in instances.visible(scene, depsgraph):
        if target.instancer is not None:
            continue
        why = refusal(target, Geometry(target.obj, depsgraph))
        if why:
            skipped[target.name] = why
        else:
            fine.append(target.obj)
    return fine, skipped


def sun_direction(world):
    """The unit world direction of the sun the world's model draws apart, as the world turns
    now (its live Mapping rotation), or None."""
    group = properties.current(world) if world is not None else None
    try:
        sun = storage.sun(group) if group is not None else None
    except storage.StorageError:
        return None
    if sun is None:
        return None
    turn = world_io.lookup_rotation(world, group.get(storage.MAPPING_ROTATION, (0.0, 0.0, 0.0)))
    return np.asarray(turn).T @ sun.direction  # the groups look up turn @ d


def sun_moved(rec, direction):
    """Whether a bake record's rays to the sun no longer tell where the sun `direction` shines
    (None: the world has no sun): baked without one, or turned past SUN_TURN."""
    baked = np.asarray(list(rec.get("sun", ())), np.float64)
    return direction is not None and (baked.shape != (3,) or float(baked @ direction) < np.cos(SUN_TURN))


class Bake:
    """One bake of `targets` in `scene`: gathered on creation (BakeError when it cannot run);
    steps() casts the rays a chunk at a time and store() writes the records.

    `basis` is the world's model's ("WORLD": SH transfer at its band count, `rays` cosine rays a
    vertex; Haar transfer on faces of `face_size`, `terms` kept a vertex, one ray a texel), or
    "AUTO": one Haar bake whose visibility also gives SH, and the cheaper model that meets
    `tolerance` against the dense reference at the vertices (choose.choose_basis). With a
    `reading` of the world (projecting.read) and SH, the band count is Auto: the bake runs at
    `max_bands` and `choice` is the smallest band count that meets `tolerance`. Auto's
    world_params() are what to project the world with. With `bounce` (SH), every occluder is
    baked too and the targets get one interreflected bounce off them (their grey albedo).

    `sampling` is "VERTICES", "TEXELS" or "AUTO" (texels where vertices are sparser, _at_vertices);
    texels are `density` a metre, or with 0 Auto's (texel_size, within AUTO_SECONDS). Where the
    world has a sun drawn apart, each sample also casts rays to it, which shadow its glint
    (_sun_hidden)."""

    def __init__(self, scene, targets, rays=256, reading=None, tolerance=0.05, max_bands=9, bounce=False,
                 basis="WORLD", face_size=32, terms=haar_transfer.TERMS, sampling="AUTO", density=0.0):
        self.scene, self.rays, self.reading, self.tolerance, self.bounce = scene, int(rays), reading, tolerance, bounce
        self.method, bands = _model(scene.world) if basis == "WORLD" else (basis, 0)
        self.bands = int(max_bands) if reading is not None else bands
        self.face_size, self.terms, self.choice, self.energy = int(face_size), int(terms), None, None
        if self.method == "AUTO" and reading is None:
            raise BakeError("Auto needs the world's lighting: project the world from its image first")
        if self.method != "SH":
            try:
                haar_transfer.texels(self.face_size)
            except ValueError as err:
                raise BakeError(f"Face Size: {err}") from None
            if bounce:
                raise BakeError("Bounce is baked for SH transfer only: turn Bounce off, or project the world with "
                                "Spherical Harmonics")
        if not targets:
            raise BakeError("Select the mesh objects to bake")
        depsgraph = bpy.context.evaluated_depsgraph_get()
        targets = targets_of(targets, depsgraph)
        if not targets:
            raise BakeError("Select the mesh objects to bake")
        casting = instances.visible(scene, depsgraph, targets)
        self.occluders = {t.name: Geometry(t.obj, depsgraph, t.matrix) for t in casting}
        geometries = [self.occluders[t.name] for t in targets]
        self.texel = 1.0 / density if density > 0 else texel_size(scene, geometries)
        at_vertices = [_at_vertices(t, g, sampling, self.texel) for t, g in zip(targets, geometries)]
        for target, geometry, vertices in zip(targets, geometries, at_vertices):
            why = refusal(target, geometry, texels=not vertices)
            if why:
                raise BakeError(why)
        if bounce and not all(at_vertices):
            raise BakeError("Bounce is baked at mesh vertices only: set Sampling to Vertices, or turn Bounce off")
        self._texels_within(density, [g.area for g, v in zip(geometries, at_vertices) if not v])
        self.made = []  # the meshes this bake gave a lightmap: discard() takes them back
        sampled = iter(self._texels([t for t, v in zip(targets, at_vertices) if not v]))
        self.targets = [(t, g, None if v else next(sampled)) for t, g, v in zip(targets, geometries, at_vertices)]
        corners = np.concatenate([g.points for g in self.occluders.values()])
        self.offset = OFFSET * max(float(np.linalg.norm(np.ptp(corners, axis=0))), 1e-2)
        self.vertices = sum(len(_points(g, t)) for _, g, t in self.targets)
        self.albedo = {t.name: albedo(t.obj) for t in casting} if bounce else {}
        self.sun, self.hidden = sun_direction(scene.world), None
        self.seconds = 0.0

    def _texels_within(self, density, areas):
        """Auto's texel grown to fit AUTO_SECONDS; an asked-for density past MAX_TEXELS refused."""
        wanted = sum(areas) / self.texel ** 2
        if density > 0 and wanted > MAX_TEXELS:
            raise BakeError(f"Density {density:g} texels a metre gives about {wanted / 1e6:,.0f} M texels, more than "
                            f"the {MAX_TEXELS / 1e6:.1f} M a bake holds: lower Density, or set it to 0 for Auto")
        most = AUTO_SECONDS["SH" if self.method == "SH" else "HAAR"] * RAYS_PER_S["SH" if self.method == "SH" else
                                                                                   "HAAR"] / self.rays_per_vertex()
        if density <= 0 and wanted > min(most, MAX_TEXELS):
            self.texel *= float(np.sqrt(wanted / min(most, MAX_TEXELS)))

    def _texels(self, targets):
        """The Targets' Texels, each mesh given its lightmap first; a BakeError (and the lightmaps
        made taken back) where modifiers lay faces over the same texels (Mirror and Array copy
        the UVs with the faces). Squares of one object share a side (_sides)."""
        for target in targets:
            if lightmap.ensure(target.obj):
                self.made.append(target.obj.data)
        depsgraph = bpy.context.evaluated_depsgraph_get()
        surfaces = [lightmap.Surface(t.obj, depsgraph, t.matrix) for t in targets]
        sides = _sides(targets, [s.side(self.texel) for s in surfaces])
        found = []
        for target, surface, n in zip(targets, surfaces, sides):
            texels = surface.texels(n)
            if texels.overlap > FOLDED:
                self.discard()
                changing = ", ".join(f"'{m.name}'" for m in target.obj.modifiers if m.show_viewport) or "its faces"
                raise BakeError(f"'{target.name}': {changing} lay faces over the same lightmap texels "
                                f"({100 * texels.overlap:.0f} % of them), so the copies would share their shadows: "
                                "apply the modifiers first")
            found.append(texels)
        return found

    def discard(self):
        """Takes back the lightmaps this bake made (a cancelled bake leaves each mesh as it was)."""
        for mesh in self.made:
            lightmap.remove(mesh)
        self.made = []

    def rays_per_vertex(self):
        """Rays cast from each baked sample: its rays, or its hemisphere's texels (about half)."""
        return self.rays if self.method == "SH" else 3 * self.face_size ** 2

    def estimate(self):
        """(seconds, bytes) the bake will take, told before it starts: its rays at RAYS_PER_S (with
        the bounce's and the reference's), and a chunk's working memory plus the records."""
        per = self.rays_per_vertex() * (2 if self.bounce else 1) + (reference.LIGHTS // 2 if self.reading else 0)
        others = sum(len(g.points) - g.own for _, g, _ in self.targets) if self.bounce else 0
        stored = haar_transfer.terms_size(self.terms) if self.method == "HAAR" else 4 * sh.count(max(self.bands, 1))
        rate = RAYS_PER_S["SH" if self.method == "SH" else "HAAR"]
        return per * (self.vertices + others) / rate, CHUNK_BYTES + self.vertices * (stored + 48)

    def estimate_text(self):
        seconds, size = self.estimate()
        spent = f"{seconds / 60:.0f} min" if seconds >= 120 else f"{seconds:.0f} s"
        return (f"{self._counted()} x {self.rays_per_vertex():,} rays: about {spent} and "
                f"{size / 2**20:,.0f} MB")

    def _counted(self):
        texels = sum(len(t.index) for _, _, t in self.targets if t is not None)
        vertices = self.vertices - texels
        parts = ([f"{vertices:,} vertices"] if vertices or not texels else []) + \
            ([f"{texels:,} texels ({1 / self.texel:.3g} a metre)"] if texels else [])
        return " and ".join(parts)

    def lighting(self):
        """(the dense reference's lights, the world's SH coefficients at max_bands, and for Auto
        its full Haar coefficients on faces of face_size) for Auto."""
        light = self.reading.light
        rgb, _ = px.sanitize(light.pixels, light.image_name)
        lights = reference.lights(rgb, light.layout, light.image_from_world, light.strength)
        coeffs = fit.project_sh(light.pixels, light.layout, self.bands, "NONE", light.strength,
                                light.image_from_world, light.image_name).coeffs
        cube = fit.world_cube(rgb, light.layout, self.face_size, light.image_from_world) if self.method == "AUTO" else None
        return lights, coeffs, None if cube is None else haar.analyse(cube) * light.strength

    def _aims(self):
        """Where the Haar bake's rays look (core.transfer.haar.aims): at the world's light, read
        now where the bake has no reading; at the texels' centres where the world does not read."""
        try:
            light = self.reading.light if self.reading is not None else world_io.read_world(self.scene.world)
        except (world_io.WorldError, px.ImageError):
            return None
        rgb, _ = px.sanitize(light.pixels, light.image_name)
        return haar_transfer.aims(rgb, light.layout, self.face_size, light.image_from_world)

    def _direct(self, occluders, points, normals, end):
        """The direct transfer of the targets' own vertices (generator), and with the bounce that
        of every occluder vertex, in the occluders' order."""
        if not self.bounce:
            t = yield from within(sh_transfer.bake(points, normals, occluders.occluded, self.bands, self.rays,
                                                   self.offset), 0.0, end)
            return t, None
        # Each occluder vertex's row: the targets' own vertices first, so that their rays are those
        # of a bake without the bounce; then their other evaluated vertices, then other occluders.
        own = dict(zip((o.name for o, _, _ in self.targets), np.cumsum([0] + [g.own for _, g, _ in self.targets])))
        kept = {n: (g.own if n in own else 0) for n, g in self.occluders.items()}
        rows, tail = [], len(points)
        for name, g in self.occluders.items():
            start = own.get(name, 0)
            rows += [np.arange(start, start + kept[name]), np.arange(tail, tail + len(g.points) - kept[name])]
            tail += len(g.points) - kept[name]
        rest = [(g.points[kept[n] :], g.normals[kept[n] :]) for n, g in self.occluders.items()]
        every = yield from within(sh_transfer.bake(np.concatenate([points] + [p for p, _ in rest]),
                                                   np.concatenate([normals] + [n for _, n in rest]),
                                                   occluders.occluded, self.bands, self.rays, self.offset), 0.0, end / 2)
        return every[: len(points)], every[np.concatenate(rows)]

    def _sh(self, occluders, points, normals, split):
        direct, every = yield from self._direct(occluders, points, normals, split)
        result = direct
        if every is not None:
            grey = np.concatenate([np.full(len(g.points), self.albedo[n]) for n, g in self.occluders.items()])
            result = direct + (yield from within(sh_transfer.bounce(points, normals, occluders.hits, every, grey,
                                                                    self.rays, self.offset), split / 2, split))
        if self.reading is not None:  # Auto measures the direct light: the reference has no bounce
            (dirs, power), coeffs, _ = self.lighting()
            truth = yield from within(reference.shadowed(points, normals, occluders.occluded, dirs, power,
                                                         self.offset), split, 1.0)
            self.choice = choose.choose(direct, coeffs, truth, self.tolerance)
            self.bands = self.choice.bands
            result = result[:, : sh.count(self.bands)]
        return result

    def _haar(self, occluders, points, normals, split):
        auto = self.method == "AUTO"
        packed, self.energy, projected = yield from within(haar_transfer.bake(
            points, normals, occluders.occluded, self.face_size, self.terms, self.bands if auto else 0, self.offset,
            self._aims()), 0.0, split)
        if not auto:
            return packed
        (dirs, power), coeffs, cube = self.lighting()
        truth = yield from within(reference.shadowed(points, normals, occluders.occluded, dirs, power, self.offset),
                                  split, 1.0)
        self.choice = choose.choose_basis(projected, coeffs, packed, self.face_size, normals, cube, truth,
                                          self.tolerance)
        self.method = self.choice.method
        if self.method == "SH":
            self.bands = self.choice.size
            return projected[:, : sh.count(self.bands)]
        return packed

    def steps(self):
        """A generator of the fraction done; returns the transfer of each target, in order."""
        start = time.perf_counter()
        parts = list(self.occluders.values())
        base = np.cumsum([0] + [len(g.points) for g in parts])[:-1]
        occluders = Occluders(np.concatenate([g.points for g in parts]),
                              np.concatenate([g.triangles + b for g, b in zip(parts, base)]), nearest=self.bounce)
        split = 1.0 if self.reading is None else 0.4 if self.method == "SH" else 0.6
        try:
            points = np.concatenate([_points(g, t) for _, g, t in self.targets])
            normals = np.concatenate([_normals(g, t) for _, g, t in self.targets])
            bake = self._sh if self.method == "SH" else self._haar
            result = yield from bake(occluders, points, normals, split)
            if self.sun is not None:
                self.hidden = self._sun_hidden(occluders)
        finally:
            occluders.close()
        self.seconds = time.perf_counter() - start
        ends = np.cumsum([len(_points(g, t)) for _, g, t in self.targets])
        return np.split(result, ends[:-1])

    def _sun_hidden(self, occluders):
        """(samples,) bool: whether the sun is hidden from each sample, a texel by its ray and a
        vertex by its own and those from a third of the way along each edge of its faces, all
        blocked (one vertex's ray would darken the whole of a long face)."""
        parts = [_sun_samples(g, t) for _, g, t in self.targets]
        starts = np.cumsum([0] + [len(_points(g, t)) for _, g, t in self.targets])[:-1]
        points, normals = (np.concatenate([p[k] for p in parts]) for k in (0, 1))
        owner = np.concatenate([p[2] + start for p, start in zip(parts, starts)])
        origins = points + self.offset * normals
        blocked = np.concatenate([occluders.occluded(origins[s:e], np.broadcast_to(self.sun, (e - s, 3)))
                                  for s, e in transfer_rays.chunks(len(origins), 1)] or [np.zeros(0, bool)])
        return np.bincount(owner, weights=~blocked, minlength=self.vertices) == 0

    def world_params(self, group):
        """With Auto: the projection settings that give the world the chosen model, keeping the
        stored model's specular."""
        glossy = {k: v for k, v in storage.params_of(group).items() if k in ("specular", "min_roughness")} \
            if group else {}
        if self.method == "HAAR":
            return dict(glossy, method="HAAR", auto=False, terms=self.choice.size, face_size=self.face_size,
                        rule="IRRADIANCE")
        return dict(glossy, method="SH", auto=False, bands=self.bands, window="NONE")

    def _auto(self):
        c = self.choice
        if c is None:
            return {}
        if isinstance(c, choose.Choice):
            return {"auto": {"tolerance": self.tolerance, "met": c.met,
                             "errors": {str(n): e["rel_rms"] for n, e in c.errors.items()}}}
        return {"auto": {"tolerance": self.tolerance, "met": c.met, "method": c.method, "size": c.size, "why": c.why,
                         "errors": {k: e["rel_rms"] for k, e in c.errors.items()}}}

    def _fields(self, transfer, normals, texels, first):
        """The record's transfer fields of one target (rows first .. of the bake): Haar's with the
        baked normals, at which the relight reads the unshadowed diffuse it subtracts from; on
        texels only the rows something blocks are kept (`rows`: an open floor stores nothing)."""
        if self.method == "SH":
            return {"method": "SH", "transfer": np.ascontiguousarray(transfer, np.float32).ravel(), "bands": self.bands}
        count = len(transfer)
        share = self.energy[first : first + count]
        out = {"method": "HAAR", "face_size": self.face_size, "normals": np.ascontiguousarray(normals, np.float32).ravel(),
               "terms": transfer.shape[1], "energy": float(share.mean()) if count else 1.0,
               "energy_min": float(share.min()) if count else 1.0}
        if texels is None:
            return dict(out, haar=np.ascontiguousarray(transfer, np.int32).ravel(),
                        bytes_per_vertex=haar_transfer.terms_size(transfer.shape[1]))
        rows = np.flatnonzero(np.any(transfer.view(np.uint32) & 0xFFFF, axis=1)).astype(np.int32)
        size = 4 * transfer.shape[1] * len(rows) + 4 * len(rows) + 12 * count
        return dict(out, haar=np.ascontiguousarray(transfer[rows], np.int32).ravel(), rows=rows, bytes=size,
                    bytes_per_texel=size / max(count, 1))

    def store(self, transfers):
        """Writes each target's record (replacing the old one whole): on the mesh for a vertex
        bake, on the object for a texel bake (whose mesh's vertex record, if any, goes), on the
        instancer for a mesh of a collection instance (instances.records)."""
        seen = {instances.key(name): f"{g.shape} {g.transform}" for name, g in self.occluders.items()}
        first = 0
        for (target, geometry, texels), transfer in zip(self.targets, transfers):
            obj = target.obj
            normals = _normals(geometry, texels)
            rec = {**self._fields(transfer, normals, texels, first),
                   "samples": len(transfer), "rays": self.rays_per_vertex(), "scene": self.scene.name,
                   "shape": geometry.shape, "transform": geometry.transform, "occluders": seen,
                   "dark": int((~np.any(normals, axis=1)).sum()), "seconds": self.seconds, "bounce": self.bounce,
                   "rays_per_s": self.rays_per_vertex() * self.vertices / max(self.seconds, 1e-9), **self._auto(),
                   **self._sun_fields(first, len(transfer))}
            texel = dict(rec, sampling="TEXELS", side=texels.n, texels=texels.index,
                         fill=atlas.fill(texels.index, texels.n), texel=self.texel) if texels is not None else None
            if texels is None:
                obj.data[storage.TRANSFER_KEY] = dict(rec, sampling="VERTICES", vertices=len(transfer))
                obj.pop(storage.TRANSFER_KEY, None)
            elif target.instancer is not None:
                if not instances.records(target.instancer):
                    target.instancer[storage.INSTANCES_KEY] = {}
                target.instancer[storage.INSTANCES_KEY][obj.name] = texel
                target.instancer.update_tag()
            else:
                obj[storage.TRANSFER_KEY] = texel
                if record(obj.data) is not None and not any(record(o) is None for o in _users(obj.data)):
                    forget_vertices(obj.data)
            obj.data.update_tag()
            obj.update_tag()
            first += len(transfer)

    def _sun_fields(self, first, count):
        """The sun's direction the bake cast to and the samples (of rows first .. ) it found hidden."""
        if self.sun is None:
            return {}
        hidden = np.flatnonzero(self.hidden[first : first + count]).astype(np.int32)
        return {"sun": [float(v) for v in self.sun], "sun_hidden": hidden}

    def model_text(self):
        if self.method == "SH":
            return f"{self.bands} bands ({sh.count(self.bands)} per vertex)"
        return (f"Haar on 6x{self.face_size}x{self.face_size}, {self.terms} terms a vertex "
                f"({haar_transfer.terms_size(self.terms)} bytes; {100 * float(np.mean(self.energy)):.1f} % of the energy)")

    def summary(self):
        text = (f"{len(self.targets)} mesh{'es' if len(self.targets) > 1 else ''}, {self._counted()}, "
                f"{self.model_text()}, {self.rays_per_vertex()} rays each against "
                f"{len(self.occluders)} occluder{'s' if len(self.occluders) > 1 else ''}, in {self.seconds:.2f} s")
        if self.hidden is not None:
            text += f"; the sun hidden from {int(self.hidden.sum()):,} of them"
        c = self.choice
        if c is None:
            return text
        if isinstance(c, choose.BasisChoice):
            return text + f"; Auto: {c.why}"
        verdict = "meets" if c.met else "nothing up to {} bands met it; most accurate:".format(max(c.errors))
        return (text + f"; Auto ({100 * c.tolerance:g} % at the baked vertices) {verdict} {c.bands} bands, "
                f"{100 * c.errors[c.bands]['rel_rms']:.2f} % RMS")


def _points(geometry, texels):
    return geometry.points[: geometry.own] if texels is None else texels.points


def _normals(geometry, texels):
    return geometry.normals[: geometry.own] if texels is None else texels.normals


def _sun_samples(geometry, texels):
    """(points, unit normals, the sample each belongs to) whose rays to the sun tell a sample's
    visibility: a texel's own; a vertex's own, and a third of the way along each edge of its
    triangles from it, off the triangle's face."""
    if texels is not None:
        return texels.points, texels.normals, np.arange(len(texels.points))
    own, tri, p = geometry.own, geometry.triangles, geometry.points
    face = geometry.faces / np.maximum(np.linalg.norm(geometry.faces, axis=1, keepdims=True), 1e-30)
    corner, other = tri[:, [0, 0, 1, 1, 2, 2]].ravel(), tri[:, [1, 2, 0, 2, 0, 1]].ravel()
    keep = corner < own
    corner, other, normal = corner[keep], other[keep], np.repeat(face, 6, axis=0)[keep]
    along = p[corner] + (p[other] - p[corner]) / 3.0
    return (np.concatenate([p[:own], along]), np.concatenate([geometry.normals[:own], normal]),
            np.concatenate([np.arange(own), corner]))


def _users(mesh):
    return [o for o in bpy.data.objects if o.data == mesh]


def _laid_on(mesh):
    """Whether any texel bake is laid on the mesh's lightmap (an object's, or an instance's)."""
    objects = bpy.data.objects
    return any(objects.get(b.obj_name) is not None and objects[b.obj_name].data == mesh
               for o in objects for b in texel_bakes(o))


def forget_vertices(mesh):
    """Drops a mesh's vertex bake and what the preview shows of it."""
    mesh.pop(storage.TRANSFER_KEY, None)
    for name in storage.RELIT:
        if mesh.attributes.get(name) is not None:
            mesh.attributes.remove(mesh.attributes[name])
    mesh.update_tag()


def remove(obj):
    """Takes an object's shadows away: its texel bake, those of the meshes it instances, its
    mesh's vertex bake, and the lightmaps no other bake is laid on; True if it had any."""
    bakes = texel_bakes(obj)
    had = bool(bakes) or record_of(obj) is not None
    meshes = {bpy.data.objects[b.obj_name].data for b in bakes if b.obj_name in bpy.data.objects}
    for key in (storage.TRANSFER_KEY, storage.INSTANCES_KEY, storage.RECT, storage.BLOCK):
        obj.pop(key, None)
    if obj.type == "MESH":
        meshes.add(obj.data)
        if record(obj.data) is not None:
            forget_vertices(obj.data)
    for mesh in meshes:
        if not _laid_on(mesh):
            lightmap.remove(mesh)
    obj.update_tag()
    return had


_seen = {}  # Target name: Geometry, until the next depsgraph update that touches objects


def forget(depsgraph=None):
    """Drops the geometry cached for stale(), after updates that move or edit objects."""
    if depsgraph is None or any(isinstance(u.id, (bpy.types.Object, bpy.types.Mesh)) for u in depsgraph.updates):
        _seen.clear()


def _now(target):
    if target.name not in _seen:
        _seen[target.name] = Geometry(target.obj, bpy.context.evaluated_depsgraph_get(), target.matrix)
    return _seen[target.name]


def stale(obj, name=None):
    """What changed since the object's bake (with `name`, that of the mesh `name` it instances),
    in words ([] when current, None without a bake)."""
    rec = record_of(obj) if name is None else instances.records(obj).get(name)
    if rec is None:
        return None
    why, scene = [], bpy.data.scenes.get(rec.get("scene", ""))
    group = properties.read(scene.world) if scene is not None and scene.world else None
    method = method_of(rec)
    if group is None or group.get("method") != method:
        why.append(f"the world has no {'SH' if method == 'SH' else 'Haar'} model")
    elif method == "SH" and int(group["bands"]) != rec["bands"]:
        why.append(f"bands {rec['bands']} -> {group['bands']}")
    if scene is not None and sun_moved(rec, sun_direction(scene.world)):
        why.append("the sun moved" if "sun" in rec else "the sun's glint is not baked")
    depsgraph = bpy.context.evaluated_depsgraph_get()
    target = Target(obj) if name is None else \
        next((t for t in instances.of_instancer(obj, depsgraph) if t.obj.name == name), None)
    if target is None:
        return why + [f"'{obj.name}' no longer instances '{name}'"]
    if rec.get("sampling") != "TEXELS" and len(obj.data.vertices) != samples_of(rec):
        return why + [f"{len(obj.data.vertices)} vertices now, {samples_of(rec)} baked"]
    now = _now(target)
    if now.shape != rec["shape"]:
        why.append("mesh edited")
    if now.transform != rec["transform"]:
        why.append("moved")
    if scene is not None:
        baked = rec["occluders"].to_dict()
        current = {instances.key(t.name): t for t in instances.visible(scene, depsgraph, [target])}
        for key in sorted(set(current) - set(baked)):
            why.append(f"occluder '{current[key].name}' added")
        for key in sorted(set(baked) - set(current)):
            why.append(f"occluder '{key}' gone")
        for key in sorted(set(current) & set(baked)):
            if current[key].name != target.name:
                g = _now(current[key])
                shape, transform = baked[key].split()
                if g.shape != shape or g.transform != transform:
                    why.append(f"occluder '{current[key].name}' {'edited' if g.shape != shape else 'moved'}")
    return why
