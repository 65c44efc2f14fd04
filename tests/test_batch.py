"""convert.py as `make demo` runs it: a separate process with the bpy wheel."""
import json
import os
import subprocess
import sys

import numpy as np

from addon import pixels, projection
from conftest import ROOT, read_exr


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
                               rtol=1e-5, atol=1e-6)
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
    assert "empty.exr: FAILED" in result.stderr and "nope.hdr: FAILED: file not found" in result.stderr
    assert (tmp_path / "sunset.json").exists() and not (tmp_path / "empty.json").exists()


def test_haar_conversion(hdris, tmp_path):
    result = run_convert("--method", "HAAR", "--terms", "64", "--face-size", "32", "--out", str(tmp_path),
                         hdris["city"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "city.json").read_text())
    assert record["method"] == "HAAR" and record["face_size"] == 32 and len(record["haar_index"]) == 64
    assert record["parameters"] == {"method": "HAAR", "terms": 64, "face_size": 32, "rule": "IRRADIANCE"}
    from addon import pipeline
    img, _ = pixels.sanitize(read_exr(hdris["city"]))
    expected = pipeline.project_haar(img, terms=64, face_size=32)
    assert record["haar_index"] == expected.index.tolist()
    np.testing.assert_allclose(np.reshape(record["haar_rgb"], (-1, 3)), expected.rgb, rtol=1e-5, atol=1e-7)


def test_auto_conversion(hdris, tmp_path):
    result = run_convert("--auto", "--tolerance", "0.02", "--out", str(tmp_path), hdris["sunset"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    record = json.loads((tmp_path / "sunset.json").read_text())
    assert record["parameters"]["auto"] is True and record["error_rel_rms"] <= 0.02
    assert record["bands"] == 3  # sunset: 1.41 % at 3 bands, 2 bands cannot reach 2 %


def test_blender_command_entry_gives_the_same_json(extension, hdris, tmp_path):
    # `blender --command basis_lighting convert ...` calls this registered function with the
    # arguments after the id; here it runs in-process, as Blender would call it.
    from blender_scene import MODULE
    batch = __import__(MODULE + ".addon.batch", fromlist=["command"])
    assert batch.command(["convert", "--out", str(tmp_path / "command"), hdris["sunset"]]) == 0
    assert batch.command(["nonsense"]) == 2
    assert run_convert("--out", str(tmp_path / "script"), hdris["sunset"], cwd=tmp_path).returncode == 0
    a, b = (json.loads((tmp_path / d / "sunset.json").read_text()) for d in ("command", "script"))
    for record in (a, b):
        record.pop("timings"), record.pop("project_time_s")
    assert a == b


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
