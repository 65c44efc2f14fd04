"""The built zip installs, enables, unregisters cleanly and registers again (under bpy)."""
import os
import subprocess
import sys

import bpy
import numpy as np
import pytest

from tests.blender.scene import MODULE, extension_module
from tests.tolerances import SAME_SH

EXPECTED = {bpy.types.Operator: ["BASIS_LIGHTING_OT_project_world", "BASIS_LIGHTING_OT_add_preview",
                                  "BASIS_LIGHTING_OT_remove_preview", "BASIS_LIGHTING_OT_toggle_preview",
                                  "BASIS_LIGHTING_OT_error_table", "BASIS_LIGHTING_OT_make_pictures",
                                  "BASIS_LIGHTING_OT_export", "BASIS_LIGHTING_OT_scene_setting",
                                  "BASIS_LIGHTING_OT_preview_shading", "BASIS_LIGHTING_OT_update_world"],
            bpy.types.Panel: ["BASISLIGHT_PT_world", "BASISLIGHT_PT_model", "BASISLIGHT_PT_preview",
                              "BASISLIGHT_PT_pictures", "BASISLIGHT_PT_error_table", "BASISLIGHT_PT_export"],
            bpy.types.PropertyGroup: ["BASISLIGHT_PG_settings"],
            bpy.types.AddonPreferences: ["BASISLIGHT_AP_preferences"]}
ALL = sum(len(names) for names in EXPECTED.values())
SHIPPED = {"__init__.py", "convert.py", "blender_manifest.toml", "README.md", "addon", "operators", "ui", "wheels"}


def registered_names():
    return {name for base, names in EXPECTED.items() for name in names if base.bl_rna_get_subclass_py(name)}


def our_handlers():
    """(handler list, function) pairs whose function comes from the extension."""
    return [(name, fn.__module__) for name in dir(bpy.app.handlers)
            if isinstance(getattr(bpy.app.handlers, name), list)
            for fn in getattr(bpy.app.handlers, name) if getattr(fn, "__module__", "").startswith(MODULE)]


def test_installed_and_enabled(extension):
    assert MODULE in bpy.context.preferences.addons
    assert len(registered_names()) == ALL
    assert hasattr(bpy.types.Scene, "basis_lighting_settings")


def test_unregister_leaves_nothing_and_register_again(extension):
    handlers = our_handlers()
    # Haar map sync and relight (depsgraph, frame change, render; and finding the baked meshes
    # again after a load, undo or redo), Auto Update (depsgraph, frame change, render)
    assert sorted(h for h, _ in handlers) == ["depsgraph_update_post", "depsgraph_update_post", "frame_change_post",
                                              "frame_change_post", "load_post", "redo_post", "render_pre",
                                              "render_pre", "undo_post"]
    assert hasattr(bpy.types.World, "basis_lighting_auto_update")
    bpy.ops.preferences.addon_disable(module=MODULE)
    assert registered_names() == set()
    assert not hasattr(bpy.types.Scene, "basis_lighting_settings")
    assert not hasattr(bpy.types.World, "basis_lighting_auto_update")
    assert not hasattr(bpy.types.World, "basis_lighting_stale")
    assert "project_world" not in dir(bpy.ops.basis_lighting)
    assert our_handlers() == []
    bpy.ops.preferences.addon_enable(module=MODULE)
    assert len(registered_names()) == ALL and hasattr(bpy.types.Scene, "basis_lighting_settings")
    assert our_handlers() == handlers


def test_preferences_hold_the_panel_defaults(extension):
    settings_ui = extension_module("ui.settings")
    prefs = bpy.context.preferences.addons[MODULE].preferences
    artist = bpy.data.scenes.new("Artist scene")
    artist.basis_lighting_settings.bands = 9  # set by the artist: kept
    untouched = bpy.data.scenes.new("Untouched scene")
    value = lambda scene, name: settings_ui.value(scene.basis_lighting_settings, name)
    assert (value(untouched, "bands"), value(untouched, "method")) == (3, "SH")
    try:
        prefs.bands, prefs.method, prefs.tolerance = 7, "AUTO", 0.02
        fresh = bpy.data.scenes.new("Fresh scene")
        for scene in (untouched, fresh):  # never set: the new defaults, with nothing re-registered
            got = value(scene, "bands"), value(scene, "method"), round(value(scene, "tolerance"), 6)
            assert got == (7, "AUTO", 0.02)
        assert value(artist, "bands") == 9
        # The button beside a setting: own value (starting from the preference), or follow again.
        with bpy.context.temp_override(scene=untouched):
            assert bpy.ops.basis_lighting.scene_setting(name="bands", follow=False) == {"FINISHED"}
            untouched.basis_lighting_settings.bands = 5
            prefs.bands = 11
            assert value(untouched, "bands") == 5
            assert bpy.ops.basis_lighting.scene_setting(name="bands", follow=True) == {"FINISHED"}
            assert value(untouched, "bands") == 11
        # The operator's own defaults stay as documented for scripts.
        assert bpy.ops.basis_lighting.project_world.get_rna_type().properties["bands"].default == 3
    finally:
        prefs.bands, prefs.method, prefs.tolerance = 3, "SH", 0.01


def test_each_setting_is_declared_once(extension):
    # The operator, the scene settings and the preferences carry the core's definition: same
    # label, default and limits or items (the batch's options are checked in test_batch_images).
    from basis_lighting.addon.core.model.settings import SETTINGS
    holders = [bpy.ops.basis_lighting.project_world.get_rna_type(), bpy.context.scene.basis_lighting_settings.bl_rna,
               bpy.context.preferences.addons[MODULE].preferences.bl_rna]
    for s in SETTINGS.values():
        for rna in holders:
            prop = rna.properties[s.name]
            assert (prop.name, prop.description) == (s.label, s.description)
            if s.items:
                assert [i.identifier for i in prop.enum_items] == [str(v) for v in s.values]
                assert prop.default == str(s.default)
            else:
                assert prop.default == pytest.approx(s.default)  # a float property holds float32
            if s.low is not None:
                assert (prop.hard_min, prop.hard_max) == pytest.approx((s.low, s.high))
    s = bpy.context.scene.basis_lighting_settings
    s.bands = 200  # clamped at the shared limit, as the operator clamps it
    assert s.bands == SETTINGS["bands"].high


def test_registers_and_explains_without_the_image_modules(tmp_path):
    # A Blender whose Python lacks OpenImageIO and OpenEXR: the extension still registers and
    # projects worlds; only image-file batch inputs fail, saying what is missing.
    from tests.data import ROOT, bundled_hdris
    code = (f"import sys; sys.modules['OpenImageIO'] = None; sys.modules['OpenEXR'] = None; "
            f"sys.path.insert(0, {ROOT!r}); import convert, bpy; package, _ = convert._package(); "
            f"print('registered', hasattr(bpy.ops.basis_lighting, 'project_world')); "
            f"from basis_lighting.addon.blender import batch; "
            f"code = batch.main(['--out', {str(tmp_path)!r}, {bundled_hdris()['forest']!r}]); "
            f"package.unregister(); sys.exit(code)")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert "registered True" in result.stdout
    assert result.returncode == 1 and "the Python module OpenImageIO is not installed" in result.stderr


def test_split_platform_zips_hold_their_openexr_wheels(tmp_path):
    import zipfile

    from tests.blender.scene import BLENDER_EXT, build_zips
    tags = {"linux_x64": "manylinux_2_28_x86_64", "macos_arm64": "macosx_11_0_arm64",
            "macos_x64": "macosx_10_15_x86_64", "windows_x64": "win_amd64"}
    zips = build_zips(str(tmp_path))
    assert sorted(zips) == sorted(tags)
    for platform, path in zips.items():
        subprocess.run([sys.executable, BLENDER_EXT, "validate", path], check=True, stdout=subprocess.DEVNULL)
        names = zipfile.ZipFile(path).namelist()
        # The extension and its wheels only: tests, benchmarks and their helpers stay out.
        assert {n.split("/")[0] for n in names} == SHIPPED
        wheels = sorted(n for n in names if n.endswith(".whl"))
        # Python 3.11 for Blender 4.2 to 5.0, 3.13 from 5.1: each zip has both, for its platform only.
        assert wheels == [f"wheels/openexr-3.5.3-cp{v}-cp{v}-{tags[platform]}.whl" for v in (311, 313)]


def test_bundled_openexr_writes_the_exr_maps(tmp_path):
    # Real Blender's Python has numpy and OpenImageIO but not OpenEXR: a site folder without it,
    # run with `python -S`, stands for that. The zip's wheel must then be what writes the EXR.
    import json
    import sysconfig

    import OpenImageIO as oiio

    from tests.blender.scene import PLATFORM, build_zips
    from tests.data import ROOT
    zip_path = build_zips(str(tmp_path / "zips"))[PLATFORM]
    site = tmp_path / "site"
    site.mkdir()
    packages = sysconfig.get_paths()["purelib"]
    for name in os.listdir(packages):
        if not name.lower().startswith(("openexr", "imath")):
            os.symlink(os.path.join(packages, name), site / name)
    tests = os.path.dirname(os.path.abspath(__file__))
    env = dict(os.environ, HOME=str(tmp_path / "home"), PYTHONPATH=os.pathsep.join([str(site), ROOT]))
    base = str(tmp_path / "sunset")
    result = subprocess.run([sys.executable, "-S", os.path.join(tests, "without_openexr.py"), zip_path, base],
                            env=env, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-1500:] + result.stderr[-1500:]
    origin = next(line for line in result.stdout.splitlines() if line.startswith("OpenEXR from"))
    assert f"{os.sep}extensions{os.sep}" in origin and packages not in origin
    from basis_lighting.addon.core.basis import projection
    from basis_lighting.addon.core.image import pixels
    from tests.data import bundled_hdris, read_exr
    expected = projection.project_equirect(pixels.sanitize(read_exr(bundled_hdris()["sunset"]))[0], 3).ravel()
    for kind in ("radiance", "irradiance", "error"):
        inp = oiio.ImageInput.open(f"{base}.{kind}.exr")
        assert inp, oiio.geterror()
        header = json.loads(inp.spec().getattribute("basis_lighting"))
        inp.close()
        # The coefficients ride in the header as JSON: float64 text, so only the projection's own
        # float32 row sums (1e-6, README) separate them from this process's projection.
        assert header["method"] == "SH" and header["bands"] == 3
        np.testing.assert_allclose(header["sh"], expected, **SAME_SH)
