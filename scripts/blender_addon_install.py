"""Install and enable the built add-on zip in the running Blender, as a user would.

Shared by the Blender tests and the demo: an extension on Blender 4.2+, a
legacy add-on before. Returns the package's import name.
"""
import glob
import os

import bpy

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def install(zip_path: str) -> str:
    if bpy.app.version >= (4, 2, 0):
        result = bpy.ops.extensions.package_install_files(
            filepath=zip_path, repo="user_default", enable_on_install=True)
        name = "bl_ext.user_default.facetensor"
    else:
        result = bpy.ops.preferences.addon_install(filepath=zip_path, overwrite=True)
        if result == {"FINISHED"}:
            result = bpy.ops.preferences.addon_enable(module="facetensor")
        name = "facetensor"
    if result != {"FINISHED"}:
        raise RuntimeError(f"installing {zip_path} failed: {result}")
    return name


def install_built() -> str:
    """Install the newest dist/facetensor-*.zip (from `make build`); its import name."""
    zips = sorted(glob.glob(os.path.join(ROOT, "dist", "facetensor-*.zip")))
    if not zips:
        raise SystemExit("no dist/facetensor-*.zip: run `make build`")
    return install(zips[-1])
