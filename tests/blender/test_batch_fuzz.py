"""The batch against broken files: seeded byte flips and truncations of EXR, HDR, PNG and TIFF
files, in their headers and beyond, and an input that takes too long."""
import json
import math
import os
import subprocess
import sys

import numpy as np

from tests.data import ROOT, write_image

SEED = 2026
PER_FORMAT = 56  # x 4 formats = 224 files
HEADER = 64  # bytes: within the header of each of these small files (EXR's is ~340, HDR's ~65)
BOUND = 10.0  # --timeout, seconds per file: one takes ~0.05 s, so only a hang reaches it
FORMATS = {".exr": "half", ".hdr": "float", ".png": "uint8", ".tif": "uint16"}
# How the batch names what is wrong with a file: image_io (the decoder's own words follow in
# brackets), or a flip that leaves a readable image of a shape no layout has.
REASONS = ("not a readable image (", "truncated or corrupt (", "the file is empty", "no R, G, B",
           "cannot tell the layout of a ")


def convert(*args, cwd):
    return subprocess.run([sys.executable, os.path.join(ROOT, "convert.py"), *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def originals(folder):
    """One small sky per format: a gradient with a bright spot (HDR values where the format has them)."""
    v = np.linspace(0.0, 1.0, 24, dtype=np.float32)[:, None, None] * np.array([0.3, 0.5, 1.0], np.float32)
    sky = np.broadcast_to(v, (24, 48, 3)).copy()
    sky[5:7, 30:32] = 40.0
    scale = {"uint8": 255, "uint16": 65535}
    for ext, fmt in FORMATS.items():
        pixels = (np.clip(sky, 0, 1) * scale[fmt]).astype(np.dtype(fmt)) if fmt in scale else sky
        yield ext, write_image(folder / f"original{ext}", pixels, fmt)


def mutate(data, rng, kind):
    """Flips a few bytes, or cuts the file short, inside the header or beyond it."""
    b = np.frombuffer(data, np.uint8).copy()
    lo, hi = (0, HEADER) if kind.endswith("header") else (HEADER, len(b))
    if kind.startswith("flip"):
        where = rng.integers(lo, hi, size=rng.integers(1, 9))
        b[where] ^= rng.integers(1, 256, size=len(where), dtype=np.uint8)
        return b.tobytes()
    return b[: rng.integers(lo, hi)].tobytes()


def fuzzed(tmp_path):
    rng = np.random.default_rng(SEED)
    kinds = ("flip header", "flip beyond", "cut header", "cut beyond")
    made = []
    for ext, path in originals(tmp_path):
        with open(path, "rb") as f:
            data = f.read()
        os.remove(path)
        folder = tmp_path / "library" / ext[1:]
        folder.mkdir(parents=True)
        for i in range(PER_FORMAT):
            out = folder / f"{i:03d}-{kinds[i % 4].replace(' ', '-')}{ext}"
            out.write_bytes(mutate(data, rng, kinds[i % 4]))
            made.append(str(out))
    return made


def finite_json(path):
    """The file's JSON, which must parse and hold no NaN or Infinity."""
    def refuse(token):
        raise ValueError(f"{path} holds {token}")
    with open(path) as f:
        return json.load(f, parse_constant=refuse)


def test_broken_files_fail_by_name_and_the_record_agrees(tmp_path):
    made = fuzzed(tmp_path)
    run = convert("--jobs", "2", "--timeout", str(BOUND), "--out", "out", "library", cwd=tmp_path)
    index = finite_json(tmp_path / "out" / "index.json")
    entries = {e["input"]: e for e in index["inputs"]}
    assert index["finished"] and sorted(entries) == sorted(made)  # every file, none twice
    failed = {p for p, e in entries.items() if e["status"] == "failed"}
    assert {e["status"] for e in entries.values()} <= {"converted", "failed"}
    for path, entry in entries.items():
        if entry["status"] == "failed":
            error = entry["error"]
            assert "\n" not in error and "Traceback" not in error and "worker process" not in error
            assert "--timeout" not in error  # no file came near the time bound: nothing hangs
            assert error.startswith(REASONS), error
        else:  # what converted is a whole, finite record of that very file
            (output,) = entry["outputs"]
            record = finite_json(tmp_path / output)
            assert record["input"] == path and all(math.isfinite(c) for c in record["sh"])
    # The exit code, the summary and the per-file lines say the same as the record.
    assert 0 < len(failed) < len(made) and run.returncode == 1, run.stderr[-2000:]
    assert run.stdout.splitlines()[-1].startswith(f"converted {len(made) - len(failed)} of {len(made)}; failed: ")
    named = {line.split(": FAILED: ")[0].split("] ", 1)[1] for line in run.stderr.splitlines() if ": FAILED: " in line}
    assert {os.path.abspath(tmp_path / p) for p in named} == failed


def test_an_input_over_the_timeout_fails_and_the_rest_go_on(tmp_path):
    # An 8k image takes seconds to decode and project; a tiny one ~0.05 s: 1 s parts them safely.
    slow = write_image(tmp_path / "slow.exr", np.ones((4096, 8192, 3), np.float16), "half")
    quick = write_image(tmp_path / "quick.exr", np.ones((8, 16, 3), np.float32))
    run = convert("--timeout", "1", "--out", "out", slow, quick, cwd=tmp_path)
    assert run.returncode == 1
    assert f"{slow}: FAILED: took longer than --timeout 1 s" in run.stderr
    entries = {e["input"]: e for e in finite_json(tmp_path / "out" / "index.json")["inputs"]}
    assert entries[slow]["status"] == "failed" and entries[quick]["status"] == "converted"
    assert finite_json(tmp_path / "out" / "quick.json")["sh"][0] > 0
