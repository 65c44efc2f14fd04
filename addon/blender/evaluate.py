"""Evaluates any world node tree into a lat-long radiance image, by letting Cycles render the world
alone through an equirectangular panorama camera.

The camera's pixels are box-filtered, so each pixel is the mean radiance over its own area, which
is what the projection integrates. Small bright sources (a Sky Texture's half-degree sun) would
still alias on the pixel grid, so the pixels that carry a large share of the energy, and those of
every Sky Texture's sun disc, are rendered again, REFINE times finer per axis and with more
samples, through a render border, and averaged back by solid angle.
Camera rays are what the render sees, but what lights a scene are the other rays: a copy of the
world, with every Light Path "Is Camera Ray" output set to 0, is the one rendered.
"""
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time

import bpy
import numpy as np

from ..core import progress as pg
from ..core.image import image_io, sphere
from ..core.image.pixels import LUMINANCE

__all__ = ["WIDTH", "SAMPLES", "radiance", "Render"]

WORKER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "evaluate_worker.py")

WIDTH = 512  # lat-long columns (rows: half); the irradiance of a sky converges long before this
SAMPLES = 4  # per pixel, stratified: the box-filtered mean of a smooth sky
REFINE = 32  # sub-pixels per axis where the energy is concentrated
REFINE_SAMPLES = 16  # per sub-pixel: a half-degree sun disc then gets ~25,000 samples at 512 x 256
MAX_WIDTH = 65536  # Blender's largest render resolution
HOT_SHARE = 1e-4  # a pixel with this share of all the energy is refined (~13x the mean at 512 x 256)
REFINE_PIXELS = 1 << 18  # the most sub-pixels one refinement renders (4M samples, about 1.5 s)


def _still_copy(world):
    """A copy of the world holding the values it has now, without its keyframes and drivers (the
    scene that renders it is at another frame, or in another process, where they would give
    others) and without custom properties (a copy with the stored model would look stale to the
    render's own Auto Update flush, and be projected in turn)."""
    copy = world.copy()
    for key in list(copy.keys()):
        del copy[key]
    for data in (copy, copy.node_tree):
        if data is not None:
            data.animation_data_clear()
    return copy


def _masked_copy(world):
    """A still copy of the world in which camera rays see what every other ray sees."""
    copy = _still_copy(world)
    tree = copy.node_tree
    for node in [n for n in tree.nodes if n.type == "LIGHT_PATH"]:
        for link in list(node.outputs["Is Camera Ray"].links):
            zero = tree.nodes.new("ShaderNodeValue")
            zero.outputs[0].default_value = 0.0
            tree.links.new(zero.outputs[0], link.to_socket)
    copy.cycles.sampling_method = "NONE"  # no importance map: only camera rays are traced
    return copy


def _stage(world):
    """A scene of nothing but the world and a panorama camera, set to write exact linear pixels."""
    scene = bpy.data.scenes.new("Basis Lighting evaluation")
    scene.world = world
    camera = bpy.data.objects.new(scene.name, bpy.data.cameras.new(scene.name))
    camera.data.type, camera.data.panorama_type = "PANO", "EQUIRECTANGULAR"
    camera.rotation_euler = (math.pi / 2, 0.0, -math.pi / 2)  # image centre at -X, as an Environment Texture
    scene.collection.objects.link(camera)
    scene.camera = camera
    r, c = scene.render, scene.cycles
    r.engine, r.resolution_percentage, r.film_transparent = "CYCLES", 100, False
    c.device, c.samples, c.use_denoising, c.use_adaptive_sampling = "CPU", SAMPLES, False, False
    c.pixel_filter_type, c.filter_width = "BOX", 1.0
    view = scene.view_settings
    view.view_transform, view.look, view.exposure, view.gamma = "Standard", "None", 0.0, 1.0
    r.image_settings.file_format, r.image_settings.color_depth = "OPEN_EXR", "32"
    return scene, camera


def _render(scene, path, width, height, rows=None, cols=None):
    """Renders the scene's width x height panorama, or only its rows x cols window (top row first)."""
    r = scene.render
    r.resolution_x, r.resolution_y = width, height
    r.use_border = r.use_crop_to_border = rows is not None
    if rows is not None:
        r.border_min_x, r.border_max_x = cols[0] / width, cols[1] / width
        r.border_min_y, r.border_max_y = 1.0 - rows[1] / height, 1.0 - rows[0] / height
    r.filepath = path
    bpy.ops.render.render(write_still=True, scene=scene.name)
    return image_io.read(path).rgb


def _sun_directions(tree):
    """Where the tree's Sky Textures put their sun discs: a disc far smaller than a pixel may
    be missed by every sample of the first render, yet carry most of the light."""
    skies = [n for n in tree.nodes if n.type == "TEX_SKY" and not any(s.is_linked for s in n.inputs)]
    return [(math.cos(n.sun_elevation) * math.sin(n.sun_rotation), math.cos(n.sun_elevation) * math.cos(n.sun_rotation),
             math.sin(n.sun_elevation)) for n in skies if n.sun_disc and n.sky_type not in {"PREETHAM", "HOSEK_WILKIE"}]


def _hot_window(rgb, suns):
    """Rows and columns (start, stop) around the pixels holding HOT_SHARE of the energy and the
    suns' pixels, or None."""
    _, band = sphere.equirect_rows(rgb.shape[0])
    energy = (rgb @ LUMINANCE) * band[:, None]
    hot = energy > HOT_SHARE * max(energy.sum(), 1e-30)
    if suns:
        hot[sphere.equirect_pixel(np.array(suns), *rgb.shape[:2])] = True
    if not hot.any():
        return None
    rows, cols = np.flatnonzero(hot.any(1)), np.flatnonzero(hot.any(0))
    return ((max(rows[0] - 1, 0), min(rows[-1] + 2, rgb.shape[0])),
            (max(cols[0] - 1, 0), min(cols[-1] + 2, rgb.shape[1])))


def _refine(scene, folder, rgb, window):
    """Replaces the window's pixels with the solid-angle mean of a finer render of it."""
    (r0, r1), (c0, c1) = window
    f = REFINE
    while f > 1 and ((r1 - r0) * (c1 - c0) * f * f > REFINE_PIXELS or rgb.shape[1] * f > MAX_WIDTH):
        f //= 2
    if f == 1:
        return
    height, width = rgb.shape[:2]
    scene.cycles.samples = REFINE_SAMPLES
    fine = _render(scene, os.path.join(folder, "refine.exr"), width * f, height * f, (r0 * f, r1 * f), (c0 * f, c1 * f))
    weight = sphere.equirect_rows(height * f)[1][r0 * f:r1 * f, None, None]
    blocks = lambda a: a.reshape(r1 - r0, f, c1 - c0, f, -1).sum((1, 3))  # noqa: E731
    rgb[r0:r1, c0:c1] = blocks(fine * weight) / blocks(np.broadcast_to(weight, fine.shape[:2] + (1,)))


def radiance(world, width=WIDTH):
    """The world's radiance as a (width/2, width, 3) float32 lat-long, top row first, and the
    seconds the renders took."""
    t0 = time.perf_counter()
    copy = _masked_copy(world)
    scene, camera = _stage(copy)
    try:
        with tempfile.TemporaryDirectory(prefix="basis_lighting_") as folder:
            rgb = _render(scene, os.path.join(folder, "world.exr"), width, width // 2)
            window = _hot_window(rgb, _sun_directions(copy.node_tree))
            if window is not None:
                _refine(scene, folder, rgb, window)
    finally:
        data = camera.data
        bpy.data.objects.remove(camera)
        bpy.data.cameras.remove(data)
        bpy.data.scenes.remove(scene)
        bpy.data.worlds.remove(copy)
    return rgb, time.perf_counter() - t0


class Render:
    """radiance() of a world in a Blender process of its own, for a background job: made on
    Blender's thread (it saves the world and what it uses to a temporary .blend), then wait()
    may run on any thread, after `before()` if given. Unsaved pixel edits of its images do not
    travel; animated values travel as they are at the current frame."""

    def __init__(self, world, before=None):
        self.world, self.before = world.name, before
        self.folder = tempfile.mkdtemp(prefix="basis_lighting_")
        self.blend = os.path.join(self.folder, "world.blend")
        still = _still_copy(world)
        try:
            bpy.data.libraries.write(self.blend, {still}, path_remap="ABSOLUTE", fake_user=True)
            worker = [WORKER, self.blend, still.name, os.path.join(self.folder, "world.npy")]
        finally:
            bpy.data.worlds.remove(still)
        blender = bpy.app.binary_path  # empty for the bpy module, whose Python imports bpy itself
        self.command = ([blender, "--background", "--factory-startup", "--python"] + worker[:1] + ["--"] + worker[1:]
                        if blender else [sys.executable] + worker)

    def wait(self, progress=None):
        """The rendered lat-long and the seconds it took; progress can cancel it (the process dies)."""
        t0, log = time.perf_counter(), os.path.join(self.folder, "log")
        try:
            if self.before is not None:  # checks that would block Blender's thread (image decodes)
                self.before()
            with open(log, "wb") as out, subprocess.Popen(self.command, stdout=out, stderr=out) as proc:
                try:
                    while proc.poll() is None:
                        pg.report(progress, 0.0)
                        time.sleep(0.05)
                except pg.Cancelled:
                    proc.kill()
                    raise
            if proc.returncode != 0:
                with open(log, errors="replace") as f:
                    tail = [line.strip() for line in f if line.strip()][-3:]
                raise RuntimeError(f"Cycles could not render World '{self.world}': " + " / ".join(tail))
            return np.load(os.path.join(self.folder, "world.npy")), time.perf_counter() - t0
        finally:
            shutil.rmtree(self.folder, ignore_errors=True)
