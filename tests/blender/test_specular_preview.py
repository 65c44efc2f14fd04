"""The glossy preview: the node group's Specular output in EEVEE renders against numpy, SH above
the roughness where the stored model meets the tolerance and the prefiltered maps below it."""
import contextlib
import math

import bpy
import numpy as np
import pytest

from basis_lighting.addon.core.basis import irradiance, rotation
from basis_lighting.addon.core.image import sphere
from basis_lighting.addon.core.image.pixels import LUMINANCE
from basis_lighting.addon.core.record import storage
from tests.blender import model
from tests.blender.lines import heavy_on
from tests.blender.scene import (coefficients, environment_world, extension_module, load_bundled, model_group,
                                 group_node, plane_facing, preview_scene, render, select_only, unit)
from tests.tolerances import EEVEE_SPECULAR

VIEW = np.array([0.0, 1.0, 0.0])  # the preview camera looks along +Y (orthographic)


def specular_preview(world, **projection):
    """The world projected with Specular and its preview showing the Specular output, one sample."""
    assert bpy.ops.basis_lighting.project_world(specular=True, **projection) == {"FINISHED"}
    preview_scene()
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="SPECULAR") == {"FINISHED"}
    bpy.context.scene.eevee.taa_render_samples = 1
    return world


@pytest.fixture(scope="module")
def glossy(extension, tmp_path_factory):
    world = environment_world(load_bundled("forest"), name="Glossy world", rotation=(0.0, 0.0, math.radians(30)))
    return specular_preview(world, method="SH", bands=7), tmp_path_factory.mktemp("glossy")


def render_at(world, folder, roughness, name):
    group_node(world).inputs["Roughness"].default_value = roughness
    passes, mask = render(str(folder / f"{name}.exr"))
    n = unit(passes["Normal"][mask].astype(np.float64))
    return passes["Combined"][mask], n


def test_the_stored_model_says_where_sh_serves(glossy):
    world, _ = glossy
    group = world["basis_lighting"].to_dict()
    # Forest at 7 bands: SH specular 0.46 % at roughness 2/3 and 0.55 % at 1, 27 % at 1/3 (measured).
    assert group["specular_sh_from"] == pytest.approx(2 / 3)
    assert group["specular_levels"] == pytest.approx([0.0, 1 / 6, 1 / 3, 2 / 3])
    assert all(e <= 0.01 for r, e in zip(group["specular_checked"], group["specular_errors"]) if r >= 2 / 3 - 1e-9)
    tree = model_group(world)
    assert tree.nodes["Group Output"].inputs["Specular"].is_linked


# Maps 0 and 1/6 mixed by alpha, maps 1/3 and 2/3 mixed by roughness, then SH.
@pytest.mark.parametrize("roughness", [0.1, 0.5, 0.85])
def test_eevee_specular_matches_numpy(glossy, roughness):
    world, folder = glossy
    got, n = render_at(world, folder, roughness, f"specular-{roughness}")
    assert len(got) > 5000
    want = model.glossy(world, roughness, n, VIEW)
    assert np.sqrt(np.mean((got - want) ** 2)) <= EEVEE_SPECULAR * np.sqrt(np.mean(want**2))


def test_both_adds_diffuse_and_specular(glossy):
    world, folder = glossy
    assert bpy.ops.basis_lighting.preview_shading(shading="BOTH") == {"FINISHED"}
    try:
        got, n = render_at(world, folder, 0.85, "both")
    finally:
        bpy.ops.basis_lighting.preview_shading(shading="SPECULAR")
    want = irradiance.evaluate(coefficients(world), n) / math.pi + model.glossy(world, 0.85, n, VIEW)
    assert np.sqrt(np.mean((got - want) ** 2)) <= EEVEE_SPECULAR * np.sqrt(np.mean(want**2))


def test_a_haar_model_has_maps_at_every_level_and_a_plain_model_none(extension):
    world = environment_world(load_bundled("sunset"), name="Glossy Haar world")
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64, specular=True) == {"FINISHED"}
    group = world["basis_lighting"].to_dict()
    # No SH to serve any roughness, so maps at every rung, 0 to 1.
    assert "specular_sh_from" not in group and group["specular_levels"] == pytest.approx([0, 1 / 6, 1 / 3, 2 / 3, 1])
    tree = model_group(world)
    levels = [n.image.get("basis_lighting_level") for n in tree.nodes if n.type == "TEX_ENVIRONMENT"]
    assert sorted(k for k in levels if k is not None) == [0, 1, 2, 3, 4]  # the rung at 1/6 keyed last
    assert tree.nodes["Group Output"].inputs["Specular"].is_linked
    # Projected again without Specular: the maps go, and so do the group's specular nodes.
    assert bpy.ops.basis_lighting.project_world(method="HAAR", terms=64) == {"FINISHED"}
    assert not [im for im in bpy.data.images if im.get("basis_lighting_model") == world
                and isinstance(im.get("basis_lighting_level"), int)]  # (the split-sum table may stay)
    assert not tree.nodes["Group Output"].inputs["Specular"].is_linked


SUN_TURN = (0.0, 0.0, math.radians(-40))  # the sunny world's Mapping rotation


@pytest.fixture(scope="module")
def sunny(extension, tmp_path_factory):
    # Haar, so maps serve every roughness, with the sunset's sun apart; turned, so the sun turns live.
    world = environment_world(load_bundled("sunset"), name="Glossy sun world", rotation=SUN_TURN)
    return specular_preview(world, method="HAAR", terms=64), tmp_path_factory.mktemp("sunny")


def test_the_sun_is_stored_apart_from_the_maps(sunny):
    world, _ = sunny
    group = world["basis_lighting"].to_dict()
    image = next(n.image for n in world.node_tree.nodes if n.type == "TEX_ENVIRONMENT")
    rgb = model.image_rgb(image)[::-1]  # top row first
    row, col = np.unravel_index(np.argmax(rgb @ LUMINANCE), rgb.shape[:2])
    brightest = sphere.equirect_grid(*rgb.shape[:2])[0][row, col] @ rotation.euler_xyz(np.array(SUN_TURN))
    # The stored direction (world axes, the Mapping's turn applied) is the brightest pixel's, within its 0.35 degrees.
    assert math.degrees(math.acos(min(1.0, brightest @ group["specular_sun_direction"]))) < 0.5
    assert 0 < group["specular_sun_radius"] < math.radians(0.75)
    assert min(group["specular_sun_energy"]) > 0
    assert storage.specular_text(group).endswith(", the sun apart")  # what the panel's box says


# Near a mirror the glint is the sun's lobe, a few pixels far above the sky; at 0.4 a soft one.
@pytest.mark.parametrize("roughness, peak", [(0.1, 20), (0.4, 5)])
def test_eevee_draws_the_suns_glint_as_numpy_does(sunny, roughness, peak):
    world, folder = sunny
    got, n = render_at(world, folder, roughness, f"sun-{roughness}")
    want = model.glossy(world, roughness, n, VIEW)
    assert want.max() > peak * np.median(want)  # the glint is in view
    assert np.sqrt(np.mean((got - want) ** 2)) <= EEVEE_SPECULAR * np.sqrt(np.mean(want**2))


def _rms(x):
    return float(np.sqrt(np.mean(x**2)))


# The Materials twins feed EEVEE's ambient occlusion to the Occlusion input: it darkens the world's
# reflection in creases, but a sun's glint is the sun's visibility, which AO does not tell.
def test_occlusion_scales_the_worlds_specular_not_the_suns_glint(sunny):
    world, folder = sunny
    node = group_node(world)
    node.inputs["Occlusion"].default_value = 0.25
    try:
        got, n = render_at(world, folder, 0.1, "sun-occluded")
    finally:
        node.inputs["Occlusion"].default_value = 1.0
    want, open_ = model.glossy(world, 0.1, n, VIEW, occlusion=0.25), model.glossy(world, 0.1, n, VIEW)
    # Relative to the unoccluded output, as the glint test's: the error is the glint's, which Occlusion keeps.
    scale = EEVEE_SPECULAR * _rms(open_)
    assert _rms(got - want) <= scale
    for wrong in (open_, 0.25 * open_):
        assert _rms(wrong - want) > 5 * scale  # either mistake would show


# A shading normal turned to the sun (a normal map's) lights no face turned away from it: the surface
# shadows itself there, and Cycles reflects no light from behind the face.
def test_the_suns_glint_needs_the_face_turned_to_the_sun(sunny):
    world, folder = sunny
    sun = storage.sun(world[storage.KEY].to_dict())
    assert np.allclose(model.to_stored(world, np.eye(3)), np.eye(3))  # unturned since projected
    half = unit((sun.direction - VIEW)[None])[0]  # every pixel's shading normal mirrors the sun to the camera
    node = group_node(world)
    node.inputs["Normal"].default_value = half
    try:
        got, faces = render_at(world, folder, 0.1, "sun-faces")
    finally:
        node.inputs["Normal"].default_value = (0.0, 0.0, 0.0)
    facing = faces @ sun.direction
    clear = np.abs(facing) > 0.1  # the terminator's pixels mix faces of both sides
    assert 0.2 < np.mean(facing > 0) < 0.8
    want = model.glossy(world, 0.1, np.broadcast_to(half, faces.shape), VIEW, faces=faces)
    assert _rms((got - want)[clear]) <= EEVEE_SPECULAR * _rms(want[clear])
    lit_everywhere = model.glossy(world, 0.1, np.broadcast_to(half, faces.shape), VIEW)
    assert _rms((lit_everywhere - want)[clear]) > 5 * EEVEE_SPECULAR * _rms(want[clear])


def _on_plane(scene, shape, normal):
    """The world point on the plane through the origin with `normal` that each pixel of an image
    of `shape` (H, W, top row first) sees through the orthographic camera."""
    m, camera = np.array(scene.camera.matrix_world), scene.camera.data
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    u, v = (cols + 0.5) / shape[1] - 0.5, 0.5 - (rows + 0.5) / shape[0]
    origins = m[:3, 3] + camera.ortho_scale * (u[..., None] * unit(m[:3, 0]) + v[..., None] * unit(m[:3, 1]))
    return origins - ((origins @ normal) / (VIEW @ normal))[..., None] * VIEW


@contextlib.contextmanager
def _without_the_stage(*made):
    """The stage's meshes hidden (neither seen nor casting shadows) while the test's own objects
    `made` stand alone; those are removed after."""
    stage = [o for o in bpy.context.scene.objects if o.type == "MESH" and o not in made]
    for obj in stage:
        obj.hide_set(True)
        obj.hide_render = True
    try:
        yield
    finally:
        for obj in made:
            bpy.data.objects.remove(obj)
        for obj in stage:
            obj.hide_set(False)
            obj.hide_render = False


# A bake casts rays to the sun it draws apart, and the glint is none where they were blocked: a ball
# between a glossy floor and the sun leaves a spot of the world's reflection alone. Vertices of a
# 64 x 64 grid, and the texels of a 4-vertex plane (the atlas's alpha). Each case on one line of each
# CI slot (10-18 s; both passed on 4.2.23, 4.5, 5.0.1 and 5.3.1).
@pytest.mark.parametrize("sampling", [pytest.param("VERTICES", marks=heavy_on((4, 2), (5, 3))),
                                      pytest.param("TEXELS", marks=heavy_on((4, 5), (5, 0)))])
def test_a_bake_shadows_the_suns_glint(sunny, sampling):
    world, folder = sunny
    scene, sun = bpy.context.scene, storage.sun(world[storage.KEY].to_dict())
    half = unit((sun.direction - VIEW)[None])[0]  # the floor mirrors the sun to the camera everywhere
    if sampling == "VERTICES":
        bpy.ops.mesh.primitive_grid_add(x_subdivisions=64, y_subdivisions=64, size=2.0)
        floor = bpy.context.active_object
        floor.rotation_mode = "QUATERNION"
        guide = plane_facing(half, (0.0, 0.0, 0.0))
        floor.rotation_quaternion = guide.rotation_quaternion
        bpy.data.objects.remove(guide)
    else:
        floor = plane_facing(half, (0.0, 0.0, 0.0), 2.0)
    centre, radius = 3.0 * sun.direction, 0.4
    bpy.ops.mesh.primitive_uv_sphere_add(radius=radius, location=tuple(centre))
    bake = extension_module("addon.blender.transfer.bake")
    with _without_the_stage(floor, bpy.context.active_object):
        select_only(floor)
        assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
        assert bpy.ops.basis_lighting.bake_transfer(sampling=sampling, face_size="16") == {"FINISHED"}
        rec = bake.record_of(floor)
        spacing = 2.0 / 64 if sampling == "VERTICES" else rec["texel"]
        assert rec["sampling"] == sampling and len(rec["sun_hidden"]) > 0
        group_node(world).inputs["Roughness"].default_value = 0.1
        passes, mask = render(str(folder / f"sun-shadow-{sampling}.exr"))
        got, n = passes["Combined"][mask], unit(passes["Normal"][mask])
        points = _on_plane(scene, mask.shape, half)[mask]
        to_ball = centre - points
        miss = np.linalg.norm(to_ball - (to_ball @ sun.direction)[:, None] * sun.direction, axis=1)
        floor_px = n @ half > 0.999  # not the ball
        clear = floor_px & (np.abs(miss - radius) > 3 * spacing)  # a sample's spacing blurs the spot's edge
        shadowed = miss < radius
        assert (clear & shadowed).sum() > 100 and (clear & ~shadowed).sum() > 1000
        want = model.glossy(world, 0.1, n, VIEW, sunlit=(~shadowed).astype(float))
        open_ = model.glossy(world, 0.1, n, VIEW)
        scale = EEVEE_SPECULAR * _rms(open_[clear])
        assert _rms((got - want)[clear]) <= scale
        assert _rms((open_ - want)[clear]) > 5 * scale  # an unshadowed glint would show
        # The world turned past the bake's rays: the glint is unshadowed again, and the bake says why.
        mapping = next(nd for nd in world.node_tree.nodes if nd.type == "MAPPING")
        mapping.inputs["Rotation"].default_value[2] += math.radians(5)
        try:
            extension_module("addon.blender.transfer.relight").relight_all()
            assert "the sun moved" in bake.stale(floor)
            if sampling == "VERTICES":
                seen = np.empty(len(floor.data.vertices), np.float32)
                floor.data.attributes[storage.SUNLIT].data.foreach_get("value", seen)
            else:
                seen = np.array(extension_module("addon.blender.nodes").common.atlas_image(world).pixels[:])[3::4]
            assert seen.min() == 1.0
        finally:
            mapping.inputs["Rotation"].default_value[2] -= math.radians(5)


# A vertex stands for its faces: a post between one corner of a 4-vertex floor and the sun blocks
# that corner's own ray, not those from a third of the way along its edges, so the corner stays lit
# (hidden, it would take the glint from the floor's two triangles); a wall over the whole floor hides all four.
def test_a_vertex_is_hidden_from_the_sun_only_where_its_faces_are_too(sunny):
    from mathutils import Vector
    world, _ = sunny
    sun = storage.sun(world[storage.KEY].to_dict()).direction
    bake = extension_module("addon.blender.transfer.bake")
    for size, hidden in ((0.1, []), (8.0, [0, 1, 2, 3])):
        up = unit((sun + (0.0, 0.0, 1.0))[None])[0]
        floor = plane_facing(up, (0.0, 0.0, 0.0), 2.0)
        bpy.context.view_layer.update()  # its matrix_world turned
        corner = np.array(floor.matrix_world @ floor.data.vertices[0].co)
        bpy.ops.mesh.primitive_cube_add(size=size, location=tuple(corner + 0.5 * sun if size < 1 else 6.0 * sun))
        blocker = bpy.context.active_object
        with _without_the_stage(floor, blocker):
            select_only(floor)
            assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", face_size="16") == {"FINISHED"}
            assert sorted(bake.record_of(floor)["sun_hidden"]) == hidden
            seen = bpy.context.scene.ray_cast(bpy.context.evaluated_depsgraph_get(), Vector(corner + 1e-3 * up),
                                              Vector(sun))
            assert seen[4] == blocker  # the corner's own ray meets the blocker either way


class Layout:
    """A stand-in for a panel's UILayout that records what it is asked to draw."""

    def __init__(self, log):
        self.log, self.use_property_split, self.use_property_decorate, self.enabled = log, False, False, True

    def __getattr__(self, name):  # row, column, box, grid_flow: nested layouts
        return lambda *a, **k: Layout(self.log)

    def operator(self, idname, **kw):
        self.log.append((idname, kw.get("text"), kw.get("depress")))
        return type("Properties", (), {})()

    def prop(self, data, name, **kw):
        self.log.append(("prop", name, kw.get("text")))


def test_the_preview_panel_offers_the_shadings_and_the_roughness(glossy):
    bpy.context.scene.world = glossy[0]  # the panel shows the scene's world, which other tests change
    panel = extension_module("ui.panel")
    log = []
    panel.BASISLIGHT_PT_preview.draw(type("Panel", (), {"layout": Layout(log)})(), bpy.context)
    shadings = [(text, depress) for idname, text, depress in log if idname == "basis_lighting.preview_shading"]
    assert shadings == [("Diffuse", False), ("Specular", True), ("Both", False), ("Materials", False)]  # it shows Specular
    assert ("prop", "default_value", "Roughness") in log
    log.clear()
    settings = bpy.context.scene.basis_lighting_settings
    settings.specular = True
    try:
        panel.BASISLIGHT_PT_model.draw(type("Panel", (), {"layout": Layout(log)})(), bpy.context)
    finally:
        settings.property_unset("specular")
    shown = [name for kind, name, _ in log if kind == "prop"]
    assert {"specular", "min_roughness", "tolerance"} <= set(shown)
