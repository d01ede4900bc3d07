"""The add-on registers, unregisters, and ships what both install paths need."""
import os
import subprocess
import sys
import zipfile

import bpy
import pytest

from .conftest import built_zip


def test_operators_and_panel_registered(ft):
    assert hasattr(bpy.ops.facetensor, "add_expression_control")
    assert hasattr(bpy.ops.facetensor, "import_face")
    assert hasattr(bpy.types, "FACETENSOR_PT_controls")


def test_unregister_and_register_again(ft):
    ft.package.unregister()
    assert not hasattr(bpy.types, "FACETENSOR_PT_controls")
    assert "add_expression_control" not in dir(bpy.ops.facetensor)
    ft.package.register()
    assert hasattr(bpy.types, "FACETENSOR_PT_controls")
    assert "add_expression_control" in dir(bpy.ops.facetensor)


def test_zip_is_both_a_legacy_addon_and_an_extension():
    with zipfile.ZipFile(built_zip()) as z:
        names = set(z.namelist())
        init = z.read("facetensor/__init__.py").decode()
        manifest = z.read("facetensor/blender_manifest.toml").decode()
    assert "bl_info" in init
    assert 'platforms = ["linux-x64"]' in manifest
    assert any(n.startswith("facetensor/_native") and n.endswith(".so") for n in names)
    assert "facetensor/libOpenMeshCore.so.9.0" in names


def test_the_zip_has_a_module_for_each_blender_python():
    """CPython 3.11 (Blender 3.4-5.0) and 3.13 (5.1, 5.2) side by side, this Blender's among them, and
    a manifest whose version range admits this Blender (extensions: 4.2 and later)."""
    import re
    import sysconfig
    with zipfile.ZipFile(built_zip()) as z:
        names = set(z.namelist())
        manifest = z.read("facetensor/blender_manifest.toml").decode()
    modules = {n for n in names if re.fullmatch(r"facetensor/_native\.cpython-3\d+-x86_64-linux-gnu\.so", n)}
    assert {m.split(".")[1] for m in modules} >= {"cpython-311-x86_64-linux-gnu", "cpython-313-x86_64-linux-gnu"}
    assert f"facetensor/_native{sysconfig.get_config_var('EXT_SUFFIX')}" in names
    low, high = (tuple(int(x) for x in re.search(rf'^blender_version_{k}\s*=\s*"([\d.]+)"', manifest, re.M)
                       .group(1).split(".")) for k in ("min", "max"))
    if bpy.app.version >= (4, 2, 0):
        assert low <= bpy.app.version < high, (low, bpy.app.version, high)


@pytest.mark.skipif(bpy.app.version < (4, 2, 0), reason="extensions arrived in Blender 4.2")
def test_extension_validates():
    # `blender --command extension validate` is this script; Blender as a module ships it too.
    cli = os.path.join(os.path.dirname(bpy.utils.system_resource("SCRIPTS")), "scripts", "addons_core",
                       "bl_pkg", "cli", "blender_ext.py")
    if not os.path.exists(cli):
        cli = os.path.join(bpy.utils.system_resource("SCRIPTS"), "addons_core", "bl_pkg", "cli", "blender_ext.py")
    python = sys.executable if "python" in os.path.basename(sys.executable) else "python3"
    out = subprocess.run([python, cli, "validate", built_zip()], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "Success" in out.stdout
