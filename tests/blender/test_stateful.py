"""Sequences of artist actions drawn by Hypothesis (a RuleBasedStateMachine): projections with
random settings, previews added to new and existing objects and removed, shading and camera
changes, world edits, broken images, undo, save and reopen; shadows baked at texels, a 4-vertex
floor, linked duplicates and Subdivision modifiers added, baked objects moved; the artist's own
materials (textured or not) added and edited, and the Materials shading. After every step
each object that shows the preview renders as its stored model predicts (a texel-baked one, the
texels of its atlas square, which hold max(0, L . T) of its stored transfer), a settled model is
what a new projection of the world gives, the panel's stale lines say exactly when they are
not, each twin shows its slot's own material as it is now, and no own material holds a node of
the preview's.

BASIS_LIGHTING_SEQUENCES and BASIS_LIGHTING_STEPS size the run (`make soak` runs a long one);
each line draws its own sequences from a seed of its own (its version), the same ones every time."""
import math
import os

import bpy
import numpy as np
from hypothesis import HealthCheck, Phase, seed, settings
from hypothesis import strategies as st
from hypothesis.stateful import (RuleBasedStateMachine, initialize, invariant, precondition, rule,
                                 run_state_machine_as_test)

from basis_lighting.addon.core.image import sphere
from tests.blender import model
from tests.blender.lines import heavy_on
from tests.blender.scene import (camera_view, coefficients, environment_world, extension_module, group_node,
                                 load_bundled, look_along, plane_facing, preview_material, preview_scene, render,
                                 select_only, unit)
from tests.blender.test_materials import principled, textured as textured_material
from tests.tolerances import PREVIEW_RMS, SAME_SH

# CI: 2 sequences of 6 steps on the oldest and the current line (each step renders or bakes, 70-110 s
# a line, and a run has to stay under 40 minutes: 8 steps on 5.3 cost 33 s more). Hypothesis' first
# sequence is its simplest, whatever the seed: one rule over and over (floors added, then baked), so
# the second is the one that roams.
SEQUENCES = int(os.environ.get("BASIS_LIGHTING_SEQUENCES", "2"))
STEPS = int(os.environ.get("BASIS_LIGHTING_STEPS", "6"))
LINE_SEED = 100 * bpy.app.version[0] + bpy.app.version[1]
WORLD = "Artist's world"
IMAGES = ("forest", "sunset", "city")
# A settled model against a new projection, as irradiance at 200 directions: the same pixels
# projected again agree to SAME_SH; a live strength and an SH rotation are exact in float64.
SETTLED = 1e-4

KEY, RECT, TWIN_OF = "basis_lighting_transfer", "basis_lighting_rect", "basis_lighting_twin_of"
# A texel-baked pixel shows one texel of its square (closest lookup); EEVEE samples the float
# image as half floats (rendered values land on float16 steps, measured): within a float16 step
# (2^-10 relative) of the square's brightest texel.
TEXEL_SHOWN = 2.0 ** -10

directions = st.tuples(*[st.floats(-1, 1)] * 3).filter(lambda v: 0.2 < math.hypot(*v))


def ext(name):
    return extension_module(name)


class Artist(RuleBasedStateMachine):
    ran = {"sequences": 0, "steps": 0, "renders": 0, "baked renders": 0, "rules": {}}

    def __init__(self):
        super().__init__()
        Artist.ran["sequences"] += 1
        self.folder = bpy.app.tempdir or "/tmp"
        self.objects, self.count, self.undoable, self.last = [], 0, 0, None
        for old in [w for w in bpy.data.worlds if w.name.startswith(WORLD)]:
            bpy.data.worlds.remove(old)
        environment_world(load_bundled("forest"), name=WORLD)
        preview_scene(24)
        bpy.context.scene.eevee.taa_render_samples = 1
        ball = next(o for o in bpy.context.scene.objects if o.type == "MESH")
        self.objects.append(ball.name)
        bpy.ops.ed.undo_push(message="start")

    @property
    def world(self):
        return bpy.data.worlds[WORLD]

    def step(self, name):
        Artist.ran["steps"] += 1
        Artist.ran["rules"][name] = Artist.ran["rules"].get(name, 0) + 1
        self.undoable += 1
        self.last = name
        bpy.ops.ed.undo_push(message=name)  # background mode pushes none itself

    @initialize(bands=st.sampled_from([2, 3]), shadows=st.booleans())
    def first_preview(self, bands, shadows):
        """Where an artist starts: the world projected and the sphere given the preview, and
        in every other sequence a floor under it, previewed too, and both baked; every third
        sequence the sphere wears a textured material of the artist's own, shown as Materials."""
        own = Artist.ran["sequences"] % 3 == 1
        assert bpy.ops.basis_lighting.project_world(bands=bands, specular=own) == {"FINISHED"}
        if own:
            bpy.data.objects[self.objects[0]].data.materials.append(textured_material("Own sphere"))
        self.add_preview(self.objects[0])
        if own:
            assert bpy.ops.basis_lighting.preview_shading(shading="MATERIALS") == {"FINISHED"}
        self.step("first preview")
        if shadows or Artist.ran["sequences"] % 2:
            self.add_floor()
            self.add_preview(self.objects[-1])
            self.bake()

    # --- the model -------------------------------------------------------------------------
    @rule(method=st.sampled_from(["SH", "HAAR"]), size=st.sampled_from([2, 3, 5]), specular=st.booleans(),
          auto=st.booleans(), window=st.sampled_from(["NONE", "HANN", "AUTO"]))
    def project(self, method, size, specular, auto, window):
        """Project World Lighting; a broken world fails by name and keeps the model."""
        kw = dict(method=method, specular=specular)
        if method == "SH":
            kw.update(auto=auto and not specular, bands=size, window=window)
        else:
            kw.update(terms=16 * size, face_size="32")
        before = self.stored()
        try:
            assert bpy.ops.basis_lighting.project_world(**kw) == {"FINISHED"}
        except RuntimeError as err:
            assert "file not found" in str(err), err
            assert self.stored() == before
        self.step("project")

    def stored(self):
        group = self.world.get("basis_lighting")
        return group.to_dict() if group is not None else None

    # --- objects and previews -------------------------------------------------------------
    @rule(kind=st.sampled_from(["plane", "cube", "sphere"]), normal=directions, preview=st.booleans())
    def add_object(self, kind, normal, preview):
        self.count += 1
        location = (2.5 * math.cos(self.count), 2.5 * math.sin(self.count), -0.5)
        if kind == "plane":
            obj = plane_facing(np.array(normal) / math.hypot(*normal), location, 1.5, f"Plane {self.count}")
        else:
            add = bpy.ops.mesh.primitive_cube_add if kind == "cube" else bpy.ops.mesh.primitive_uv_sphere_add
            add(location=location)
            obj = bpy.context.active_object
            obj.name = f"{kind} {self.count}"
            obj.rotation_euler = normal
        self.objects.append(obj.name)
        if preview:
            self.add_preview(obj.name)
        self.step("add object")

    @precondition(lambda self: self.objects)
    @rule(data=st.data())
    def preview_existing(self, data):
        self.add_preview(data.draw(st.sampled_from(self.objects)))
        self.step("add preview")

    def add_preview(self, name):
        obj = bpy.data.objects.get(name)
        if obj is None:
            return
        select_only(obj)
        stored = self.world.get("basis_lighting") is not None
        if stored:
            assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}

    @rule()
    def remove_preview(self):
        if ext("operators.common").preview_objects(bpy.context.scene):
            assert bpy.ops.basis_lighting.remove_preview() == {"FINISHED"}
        self.step("remove preview")

    @rule()
    def toggle(self):
        objects, mat = ext("operators.common").preview_objects(bpy.context.scene), preview_material(self.world)
        if objects and mat:
            to_basis = not any(s.material == mat for o in objects for s in o.material_slots)
            assert bpy.ops.basis_lighting.toggle_preview() == {"FINISHED"}
            shows = [any(s.material == mat for s in o.material_slots) for o in objects]
            assert all(shows) if to_basis else not any(shows), (to_basis, shows)
        self.step("toggle")

    @rule(shading=st.sampled_from(["DIFFUSE", "SPECULAR", "BOTH", "MATERIALS"]),
          roughness=st.sampled_from([0.1, 0.4, 0.8]))
    def shading(self, shading, roughness):
        if preview_material(self.world) is not None:
            assert bpy.ops.basis_lighting.preview_shading(shading=shading) == {"FINISHED"}
            self.group_node().inputs["Roughness"].default_value = roughness
        self.step("shading")

    # --- the artist's own materials ---------------------------------------------------------
    @precondition(lambda self: self.own_materials())
    @rule(data=st.data(), textured=st.booleans())
    def add_material(self, data, textured):
        """A material of the artist's own (a colour grid texture for its base colour, or not) on
        an object without the preview: the preview saves it once it is added."""
        obj = bpy.data.objects[data.draw(st.sampled_from(self.own_materials()))]
        make = textured_material if textured else principled
        obj.data.materials.append(make(f"Own {self.count}"))
        self.count += 1
        self.step("add material")

    @precondition(lambda self: self.artist_materials())
    @rule(data=st.data(), roughness=st.sampled_from([0.2, 0.7]), metallic=st.sampled_from([0.0, 1.0]))
    def edit_material(self, data, roughness, metallic):
        mat = bpy.data.materials[data.draw(st.sampled_from(self.artist_materials()))]
        bsdf = mat.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Roughness"].default_value, bsdf.inputs["Metallic"].default_value = roughness, metallic
        bpy.context.view_layer.update()  # the depsgraph update that a twin follows
        self.step("edit material")

    def own_materials(self):
        """The objects that can take a material of the artist's own (those without the preview)."""
        return [n for n in self.objects if n in bpy.data.objects and "basis_lighting_materials" not in bpy.data.objects[n]]

    def artist_materials(self):
        return sorted(m.name for m in bpy.data.materials if m.name.startswith("Own") and m.get(TWIN_OF) is None)

    @rule(view=directions)
    def move_camera(self, view):
        look_along(bpy.context.scene.camera, view, scale=9)
        self.step("camera")

    # --- the world ------------------------------------------------------------------------
    def env(self):
        return next(n for n in self.world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")

    @rule(strength=st.sampled_from([0.5, 2.0, 3.0]))
    def strength(self, strength):
        self.world.node_tree.nodes["Background"].inputs["Strength"].default_value = strength
        self.step("strength")

    @rule(name=st.sampled_from(IMAGES))
    def swap_image(self, name):
        self.env().image = load_bundled(name)
        self.step("image")

    @rule(degrees=st.sampled_from([0, 30, 90, 200]), remove=st.booleans())
    def mapping(self, degrees, remove):
        tree = self.world.node_tree
        found = next((n for n in tree.nodes if n.type == "MAPPING"), None)
        if remove and found is not None:
            tree.nodes.remove(found)
        elif found is None:
            coords, found = tree.nodes.new("ShaderNodeTexCoord"), tree.nodes.new("ShaderNodeMapping")
            tree.links.new(coords.outputs["Generated"], found.inputs["Vector"])
            tree.links.new(found.outputs["Vector"], self.env().inputs["Vector"])
        if not remove:
            found.inputs["Rotation"].default_value = (0.0, 0.0, math.radians(degrees))
        self.step("mapping")

    @rule()
    def broken_image(self):
        """The image's file gone (a truncated one is the batch fuzz test's: Blender 4.2's own
        loader hangs on it in images.load, before the extension can say anything)."""
        before = self.stored()
        image = bpy.data.images.new(f"gone {self.count}", 4, 2, float_buffer=True)
        image.source, image.filepath = "FILE", os.path.join(self.folder, "gone", "sky.exr")
        self.env().image = image
        updater = ext("addon.blender.auto_update")
        updater.flush()
        assert self.stored() == before
        if before is not None:
            assert "file not found" in (updater.state(self.world) or ""), updater.state(self.world)
        self.step("broken image")

    # --- shadows --------------------------------------------------------------------------
    def meshes(self):
        return [o for o in (bpy.data.objects.get(n) for n in self.objects) if o is not None and o.type == "MESH"]

    @precondition(lambda self: self.last != "bake")  # a bake again at once has nothing new to bake
    @rule()
    def bake(self):
        """Bake Transfer at texels on every object (a fast bake: 32 rays, or Haar 6 x 16^2, 32 terms)."""
        meshes = self.meshes()
        if self.world.get("basis_lighting") is not None and meshes:
            select_only(*meshes)
            assert bpy.ops.basis_lighting.bake_transfer(sampling="TEXELS", rays=32, face_size="16",
                                                        terms=32) == {"FINISHED"}
            assert all(ext("addon.blender.transfer.bake").stale(o) == [] for o in meshes)
        self.step("bake")

    # Two floors at most: Hypothesis' first sequence repeats its first rule, and a third floor
    # under the same objects adds nothing to check.
    @precondition(lambda self: sum(name.startswith("Floor") for name in self.objects) < 2)
    @rule()
    def add_floor(self):
        """A 4-vertex floor plane under everything."""
        bpy.ops.mesh.primitive_plane_add(size=9, location=(0.0, 0.0, -1.6))
        self.count += 1
        bpy.context.active_object.name = f"Floor {self.count}"
        self.objects.append(bpy.context.active_object.name)
        self.step("add floor")

    @precondition(lambda self: self.meshes())
    @rule(data=st.data())
    def add_linked_duplicate(self, data):
        source = data.draw(st.sampled_from(self.meshes()))
        self.count += 1
        twin = source.copy()  # Alt+D: the same mesh and materials, its own transform
        twin.name, twin.location = f"Twin {self.count}", (-2.5 * math.cos(self.count), 2.0, -0.5)
        bpy.context.scene.collection.objects.link(twin)
        self.objects.append(twin.name)
        self.step("add linked duplicate")

    @precondition(lambda self: self.meshes())
    @rule(data=st.data())
    def add_subdivision(self, data):
        obj = data.draw(st.sampled_from(self.meshes()))
        obj.modifiers.new("Subdivision", "SUBSURF").levels = 1
        self.step("add subdivision")

    @precondition(lambda self: any(o.get(KEY) is not None for o in self.meshes()))
    @rule(data=st.data())
    def move_baked(self, data):
        obj = data.draw(st.sampled_from([o for o in self.meshes() if o.get(KEY) is not None]))
        obj.location.z += 0.3
        bpy.context.view_layer.update()
        assert "moved" in ext("addon.blender.transfer.bake").stale(obj)
        self.step("move baked")

    # --- the file -------------------------------------------------------------------------
    @precondition(lambda self: self.undoable)  # never past this sequence's start
    @rule()
    def undo(self):
        Artist.ran["steps"] += 1
        self.undoable -= 1
        bpy.ops.ed.undo()

    @rule()
    def save_and_reopen(self):
        path = os.path.join(self.folder, "artist.blend")
        bpy.ops.wm.save_as_mainfile(filepath=path)
        bpy.ops.wm.open_mainfile(filepath=path)
        self.undoable = -1  # a file opens with an empty undo history
        self.step("reopen")

    # --- what must hold after every step --------------------------------------------------
    def group_node(self):
        return group_node(self.world)

    def showing(self, baked=False):
        """The scene's mesh objects that show this world's preview material, unshadowed (or with
        `baked`, those that show texel shadows)."""
        mat = preview_material(self.world)
        return [o for o in bpy.context.scene.objects
                if o.type == "MESH" and mat is not None and any(s.material == mat for s in o.material_slots)
                and (o.get(RECT) is not None) == baked]

    @invariant()
    def settled_and_said(self):
        updater = ext("addon.blender.auto_update")
        updater.flush()
        world = self.world
        stale = updater.stale(world)
        lines = ext("ui.status").status_lines(world)
        assert any(line.startswith("Stale:") for line in lines) == bool(stale), (stale, lines)
        if world.get("basis_lighting") is None or stale:
            return
        group = world["basis_lighting"].to_dict()
        turned = model.mapping(world)
        if group["method"] == "HAAR" and turned is not None and not np.allclose(
                turned.inputs["Rotation"].default_value, group["mapping_rotation"]):
            return  # Haar does not rotate: a turned Haar model is the stored one seen turned, not a new one
        projecting, storage = ext("addon.blender.projecting"), ext("addon.core.record.storage")
        fresh, _ = projecting.run(projecting.read(world), storage.params_of(group))
        n = sphere.fibonacci(200)
        want = model.irradiance_of(storage.group(fresh), n)  # projected under the current turn and strength
        got = model.diffuse(world, n) * math.pi
        assert np.abs(got - want).max() <= SETTLED * np.abs(want).max() + SAME_SH["atol"]

    @invariant()
    def twins_show_their_own_materials_as_they_are(self):
        signature = ext("addon.blender.nodes").materials.signature
        for name in self.artist_materials():  # no node of the preview's in the artist's materials
            mat = bpy.data.materials[name]
            assert not any(n.type == "GROUP" or n.type == "EMISSION" for n in mat.node_tree.nodes), name
        for obj in bpy.context.scene.objects:
            saved = obj.get("basis_lighting_materials") or {}
            for i, slot in enumerate(obj.material_slots):
                own = slot.material.get(TWIN_OF) if slot.material is not None else None
                if own is not None:
                    assert saved.get(str(i)) == own, (obj.name, i)
                    assert slot.material["basis_lighting_built_from"] == signature(own), slot.material.name

    @invariant()
    def previews_show_their_model(self):
        shown = self.showing()
        if not shown:
            return
        hidden = [o for o in bpy.context.scene.objects if o.type == "MESH" and o not in shown and not o.hide_render]
        for o in hidden:
            o.hide_render = True
        try:
            passes, mask = render(os.path.join(self.folder, "step.exr"))
        finally:
            for o in hidden:
                o.hide_render = False
        if mask.sum() < 20:
            return  # out of the camera's view
        Artist.ran["renders"] += 1
        mat = preview_material(self.world)
        n = unit(passes["Normal"][mask].astype(np.float64))
        shading, roughness = mat.get("basis_lighting_shading", "DIFFUSE"), self.group_node().inputs["Roughness"].default_value
        want = model.shown(self.world, shading, roughness, n, camera_view(bpy.context.scene))
        error = model.rel_rms(passes["Combined"][mask][:, :3], want)
        # Twice the suite's budget: 24 x 24 renders of small objects in any orientation leave few
        # pixels, many at grazing normals, where the half-float Normal pass counts most.
        assert error < 2 * PREVIEW_RMS, f"preview {100 * error:.2f} % RMS off its stored model"

    @invariant()
    def shadows_show_their_transfer_and_stale_bakes_say_so(self):
        transfer, status = ext("addon.blender.transfer.bake"), ext("ui.status")
        ext("addon.blender.transfer.relight").relight_all()  # what the handlers run before a render
        said = {line.split("'")[1]: stale for line, stale in status.shadow_lines(bpy.context.scene)}
        for obj in self.meshes():
            if transfer.record_of(obj) is not None:
                assert said[obj.name] == bool(transfer.stale(obj)), (obj.name, transfer.stale(obj))
        shown = self.showing(baked=True)
        group = self.world.get("basis_lighting")
        if not shown or group is None or group["method"] != "SH" or model.mapping(self.world) is not None:
            return  # Haar and turned worlds: the atlas holds the relight of the turned terms, checked in test_shadows
        atlas = next(im for im in bpy.data.images if im.get("basis_lighting_level") == "shadows"
                     and im.get("basis_lighting_model") == self.world)
        width = atlas.size[0]
        pixels = np.array(atlas.pixels[:], np.float32).reshape(width, width, 4)[..., :3]
        coeffs = coefficients(self.world) * model.strength_factor(self.world)
        hidden = [o for o in bpy.context.scene.objects if o.type == "MESH" and not o.hide_render]
        for obj in shown:
            rec, (u0, v0, size) = obj[KEY], obj[RECT]
            n = rec["side"]
            t = np.array(rec["transfer"], np.float64).reshape(rec["samples"], -1)
            want = np.maximum(t @ coeffs[: t.shape[1]], 0.0)
            x0, y0 = round(u0 * width), round(v0 * width)
            j, i = np.divmod(np.array(rec["texels"]), n)
            np.testing.assert_allclose(pixels[y0 + j, x0 + i], want, rtol=1e-4, atol=1e-5)  # the atlas: max(0, L . T)
            for o in hidden:
                o.hide_render = o != obj
            try:
                passes, mask = render(os.path.join(self.folder, "baked.exr"))
            finally:
                for o in hidden:
                    o.hide_render = False
            if mask.sum() < 20 or preview_material(self.world).get("basis_lighting_shading", "DIFFUSE") not in (
                    "DIFFUSE", "MATERIALS"):  # (the clay of the Materials shading shows diffuse)
                continue
            Artist.ran["baked renders"] += 1
            seen = passes["Combined"][mask][:, :3].astype(np.float64)
            square = pixels[y0 : y0 + n, x0 : x0 + n].reshape(-1, 3).astype(np.float64)
            nearest = np.abs(seen[:, None, :] - square[None, :, :]).max(axis=2).min(axis=1)
            assert (nearest <= TEXEL_SHOWN * max(square.max(), 1e-6) + 1e-4).mean() > 0.95, \
                f"'{obj.name}' renders values that are not its texels"


@heavy_on((4, 2), (5, 3))  # one line of each CI slot, each its own sequences
def test_artist_sequences(extension):
    try:
        run_state_machine_as_test(seed(LINE_SEED)(Artist), settings=settings(  # no shrinking: each step renders
            max_examples=SEQUENCES, stateful_step_count=STEPS, deadline=None, database=None,
            phases=[Phase.explicit, Phase.generate], suppress_health_check=list(HealthCheck)))
    finally:
        print(f"\nartist sequences: {Artist.ran['sequences']} sequences, {Artist.ran['steps']} steps, "
              f"{Artist.ran['renders']} renders and {Artist.ran['baked renders']} of texel-baked objects checked "
              f"(asked for {SEQUENCES} of up to {STEPS} steps, seed {LINE_SEED}); steps: {Artist.ran['rules']}")
