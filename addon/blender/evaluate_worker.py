"""Renders one world of a .blend into a lat-long radiance image (a .npy file) in a Blender process
of its own, so that the artist's Blender stays responsive while Cycles renders (evaluate.Render
starts it and waits for it).

    python evaluate_worker.py BLEND WORLD OUT.npy                                  (a bpy wheel)
    blender --background --factory-startup --python evaluate_worker.py -- BLEND WORLD OUT.npy
"""
import importlib
import importlib.machinery
import importlib.util
import os
import sys

import bpy
import numpy as np


def _evaluate():
    """This extension's evaluate module, imported from its folder without running its __init__."""
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    spec = importlib.machinery.ModuleSpec("basis_lighting_worker", None, is_package=True)
    spec.submodule_search_locations = [root]
    sys.modules[spec.name] = importlib.util.module_from_spec(spec)
    return importlib.import_module(spec.name + ".addon.blender.evaluate")


def main(blend, world, out):
    bpy.ops.wm.open_mainfile(filepath=blend, load_ui=False)
    rgb, _ = _evaluate().radiance(bpy.data.worlds[world])
    with open(out + ".part", "wb") as f:
        np.save(f, rgb)
    os.replace(out + ".part", out)  # whole, or not there


if __name__ == "__main__":
    main(*sys.argv[-3:])
