"""The boundary between the core and Blender holds by test: every core module imports with bpy
blocked, and each names its public API."""
import ast
import os
import subprocess
import sys

from tests.data import ROOT

CORE = os.path.join(ROOT, "addon", "core")


def core_modules():
    for folder, _, names in os.walk(CORE):
        for name in sorted(names):
            if name.endswith(".py"):
                rel = os.path.relpath(os.path.join(folder, name), ROOT)[:-3].replace(os.sep, ".")
                yield os.path.join(folder, name), "basis_lighting." + rel.removesuffix(".__init__")


def test_every_core_module_imports_without_bpy():
    # A fresh interpreter where `import bpy` (and so the Blender layer) raises ImportError.
    names = [name for _, name in core_modules()]
    script = ("import sys; sys.modules['bpy'] = sys.modules['bmesh'] = None; "
              "from tests.data import extension_package; extension_package(); "
              f"import importlib; [importlib.import_module(n) for n in {names!r}]; "
              "assert not any(m.startswith('basis_lighting.addon.blender') for m in sys.modules)")
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert len(names) > 20  # the walk found the core


def imported(path, name):
    """Absolute names of every module a file imports, at any depth (lazy imports included)."""
    package = name if path.endswith("__init__.py") else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(open(path).read())):
        if isinstance(node, ast.Import):
            yield from (a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = package.rsplit(".", node.level - 1)[0] if node.level else ""
            yield ".".join(p for p in (base, node.module) if p)


def test_core_never_imports_the_blender_layer():
    # Statically too: an import inside a function would escape the runtime check above.
    for path, name in core_modules():
        for module in imported(path, name):
            assert module.split(".")[0] not in ("bpy", "bmesh"), (path, module)
            if module.startswith("basis_lighting"):
                assert module.startswith("basis_lighting.addon.core"), (path, module)


def test_core_modules_name_their_public_api():
    import importlib
    for path, name in core_modules():
        module = importlib.import_module(name)
        if path.endswith("__init__.py") or path.endswith("worker.py"):  # packages and a script
            continue
        assert module.__all__ and all(hasattr(module, n) for n in module.__all__), name
