"""Run the lab on an installed add-on, inside Blender.

The lab imports the add-on as ``facetensor``. Blender 4.2+ installs it as an extension,
``bl_ext.<repository>.facetensor``; ``use_installed_addon(name)`` makes ``facetensor`` and its
submodules resolve to that package's own modules (the same module objects, so the same
classes and the same loaded native module), not to a second copy.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys

ALIAS = "facetensor"


class _AliasFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    def __init__(self, target: str):
        self.target = target

    def find_spec(self, name, path=None, target=None):
        if name == ALIAS or name.startswith(ALIAS + "."):
            return importlib.util.spec_from_loader(name, self)
        return None

    def create_module(self, spec):
        module = importlib.import_module(self.target + spec.name[len(ALIAS):])
        self._spec = module.__spec__  # the import system sets __spec__ to the alias's: put it back
        return module

    def exec_module(self, module):
        module.__spec__ = self._spec


def use_installed_addon(name: str) -> None:
    """Make ``import facetensor...`` give the installed add-on package ``name``'s modules."""
    if name == ALIAS:
        return  # installed under its own name (a legacy add-on): nothing to do
    importlib.import_module(name)
    loaded = sys.modules.get(ALIAS)
    if loaded is not None and loaded is not sys.modules[name]:
        raise RuntimeError(f"another facetensor ({getattr(loaded, '__file__', loaded)}) is already "
                           f"imported; the lab would mix it with {name}")
    if not any(isinstance(f, _AliasFinder) and f.target == name for f in sys.meta_path):
        sys.meta_path.insert(0, _AliasFinder(name))
