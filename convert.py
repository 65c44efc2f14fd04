"""Batch conversion from the command line, same options and results however it is started:

    python convert.py [options] INPUT...                         (the bpy wheel)
    blender --background --python convert.py -- [options] INPUT...
    blender --command basis_lighting convert [options] INPUT...  (the installed extension)
"""
import importlib.util
import os
import sys


def _package():
    """This folder is the extension: load it as a package and register it with this Blender."""
    import bpy
    if hasattr(bpy.ops.basis_lighting, "project_world") and "basis_lighting" in sys.modules:
        return sys.modules["basis_lighting"]
    root = os.path.dirname(os.path.abspath(__file__))
    spec = importlib.util.spec_from_file_location("basis_lighting", os.path.join(root, "__init__.py"),
                                                  submodule_search_locations=[root])
    module = importlib.util.module_from_spec(spec)
    sys.modules["basis_lighting"] = module
    spec.loader.exec_module(module)
    module.register()
    return module


def _argv():
    return sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]


if __name__ == "__main__":
    from importlib import import_module
    _package()
    sys.exit(import_module("basis_lighting.addon.batch").main(_argv()))
