"""The Materials shading: each object's own materials lit by the basis lighting, against Cycles
rendering the same materials under the world (and EEVEE's own world lighting beside it)."""
import os

import bpy
import mathutils
import numpy as np
import pytest

from tests.blender.lines import heavy, heavy_on
from tests.blender.scene import (environment_world, extension_module, load_bundled, plane_facing, preview_scene, render,
                                 select_only, with_nodes)
from tests.blender.test_shadows import rel_rms
from tests.data import ROOT


@pytest.fixture(scope="module")
def worlds(extension):
    """The scene's world under a bundled HDRI, made and projected once (SH 7 bands with Specular);
    found by name, since an undo replaces every ID Python held."""
    def world(hdri):
        name = f"Materials {hdri}"
        if name not in bpy.data.worlds:
            environment_world(load_bundled(hdri), name=name)
            assert bpy.ops.basis_lighting.project_world(method="SH", bands=7, specular=True) == {"FINISHED"}
        bpy.context.scene.world = bpy.data.worlds[name]
        return bpy.data.worlds[name]
    return world


@pytest.fixture
def forest(worlds):
    return worlds("forest")


def principled(name, base=(0.8, 0.5, 0.3), metallic=0.0, roughness=0.5):
    mat = with_nodes(bpy.data.materials.new(name))
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (*base, 1.0)
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Roughness"].default_value = roughness
    return mat


def three_renders(tmp_path, mat, size=64, pixel=None, shadows=False):
    """(Materials preview, Cycles, EEVEE's own) of the preview sphere wearing `mat` (or a function
    of the sphere, as imported(name) makes: what to render instead): covered pixels. One sample at
    each pixel's centre, or with `pixel` (EEVEE's samples, the filter width) each pixel's
    footprint filtered alike by both engines, as textures and normal maps finer than a pixel need.
    With `shadows` the preview's diffuse is shadowed by a bake at the vertices, as an artist bakes
    under a sun."""
    sphere = preview_scene(size)
    scene = bpy.context.scene
    scene.render.film_transparent = True
    samples, width = pixel or (1, 0.01)
    scene.eevee.taa_render_samples, scene.render.filter_size, scene.cycles.filter_width = samples, width, width
    scene.cycles.samples, scene.cycles.use_denoising = 256, False
    if callable(mat):
        shown = mat(sphere)
    else:
        sphere.data.materials.append(mat)
        shown = [sphere]
    own, covered = render(str(tmp_path / "eevee.exr"))
    truth, traced = render(str(tmp_path / "cycles.exr"), "CYCLES")
    select_only(*shown)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}
    assert bpy.ops.basis_lighting.preview_shading(shading="MATERIALS") == {"FINISHED"}
    assert all(s.material.get("basis_lighting_twin_of") is not None for o in shown for s in o.material_slots)
    if shadows:
        assert bpy.ops.basis_lighting.bake_transfer(sampling="VERTICES", rays=256) == {"FINISHED"}
    preview, _ = render(str(tmp_path / "preview.exr"))
    mask = covered & traced
    return [image["Combined"][mask][:, :3] for image in (preview, truth, own)]


@pytest.mark.parametrize("metallic", [0.0, 1.0])
@pytest.mark.parametrize("roughness", [pytest.param(0.1, marks=heavy), 0.4, pytest.param(0.8, marks=heavy)])
def test_a_metal_and_a_dielectric_match_cycles_closer_than_eevee(forest, tmp_path, metallic, roughness):
    preview, truth, own = three_renders(tmp_path, principled(f"m{metallic} r{roughness}", metallic=metallic,
                                                             roughness=roughness))
    errors = rel_rms(preview, truth), rel_rms(own, truth)
    print(f"metallic {metallic} roughness {roughness}: preview {100 * errors[0]:.1f} %, EEVEE's own {100 * errors[1]:.1f} %")
    # Measured on 5.3.1 (64 px, Cycles 256 spp; preview / EEVEE's own): dielectric 0.1 4.8 / 29.9 %,
    # 0.4 2.5 / 16.0 %, 0.8 2.0 / 16.3 %; metal 0.1 6.5 / 73.5 %, 0.4 10.3 / 11.7 %, 0.8 6.8 / 7.2 %
    # (before the map rung at 1/6, mixed by alpha from the mirror: dielectric 0.1 5.4, metal 0.1 10.8;
    # before the Specular read at the lobe's matched roughness, and the split-sum texture read
    # Closest: metal 0.4 13.7 %, 0.8 14.3 %). The metals' margin is thin: what is left is the
    # lobe's shape (stretched along the plane of incidence at grazing, the preview's is round).
    assert errors[0] < errors[1]


def textured(name):
    """A dielectric whose base colour is Blender's colour grid, laid on by generated coordinates
    (the preview sphere has no UV map)."""
    mat = principled(name, roughness=0.5)
    tree = mat.node_tree
    image = bpy.data.images.new(f"{name} grid", 16, 16)  # blocks a few pixels wide: no detail to alias
    image.generated_type = "COLOR_GRID"
    texture, where = tree.nodes.new("ShaderNodeTexImage"), tree.nodes.new("ShaderNodeTexCoord")
    texture.image = image
    tree.links.new(where.outputs["Generated"], texture.inputs["Vector"])
    tree.links.new(texture.outputs["Color"], tree.nodes["Principled BSDF"].inputs["Base Color"])
    return mat


def normal_mapped(name):
    """A dielectric whose normals a tangent-space Normal Map bends, fed by a Noise Texture (at a
    strength that tilts them as a sculpted detail map does: at 1 a noise's colours turn some
    normals away from the camera, which Cycles shades black and no rasteriser does)."""
    mat = principled(name, roughness=0.3)
    tree = mat.node_tree
    noise, bend = tree.nodes.new("ShaderNodeTexNoise"), tree.nodes.new("ShaderNodeNormalMap")
    noise.inputs["Scale"].default_value = 4.0
    bend.inputs["Strength"].default_value = 0.3
    tree.links.new(noise.outputs["Color"], bend.inputs["Color"])
    tree.links.new(bend.outputs["Normal"], tree.nodes["Principled BSDF"].inputs["Normal"])
    return mat


def glowing(name):
    mat = principled(name, roughness=0.6)
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Emission Color"].default_value = (0.2, 0.4, 1.0, 1.0)
    bsdf.inputs["Emission Strength"].default_value = 0.5
    return mat


@pytest.mark.parametrize("make", [textured, normal_mapped, glowing], ids=lambda f: f.__name__)
def test_textures_normal_maps_and_emission_match_cycles_closer_than_eevee(forest, tmp_path, make):
    preview, truth, own = three_renders(tmp_path, make(make.__name__))
    errors = rel_rms(preview, truth), rel_rms(own, truth)
    print(f"{make.__name__}: preview {100 * errors[0]:.1f} %, EEVEE's own {100 * errors[1]:.1f} %")
    # Measured on 5.3.1 (preview / EEVEE's own): textured 5.6 / 13.3 %, normal-mapped 3.5 / 16.3 %,
    # emission 1.8 / 12.2 % (4.2.23 before the split-sum texture read Closest: normal-mapped 5.5 /
    # 19.7, emission 1.9 / 13.4).
    assert errors[0] < errors[1]


def _dump(mat):
    """Everything of a material's tree a twin might touch: its nodes, their unlinked values and
    image reads, its links."""
    tree = mat.node_tree
    return (sorted((n.name, n.bl_idname, getattr(n, "interpolation", None),
                    [repr(getattr(s, "default_value", None)) for s in n.inputs])
                   for n in tree.nodes),
            sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links))


def test_a_normal_maps_texels_are_read_bilinearly_at_level_0(extension, tmp_path):
    """materials.texels, which the twins read normal maps through: a 64-texel image of random
    values on a plane that fills a 16-px frame (each pixel 4 texels wide, one sample at its
    centre) renders the bilinear mix of the four texels around each centre, computed here from the
    image's own values. EEVEE's Linear reads the mipmap's average there instead."""
    bpy.data.objects.remove(preview_scene(16))
    scene = bpy.context.scene
    scene.eevee.taa_render_samples = 1
    plane = plane_facing((0.0, -1.0, 0.0), (0.0, 0.0, 0.0), size=scene.camera.data.ortho_scale, name="Texels")
    texels = np.random.default_rng(3).random((64, 64, 4), dtype=np.float32)
    texels[..., 3] = 1.0
    image = bpy.data.images.new("Random texels", 64, 64, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    image.pixels.foreach_set(texels.ravel())
    mat = with_nodes(bpy.data.materials.new("Texels"))
    tree = mat.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    texture, glow = tree.nodes.new("ShaderNodeTexImage"), tree.nodes.new("ShaderNodeEmission")
    texture.image = image
    tree.links.new(texture.outputs["Color"], glow.inputs["Color"])
    tree.links.new(glow.outputs[0], tree.nodes["Material Output"].inputs["Surface"])
    plane.data.materials.append(mat)
    mipmap, _ = render(str(tmp_path / "mipmap.exr"))
    extension_module("addon.blender.nodes").materials.texels(tree, texture)
    read, covered = render(str(tmp_path / "read.exr"))
    # Each pixel centre's place in texels (the image's rows run up, the render's down), and the
    # bilinear mix of the four texels around it.
    centre = (np.arange(16) + 0.5) / 16
    x, y = centre * 64 - 0.5, (1 - centre) * 64 - 0.5
    (column, right), (row, up) = ((np.floor(t).astype(int), t - np.floor(t)) for t in (x, y))
    texel = lambda dy, dx: texels[row[:, None] + dy, column[None, :] + dx, :3]
    across = lambda dy: texel(dy, 0) * (1 - right)[None, :, None] + texel(dy, 1) * right[None, :, None]
    want = across(0) * (1 - up)[:, None, None] + across(1) * up[:, None, None]
    error = lambda got: float(np.abs(got["Combined"][..., :3] - want).max())
    # Random texels in [0, 1] are 0.4 apart on average and a 4x4 mipmap texel 0.27 from a texel;
    # the taps' arithmetic is float32 on texel centres: 1e-3.
    assert covered.all() and error(read) < 1e-3 < 0.1 < error(mipmap), (error(read), error(mipmap))


def test_the_artists_materials_are_never_edited_and_come_back_by_identity(forest, tmp_path):
    """Twins follow edits (one that makes a material unreadable brings the clay), unreadable
    trees (a group that makes shaders, no output) and empty slots show the clay and are named, a
    material shared with an object without the preview stays on it, undo takes the shading
    back, and Remove Preview gives every slot its own material, twins gone."""
    sphere = preview_scene(32)
    own = principled("Own", metallic=0.0, roughness=0.5)
    missing = textured("Missing image")
    missing.node_tree.nodes["Image Texture"].image.source = "FILE"
    missing.node_tree.nodes["Image Texture"].image.filepath = str(tmp_path / "gone.png")
    bumpy = missing.node_tree.nodes.new("ShaderNodeNormalMap")  # an image without texels: the twin keeps its read
    missing.node_tree.links.new(missing.node_tree.nodes["Image Texture"].outputs["Color"], bumpy.inputs["Color"])
    missing.node_tree.links.new(bumpy.outputs["Normal"], missing.node_tree.nodes["Principled BSDF"].inputs["Normal"])
    grouped = principled("Grouped")  # its shader comes out of a node group the preview cannot look into
    inner = bpy.data.node_groups.new("Studio shader", "ShaderNodeTree")
    inner.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    inner.links.new(inner.nodes.new("ShaderNodeBsdfToon").outputs[0], inner.nodes.new("NodeGroupOutput").inputs[0])
    holder = grouped.node_tree.nodes.new("ShaderNodeGroup")
    holder.node_tree = inner
    grouped.node_tree.links.new(holder.outputs[0], grouped.node_tree.nodes["Material Output"].inputs["Surface"])
    no_output = principled("No output")
    no_output.node_tree.nodes.remove(no_output.node_tree.nodes["Material Output"])
    for mat in (own, missing, grouped, no_output, None):
        sphere.data.materials.append(mat)
    bpy.ops.mesh.primitive_cube_add(location=(4, 0, 0))
    other = bpy.context.object  # shares `own`, and gets no preview
    other.data.materials.append(own)
    before = {m.name: _dump(m) for m in (own, missing, grouped, no_output)}
    sphere.select_set(True)
    other.select_set(False)
    assert bpy.ops.basis_lighting.add_preview() == {"FINISHED"}  # in the shading the preview shows
    assert bpy.ops.basis_lighting.preview_shading(shading="DIFFUSE") == {"FINISHED"}
    bpy.ops.ed.undo_push(message="clay")
    assert bpy.ops.basis_lighting.preview_shading(shading="MATERIALS") == {"FINISHED"}
    shown = [s.material for s in sphere.material_slots]
    clay = extension_module("addon.blender.nodes").preview.material(bpy.context.scene.world)
    assert [m.get("basis_lighting_twin_of") for m in shown[:2]] == [own, missing]
    assert shown[2:] == [clay, clay, clay] and other.material_slots[0].material == own
    unread = extension_module("addon.blender.nodes").materials.unreadable
    assert "the group 'Studio shader' makes shaders" in unread(grouped) and "no Material Output" in unread(no_output)
    assert {m.name: _dump(m) for m in (own, missing, grouped, no_output)} == before  # never edited
    assert shown[1].node_tree.nodes["Image Texture"].outputs["Color"].links[0].to_node.type == "NORMAL_MAP"
    own.node_tree.nodes["Principled BSDF"].inputs["Roughness"].default_value = 0.25
    bpy.context.view_layer.update()  # the twin follows at the depsgraph update
    twin = sphere.material_slots[0].material
    assert twin.get("basis_lighting_twin_of") == own
    assert any(getattr(s, "default_value", None) == pytest.approx(0.25) for n in twin.node_tree.nodes
               if n.type == "GROUP" for s in n.inputs if s.name == "Roughness")
    toon = own.node_tree.nodes.new("ShaderNodeBsdfToon")  # unreadable now: the slot shows the clay
    own.node_tree.links.new(toon.outputs[0], own.node_tree.nodes["Material Output"].inputs["Surface"])
    bpy.context.view_layer.update()
    assert sphere.material_slots[0].material == clay
    own.node_tree.links.new(own.node_tree.nodes["Principled BSDF"].outputs[0],
                            own.node_tree.nodes["Material Output"].inputs["Surface"])
    own.node_tree.nodes.remove(toon)
    assert bpy.ops.basis_lighting.preview_shading(shading="MATERIALS") == {"FINISHED"}  # a twin again
    assert sphere.material_slots[0].material.get("basis_lighting_twin_of") == own
    bpy.ops.ed.undo_push(message="materials")
    bpy.ops.ed.undo()
    sphere = bpy.data.objects[sphere.name]
    assert all(s.material.get("basis_lighting_twin_of") is None for s in sphere.material_slots)  # the clay again
    bpy.ops.ed.redo()
    sphere = bpy.data.objects[sphere.name]
    assert bpy.ops.basis_lighting.remove_preview() == {"FINISHED"}
    names = [s.material.name if s.material else None for s in sphere.material_slots]
    assert names == ["Own", "Missing image", "Grouped", "No output", None]
    assert not [m for m in bpy.data.materials if m.get("basis_lighting_twin_of") is not None]


# The first three were measured while the preview was tuned; the Avocado and the Corset came after, unseen.
ASSETS = {name: os.path.join(ROOT, "tests", "assets", folder, f"{name}.glb")
          for name, folder in (("DamagedHelmet", "damaged_helmet"), ("WaterBottle", "water_bottle"),
                               ("BoomBox", "boom_box"), ("Avocado", "avocado"), ("Corset", "corset"))}


def imported(name):
    """A function of the preview sphere that imports the public glTF asset `name` (tests/assets)
    with Blender's own glTF importer and fits it where the sphere was (its bounding box's largest
    half-side 1; the sphere goes): the meshes to render."""
    def place(sphere):
        assert bpy.ops.import_scene.gltf(filepath=ASSETS[name]) == {"FINISHED"}
        meshes = [o for o in bpy.context.selected_objects if o.type == "MESH"]
        bpy.data.objects.remove(sphere)
        bpy.context.view_layer.update()
        corners = np.array([o.matrix_world @ mathutils.Vector(c) for o in meshes for c in o.bound_box])
        centre = 0.5 * (corners.min(0) + corners.max(0))
        radius = 0.5 * np.ptp(corners, axis=0).max()
        for root in {o for o in bpy.context.selected_objects if o.parent is None}:
            root.matrix_world = mathutils.Matrix.Translation(-mathutils.Vector(centre) / radius) @ \
                mathutils.Matrix.Scale(1.0 / radius, 4) @ root.matrix_world
        return meshes
    return place


def rel_rms_trimmed(got, want, share=0.001):
    """rel_rms without the `share` of pixels that are furthest off: a sun's glint on a mirror-like
    visor lands on other pixels in each renderer, and 5 of 7,800 pixels then carry 90 % of the
    plain RMS (measured on the helmet, in either renderer)."""
    error = np.sort(((got - want) ** 2).sum(axis=-1))
    return float(np.sqrt(error[: len(error) - int(share * len(error))].sum() / (want ** 2).sum()))


# Each pixel's footprint filtered alike (EEVEE 64 samples, both engines' 1.5-pixel filter) at 128 px:
# the helmet's textures and normal map are finer than a pixel, and one sample at each pixel's centre
# aliases differently in each engine (both 55-66 % off).
ASSET_PIXEL = (64, 1.5)


# Every line runs an asset; the slow ones (30-110 s in CI) spread over the lines: the helmet under
# forest on 4.2, the BoomBox under sunrise (baked) on 4.5 and under forest on 5.0, and on 5.3 the
# helmet under sunset, whose sun glints on low-roughness texels were the closest call (model.glossy).
# The bottle (30 s) runs beside them on 4.5 and 5.0, one line of each CI slot; the Corset, which the
# preview was not tuned on, on 4.5, the line with the most time to spare.
@pytest.mark.parametrize("name, hdri, shadows", [
    pytest.param("DamagedHelmet", "forest", False, marks=heavy_on((4, 2))),
    pytest.param("WaterBottle", "studio", False, marks=heavy_on((4, 5), (5, 0))),
    pytest.param("BoomBox", "forest", False, marks=heavy_on((5, 0))),
    pytest.param("BoomBox", "sunrise", True, marks=heavy_on((4, 5))),
    pytest.param("DamagedHelmet", "sunset", False, marks=heavy_on((5, 3))),
    pytest.param("Corset", "forest", False, marks=heavy_on((4, 5)))])
def test_public_pbr_assets_match_cycles_closer_than_eevee(worlds, tmp_path, name, hdri, shadows):
    """Real PBR assets as an artist imports them through Blender's glTF importer (tests/assets): the
    DamagedHelmet (2k base colour, metallic-roughness, normal, emissive and occlusion textures), the
    painted metal WaterBottle and the BoomBox (the same maps at 256²), and the Corset (fabric, its
    occlusion-roughness-metallic map at 256²), added once the preview was tuned on the other three.
    Under sunrise, whose sun holds most of its light and casts EEVEE's own shadows, the artist bakes
    the preview's."""
    worlds(hdri)
    preview, truth, own = three_renders(tmp_path, imported(name), size=128, pixel=ASSET_PIXEL, shadows=shadows)
    plain, trimmed = (rel_rms(preview, truth), rel_rms(own, truth)), \
        (rel_rms_trimmed(preview, truth), rel_rms_trimmed(own, truth))
    print(f"{name} under {hdri}: preview {100 * plain[0]:.1f} % ({100 * trimmed[0]:.1f} % without the worst "
          f"0.1 %), EEVEE's own {100 * plain[1]:.1f} % ({100 * trimmed[1]:.1f} %)")
    # Measured (plain / without the 0.1 % worst, preview vs EEVEE's own; this test's scenes are the
    # materials bench's), the normal maps read texel by texel (materials.texels):
    # - DamagedHelmet, forest: 4.2.23 17.5 / 14.2 vs 117.7 / 22.7 %, 5.3.1 17.3 / 14.3 vs 97.1 / 25.3;
    # - DamagedHelmet, sunset: 5.3.1 15.5 / 13.0 vs 16.7 / 14.9 (14.9 / 13.2 with the Cubic read before);
    # - WaterBottle, studio: 4.2.23 34.0 / 31.1 vs 83.6 / 79.1, 4.5.17 39.2 / 35.7 vs 125.2 / 117.7,
    #   5.0.1 40.4 / 36.5 vs 124.8 / 117.4, 5.3.1 38.7 / 35.2 vs 125.1 / 117.6;
    # - BoomBox, forest: 4.5.17 16.4 / 13.0 vs 29.4 / 21.3, 5.0.1 13.9 / 12.3 vs 27.3 / 20.7, 5.3.1 16.7 / 13.3
    #   vs 28.8 / 20.3 (20.3 / 15.5 with the Cubic read);
    # - BoomBox, sunrise, baked: 4.5.17 12.2 / 10.2 vs 17.6 / 12.7 (the glint shadowed too), 5.0.1 11.2 / 9.8
    #   vs 16.2 / 11.5, 5.3.1 13.2 / 10.1 vs 18.3 / 12.8; unbaked
    #   15.7 / 13.2 on 5.3.1 (EEVEE's own draws the sun as a light that casts shadows), and 25.7 / 16.4
    #   with the Cubic read, which blurred the 256-texel normal map's bevels;
    # - Corset, forest (unseen while tuning): 4.2.23 14.1 / 13.6 vs 23.2 / 23.0, 4.5.17 and 5.0.1 alike
    #   14.3 / 13.9 vs 22.2 / 22.0, 5.3.1 14.4 / 14.0 vs 20.2 / 19.9.
    # Part of each is Cycles' own noise at 256 samples (two seeds apart, one render's share: the
    # WaterBottle under studio 9.2 %, the BoomBox under sunset 4.1 %), which both sides carry alike.
    # A few glint pixels weigh much in the plain RMS (EEVEE's own has a 54x firefly on the helmet on
    # 5.3.1), so both measures must hold.
    assert plain[0] < plain[1] and trimmed[0] < trimmed[1]
