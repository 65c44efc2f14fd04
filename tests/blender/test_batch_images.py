"""convert.py as `make demo` runs it: a separate process with the bpy wheel."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from basis_lighting.addon.core.basis import projection
from basis_lighting.addon.core.image import pixels
from tests.data import ROOT, read_exr, write_image
from tests.tolerances import FLOAT32_IMAGE, FLOAT32_VALUE, SAME_HAAR, SAME_SH


def run_convert(*args, cwd):
    return subprocess.run([sys.executable, os.path.join(ROOT, "convert.py"), *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300)


def test_demo_conversion_writes_json_and_preview(hdris, tmp_path):
    out = tmp_path / "demo"
    result = run_convert("--bands", "3", "--out", str(out), "--render", str(out / "forest.png"),
                         hdris["forest"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert "converted 1 of 1" in result.stdout
    record = json.loads((out / "forest.json").read_text())
    assert record["method"] == "SH" and record["bands"] == 3 and record["layout"] == "EQUIRECTANGULAR"
    assert record["image_size"] == [1024, 512] and len(record["input_sha256"]) == 64
    img, _ = pixels.sanitize(read_exr(hdris["forest"]))
    np.testing.assert_allclose(np.reshape(record["sh"], (9, 3)), projection.project_equirect(img, 3),
                               **SAME_SH)
    import OpenImageIO as oiio
    png = np.asarray(oiio.ImageBuf(str(out / "forest.png")).get_pixels(oiio.FLOAT))
    alpha = png[..., 3]
    # The sphere covers pi/4 * (2 / 2.2)^2 = 65 % of the frame, lit brighter from the sky (top).
    assert abs((alpha > 0.5).mean() - 0.649) < 0.02
    top, bottom = png[40:60, 118:138, :3].mean(), png[196:216, 118:138, :3].mean()
    assert top > 1.2 * bottom


def test_batch_reports_bad_files_and_fails(hdris, tmp_path):
    empty = tmp_path / "empty.exr"
    empty.write_bytes(b"")
    result = run_convert("--out", str(tmp_path), hdris["sunset"], str(empty), str(tmp_path / "nope.hdr"),
                         cwd=tmp_path)
    assert result.returncode == 1
    assert "converted 1 of 3" in result.stdout
    assert "empty.exr: FAILED: the file is empty" in result.stderr
    assert "nope.hdr: FAILED: file not found" in result.stderr
    # The inputs' folders are mirrored below their common folder (here the file system's root).
    root = os.path.commonpath([os.path.dirname(hdris["sunset"]), str(tmp_path)])
    mirrored = lambda p: tmp_path / os.path.relpath(os.path.dirname(p), root)  # noqa: E731
    assert (mirrored(hdris["sunset"]) / "sunset.json").exists() and not (mirrored(empty) / "empty.json").exists()


def test_a_square_image_says_it_was_read_as_a_mirror_ball(tmp_path):
    disk = np.ones((32, 32, 3), np.float32)
    disk[0, 0] = -1e-4  # a repair too small to matter: in the JSON's notes, not on the progress line
    path = write_image(tmp_path / "probe.exr", disk)  # EXR: Radiance HDR has no negative values
    guessed = run_convert("--out", "guessed", path, cwd=tmp_path)
    told = run_convert("--layout", "mirrorball", "--out", "told", path, cwd=tmp_path)
    assert guessed.returncode == told.returncode == 0, guessed.stderr + told.stderr
    line = next(x for x in guessed.stdout.splitlines() if x.startswith("[1/1]"))
    assert "read as a mirror ball" in line and "--layout angular" in line and "negative" not in line
    notes = json.loads((tmp_path / "guessed" / "probe.json").read_text())["notes"]
    assert any("--layout angular" in n for n in notes) and any("negative" in n for n in notes)
    assert "mirror ball" not in told.stdout
    assert not any("mirror ball" in n for n in json.loads((tmp_path / "told" / "probe.json").read_text())["notes"])


def test_haar_conversion(hdris, tmp_path):
    result = run_convert("--method", "HAAR", "--terms", "64", "--face-size", "32", "--out", str(tmp_path),
                         hdris["city"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "city.json").read_text())
    assert record["method"] == "HAAR" and record["face_size"] == 32 and len(record["haar_index"]) == 64
    assert record["parameters"] == {"method": "HAAR", "terms": 64, "face_size": 32, "rule": "IRRADIANCE"}
    from basis_lighting.addon.core.model import fit
    img, _ = pixels.sanitize(read_exr(hdris["city"]))
    expected = fit.project_haar(img, terms=64, face_size=32)
    assert record["haar_index"] == expected.index.tolist()
    np.testing.assert_allclose(np.reshape(record["haar_rgb"], (-1, 3)), expected.rgb, **SAME_HAAR)


def test_auto_conversion(hdris, tmp_path):
    result = run_convert("--auto", "--tolerance", "0.02", "--out", str(tmp_path), hdris["sunset"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "sunset.json").read_text())
    assert record["parameters"]["auto"] is True and record["error_rel_rms"] <= 0.02
    assert record["bands"] == 3  # sunset: 1.41 % at 3 bands, 2 bands cannot reach 2 %


def test_blender_command_entry_gives_the_same_json(extension, hdris, tmp_path):
    # `blender --command basis_lighting convert ...` calls this registered function with the
    # arguments after the id; here it runs in-process, as Blender would call it.
    from tests.blender.scene import MODULE
    batch = __import__(MODULE + ".addon.blender.batch", fromlist=["command"])
    assert batch.command(["convert", "--out", str(tmp_path / "command"), hdris["sunset"]]) == 0
    assert batch.command(["nonsense"]) == 2
    assert batch.command(["convert", "--bands", "0", hdris["sunset"]]) == 2  # usage error: a code, no exit
    # Run inside a Blender where the extension is enabled, convert.py uses that copy.
    import convert
    assert convert._package() == (sys.modules[MODULE], False)
    assert run_convert("--out", str(tmp_path / "script"), hdris["sunset"], cwd=tmp_path).returncode == 0
    # Blender passes a script's own arguments after "--" (blender --background --python convert.py -- ...)
    assert run_convert("--", "--out", str(tmp_path / "blender"), hdris["sunset"], cwd=tmp_path).returncode == 0
    a, b, c = (json.loads((tmp_path / d / "sunset.json").read_text()) for d in ("command", "script", "blender"))
    for record in (a, b, c):
        record.pop("timings"), record.pop("project_time_s")
    assert a == b == c


def test_skip_existing_by_content_hash(hdris, tmp_path):
    import shutil
    src = tmp_path / "sky.exr"
    shutil.copy(hdris["night"], src)
    out = tmp_path / "out"
    assert run_convert("--out", str(out), str(src), cwd=tmp_path).returncode == 0
    first = (out / "sky.json").read_text()
    again = run_convert("--skip-existing", "--out", str(out), str(src), cwd=tmp_path)
    assert again.returncode == 0 and "up to date, skipped" in again.stdout
    assert (out / "sky.json").read_text() == first  # untouched
    changed = run_convert("--skip-existing", "--bands", "5", "--out", str(out), str(src), cwd=tmp_path)
    assert "skipped" not in changed.stdout and json.loads((out / "sky.json").read_text())["bands"] == 5
    shutil.copy(hdris["city"], src)  # same name, new content: converted again
    content = run_convert("--skip-existing", "--bands", "5", "--out", str(out), str(src), cwd=tmp_path)
    assert "skipped" not in content.stdout


def test_inputs_of_the_same_name_never_overwrite_each_other(hdris, tmp_path):
    import shutil
    for folder, name in (("a", "night"), ("b", "city"), ("c", "forest")):
        (tmp_path / folder).mkdir()
        shutil.copy(hdris[name], tmp_path / folder / "sky.exr")
    out = tmp_path / "out"
    # Outputs mirror the inputs' folders under --out, from their common folder.
    done = run_convert("--out", str(out), "a/sky.exr", "b/sky.exr", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    for folder, name in (("a", "night"), ("b", "city")):
        record = json.loads((out / folder / "sky.json").read_text())
        assert record["input"] == str(tmp_path / folder / "sky.exr")
        expected = projection.project_equirect(pixels.sanitize(read_exr(hdris[name]))[0], 3)
        np.testing.assert_allclose(np.reshape(record["sh"], (9, 3)), expected, **SAME_SH)
    # Two inputs that would still share a JSON: named before any work, nothing written.
    shutil.copy(hdris["sunset"], tmp_path / "a" / "sky.hdr")
    clash = run_convert("--out", str(tmp_path / "clash"), "a/sky.exr", "a/sky.hdr", cwd=tmp_path)
    assert clash.returncode == 2 and "a/sky.exr and a/sky.hdr would both write" in clash.stderr
    assert not (tmp_path / "clash").exists()
    # An earlier run's JSON for another file of the same name is kept unless --overwrite.
    before = (out / "a" / "sky.json").read_text()
    other = run_convert("--out", str(out / "a"), "c/sky.exr", cwd=tmp_path)
    assert other.returncode == 2 and f"holds the conversion of {tmp_path / 'a' / 'sky.exr'}" in other.stderr
    assert (out / "a" / "sky.json").read_text() == before
    forced = run_convert("--overwrite", "--out", str(out / "a"), "c/sky.exr", cwd=tmp_path)
    assert forced.returncode == 0, forced.stderr
    assert json.loads((out / "a" / "sky.json").read_text())["input"] == str(tmp_path / "c" / "sky.exr")


def test_a_folder_is_searched_in_order_without_loops_hidden_files_or_its_outputs(hdris, tmp_path):
    import shutil
    lib = tmp_path / "lib"
    for rel, name in (("b/sky.exr", "night"), ("a/z.hdr", "city"), ("a/deep/er/x.exr", "forest"),
                      (".hidden/h.exr", "city"), ("a/.h.exr", "city")):
        (lib / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(hdris[name], lib / rel)
    (lib / "a" / "notes.txt").write_text("not an image")
    (lib / "a" / "loop").symlink_to(lib)  # a symbolic link back up: walked once
    shutil.copy(hdris["sunset"], lib / "scene.blend")  # only taken with --blend (and then fails: not a .blend)
    out = lib / "out"
    first = run_convert("--export", "exr", "--out", str(out), str(lib), cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    order = [line.split(": ")[0].split("] ")[1] for line in first.stdout.splitlines() if line.startswith("[")]
    assert order == [str(lib / r) for r in ("a/deep/er/x.exr", "a/z.hdr", "b/sky.exr")]  # sorted by path
    assert sorted(str(p.relative_to(out)) for p in out.rglob("*.json")) == ["a/deep/er/x.json", "a/z.json",
                                                                            "b/sky.json", "index.json"]
    # Again: its own outputs (the .exr maps under lib/out) are not inputs.
    again = run_convert("--skip-existing", "--export", "exr", "--out", str(out), str(lib), cwd=tmp_path)
    assert "converted 3 of 3" in again.stdout and again.stdout.count("up to date, skipped") == 3
    with_blend = run_convert("--blend", "--skip-existing", "--export", "exr", "--out", str(out), str(lib),
                             cwd=tmp_path)
    assert "scene.blend" in with_blend.stderr and "converted 3 of 4" in with_blend.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    nothing = run_convert("--out", str(out), str(empty), cwd=tmp_path)
    assert nothing.returncode == 2 and f"no images in {empty}" in nothing.stderr


def test_a_run_killed_at_any_moment_leaves_a_valid_index_and_resumes(hdris, tmp_path):
    import random
    import shutil
    import signal
    import time
    lib, out = tmp_path / "lib", tmp_path / "out"
    names = sorted(hdris)
    for i in range(12):
        (lib / f"set{i % 3}").mkdir(parents=True, exist_ok=True)
        shutil.copy(hdris[names[i % len(names)]], lib / f"set{i % 3}" / f"hdri{i}.exr")
    (lib / "set0" / "broken.exr").write_bytes(b"\x76\x2f\x31\x01" + b"\0" * 50)  # an EXR header, then nothing
    command = [sys.executable, os.path.join(ROOT, "convert.py"), "--skip-existing", "--out", str(out), str(lib)]
    rng = random.Random(14)
    for delay in [rng.uniform(1.0, 4.0) for _ in range(4)]:
        proc = subprocess.Popen(command, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if not (out / "index.json").exists():
            continue  # killed before the run began
        index = json.loads((out / "index.json").read_text())  # always whole: it is replaced atomically
        assert len(index["inputs"]) == 13
        assert not (index["finished"] and any(e["status"] == "pending" for e in index["inputs"]))
        for entry in index["inputs"]:
            assert entry["status"] in {"pending", "converted", "skipped", "failed"}
            for made in entry.get("outputs", []):
                json.loads(open(made).read())  # what it lists is complete
    done = subprocess.run(command, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1 and "broken.exr: FAILED" in done.stderr  # the broken file, and only it
    index = json.loads((out / "index.json").read_text())
    assert index["finished"]
    by_path = {e["input"]: e for e in index["inputs"]}
    assert by_path[str(lib / "set0" / "broken.exr")]["status"] == "failed"
    assert by_path[str(lib / "set0" / "broken.exr")]["error"]  # the reason, as the console printed it
    good = [e for p, e in by_path.items() if not p.endswith("broken.exr")]
    assert {e["status"] for e in good} <= {"converted", "skipped"} and len(good) == 12
    # The killed runs' work was kept: what they finished is skipped now, and every file is right.
    assert done.stdout.count("up to date, skipped") == sum(e["status"] == "skipped" for e in good)
    for entry in good:
        record = json.loads(open(entry["outputs"][-1]).read())
        assert record["input"] == entry["input"] and record["input_sha256"] == entry["sha256"]


def test_jobs_give_the_same_json(hdris, tmp_path):
    names = ["city", "forest", "studio"]
    one = run_convert("--out", str(tmp_path / "one"), *(hdris[n] for n in names), cwd=tmp_path)
    two = run_convert("--jobs", "2", "--out", str(tmp_path / "two"), *(hdris[n] for n in names), cwd=tmp_path)
    assert one.returncode == two.returncode == 0, two.stderr
    assert "converted 3 of 3" in two.stdout and two.stdout.count("SH, 3 bands") == 3
    for n in names:
        a, b = (json.loads((tmp_path / d / f"{n}.json").read_text()) for d in ("one", "two"))
        for record in (a, b):
            record.pop("timings"), record.pop("project_time_s")
        # Workers run single-threaded BLAS, which sums rows in another order: equal to float32
        # rounding of the row sums (1e-6, as float32 against float64 in test_projection.py).
        np.testing.assert_allclose(a.pop("sh"), b.pop("sh"), **SAME_SH)
        assert a.pop("error_rel_rms") == pytest.approx(b.pop("error_rel_rms"), rel=1e-6)
        assert a.pop("error_max_rel") == pytest.approx(b.pop("error_max_rel"), rel=1e-6)
        assert a == b


def test_mixed_batch_converts_the_good_and_names_the_bad(hdris, tmp_path):
    forest = read_exr(hdris["forest"])
    data = open(hdris["forest"], "rb").read()
    (tmp_path / "empty.exr").write_bytes(b"")
    (tmp_path / "cut.exr").write_bytes(data[: len(data) // 3])
    (tmp_path / "notes.exr").write_text("these are not pixels\n" * 20)
    nan = forest.copy()
    nan[100:110, 200:220] = np.nan
    nan[300, 300] = np.inf
    good = {"nan": write_image(tmp_path / "nan.exr", nan),
            "one": write_image(tmp_path / "one.exr", [[[2.0, 1.0, 0.5]]]),
            "png": write_image(tmp_path / "png.png", np.full((64, 128, 3), 128, np.uint8), "uint8"),
            "forest": str(tmp_path / "forest.exr")}
    (tmp_path / "forest.exr").write_bytes(data)  # beside the others: outputs mirror the inputs' folders
    bad = {"empty": "the file is empty", "cut": "truncated or corrupt", "notes": "not a readable image"}
    inputs = [good["forest"], *(str(tmp_path / f"{n}.exr") for n in bad), good["nan"], good["one"], good["png"]]
    result = run_convert("--out", str(tmp_path / "out"), *inputs, cwd=tmp_path)
    assert result.returncode == 1
    assert "converted 4 of 7" in result.stdout
    for name, reason in bad.items():
        assert f"{name}.exr: FAILED: {reason}" in result.stderr
        assert not (tmp_path / "out" / f"{name}.json").exists()
    records = {n: json.loads((tmp_path / "out" / f"{n}.json").read_text()) for n in ("nan", "one", "png")}
    assert "201 pixels had NaN/Inf values; treated as black" in records["nan"]["notes"][0]
    # a 1x1 world is constant: all its light is in L00 = radiance * sqrt(4 pi)
    np.testing.assert_allclose(records["one"]["sh"][:3], np.array([2.0, 1.0, 0.5]) * np.sqrt(4 * np.pi),
                               rtol=FLOAT32_VALUE)
    assert np.abs(records["one"]["sh"][3:]).max() < 1e-7  # the row integrals' quadrature error
    assert records["png"]["encoding"] == "uint8 sRGB" and "highlights clip" in records["png"]["notes"][0]
    srgb = ((128 / 255 + 0.055) / 1.055) ** 2.4  # code 128 decoded from sRGB
    assert abs(records["png"]["sh"][0] / np.sqrt(4 * np.pi) - srgb) < 1e-5
    assert not list((tmp_path / "out").glob(".tmp-*"))  # every output complete or absent


def test_wrong_layout_override_is_named(hdris, tmp_path):
    result = run_convert("--layout", "vcross", "--out", str(tmp_path), hdris["night"], cwd=tmp_path)
    assert result.returncode == 1
    assert "night.exr: FAILED: layout vcross needs width:height 3:4 in whole cells, got 1024x512" in result.stderr


def test_cross_input_states_its_layout(hdris, tmp_path):
    from tests.samples import from_equirect
    cross = from_equirect(read_exr(hdris["forest"]), "HORIZONTAL_CROSS", 128)
    path = write_image(tmp_path / "forest-cross.exr", cross)
    assert run_convert("--out", str(tmp_path), path, cwd=tmp_path).returncode == 0
    record = json.loads((tmp_path / "forest-cross.json").read_text())
    assert record["layout"] == "HORIZONTAL_CROSS" and record["image_size"] == [512, 384]


def test_exports_and_exr_maps(hdris, tmp_path):
    import OpenImageIO as oiio

    from basis_lighting.addon.core.image import sphere
    from basis_lighting.addon.core.record import maps
    result = run_convert("--export", "all", "--map-height", "32", "--out", str(tmp_path), hdris["sunset"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "sunset.json").read_text())
    assert record["exports"] == ["exr", "filament", "gltf", "ktx", "pictures", "threejs"]
    for suffix in (".gltf", ".lightprobe.json", ".sh.txt", "_ibl.ktx"):
        assert (tmp_path / f"sunset{suffix}").stat().st_size > 100
    assert record["pictures"]["view"] == "AgX" and record["pictures"]["error_range"] > 0
    for name in ("radiance", "irradiance", "error"):  # the colours themselves: tests/core/test_viewable.py
        spec = oiio.ImageInput.open(str(tmp_path / f"sunset.{name}.png")).spec()
        assert (spec.width, spec.height, spec.nchannels) == (64, 32, 4)
    dirs, _ = sphere.equirect_grid(32, 64)
    truth = maps.truth(read_exr(hdris["sunset"]), "EQUIRECTANGULAR", 32)
    for name in ("radiance", "irradiance", "error"):
        inp = oiio.ImageInput.open(str(tmp_path / f"sunset.{name}.exr"))
        spec, pixels_ = inp.spec(), inp.read_image(oiio.FLOAT)
        header = json.loads(spec.getattribute("basis_lighting"))
        assert (spec.width, spec.height) == (64, 32) and header["map"] == name
        assert header["sh"] == record["sh"] and header["parameters"] == record["parameters"]
        if name == "irradiance":  # the stored model at each pixel's direction
            np.testing.assert_allclose(pixels_, maps.irradiance_at(record, dirs.reshape(-1, 3)).reshape(
                32, 64, 3), **FLOAT32_IMAGE)
        if name == "error":  # against brute force, which the 3-band model misses by 1.4 % RMS
            lum = truth @ [0.2126, 0.7152, 0.0722]
            assert 0.002 < np.sqrt(np.mean((pixels_ @ [0.2126, 0.7152, 0.0722]) ** 2 * lum ** 2)) / np.sqrt(
                np.mean(lum ** 2)) < 0.05


def test_out_of_range_options_are_named_before_any_work(hdris, tmp_path):
    # The limits are the operator's and the panel's (core.model.settings): one definition.
    for option, message in ((("--bands", "0"), "--bands must be between 1 and 64, got 0"),
                            (("--bands", "65"), "--bands must be between 1 and 64, got 65"),
                            (("--tolerance", "2"), "--tolerance must be between 0.0001 and 1, got 2"),
                            (("--face-size", "48"), "--face-size: invalid choice: 48")):
        result = run_convert(*option, "--out", str(tmp_path), hdris["night"], cwd=tmp_path)
        assert result.returncode == 2 and message in result.stderr, result.stderr
    result = run_convert("--export", "gltf,usd", "--out", str(tmp_path), hdris["night"], cwd=tmp_path)
    assert result.returncode == 2 and "unknown export usd" in result.stderr
    assert not list(tmp_path.glob("*.json"))


def test_pictures_with_another_view_and_exposure(hdris, tmp_path):
    import OpenImageIO as oiio
    result = run_convert("--pictures", "--view", "Standard", "--exposure", "-2", "--map-height", "16",
                         "--out", str(tmp_path), hdris["forest"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "forest.json").read_text())
    assert record["exports"] == ["pictures"] and record["pictures"]["view"] == "Standard"
    assert record["pictures"]["exposure"] == -2.0
    radiance = np.asarray(oiio.ImageInput.open(str(tmp_path / "forest.radiance.png")).read_image(oiio.UINT8))
    assert radiance.shape == (16, 32, 4) and 0 < radiance[..., :3].max() < 255  # two stops down: nothing clips
