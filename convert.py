"""Batch conversion from the command line, same options and results however it is started:

    python convert.py [options] INPUT...                         (the bpy wheel)
    blender --background --python convert.py -- [options] INPUT...
    blender --command basis_lighting convert [options] INPUT...  (the installed extension)
"""
import importlib.util
import os
import sys


def _package():
    """(the extension's package, whether this call registered it): the one this Blender already
    runs (installed and enabled), or this folder, loaded as a package and registered."""
    import bpy
    if hasattr(bpy.ops.basis_lighting, "project_world"):
        for name, module in list(sys.modules.items()):
            if (name == "basis_lighting" or name.endswith(".basis_lighting")) and hasattr(module, "register"):
                return module, False
    root = os.path.dirname(os.path.abspath(__file__))
    spec = importlib.util.spec_from_file_location("basis_lighting", os.path.join(root, "__init__.py"),
                                                  submodule_search_locations=[root])
    module = importlib.util.module_from_spec(spec)
    sys.modules["basis_lighting"] = module
    spec.loader.exec_module(module)
    module.register()
    return module, True


def run(argv):
    """Runs a batch; returns its exit code. What this registered is unregistered again: Blender
    4.2 and 4.5 crash or hang on exit while Python classes, handlers or commands are registered."""
    package, registered = _package()
    try:
        return importlib.import_module(package.__name__ + ".addon.blender.batch").main(argv)
    finally:
        if registered:
            package.unregister()


def _argv():
    return sys.argv[sys.argv.index("--") + 1 :] if "--" in sys.argv else sys.argv[1:]


if __name__ == "__main__":
    sys.exit(run(_argv()))
