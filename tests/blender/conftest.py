"""Blender tests run the built add-on zip inside real Blender.

Two channels share these tests:
- PyPI's bpy (Blender as a module): ``python3 -m pytest tests/blender``;
- a Blender binary (Debian's 3.4): ``blender -b --python tests/blender/in_blender.py -- tests/blender``,
  started by ``make test`` with isolated user folders.
The zip is installed the way a user installs it (extension on 4.2+, legacy
add-on before), into throw-away user folders, never from the source tree.
"""
import glob
import importlib
import os
import sys
import tempfile

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
USER_VARS = ("BLENDER_USER_CONFIG", "BLENDER_USER_SCRIPTS", "BLENDER_USER_EXTENSIONS", "BLENDER_USER_DATAFILES")

if "bpy" not in sys.modules:  # Blender as a module: isolate its user folders before it starts
    _user = tempfile.mkdtemp(prefix="facetensor-blender-user-")
    for _var in USER_VARS:
        os.environ[_var] = os.path.join(_user, _var.lower())
elif not os.environ.get("BLENDER_USER_SCRIPTS"):
    raise SystemExit("run the Blender binary through `make test`: its user folders must be isolated")

import bpy  # noqa: E402

sys.path.insert(0, os.path.join(ROOT, "scripts"))
from blender_addon_install import install  # noqa: E402

# The add-on under test is the installed zip: drop the source tree from the path.
_source = os.path.join(ROOT, "addon")
sys.path[:] = [p for p in sys.path if os.path.abspath(p or ".") != _source]
for _name in [m for m in sys.modules if m == "facetensor" or m.startswith("facetensor.")]:
    del sys.modules[_name]


def built_zip():
    found = sorted(glob.glob(os.path.join(ROOT, "dist", "facetensor-*-linux-x64.zip")))
    if not found:
        pytest.fail("no dist/facetensor-*-linux-x64.zip: run `make build` first")
    return found[-1]


@pytest.fixture(scope="session")
def addon_name():
    return install(built_zip())


@pytest.fixture(scope="session")
def ft(addon_name):
    """Namespace of the installed add-on's modules."""
    class Modules:
        pass

    m = Modules()
    m.name = addon_name
    m.package = importlib.import_module(addon_name)
    for short, sub in [("mesh", "io.mesh"), ("two_class", "model.two_class"),
                       ("controls", "blender.controls"), ("objects", "blender.objects")]:
        setattr(m, short, importlib.import_module(f"{addon_name}.{sub}"))
    user_dirs = [os.environ.get(v, "") for v in USER_VARS]
    assert any(d and m.package.__file__.startswith(d) for d in user_dirs), m.package.__file__
    return m


@pytest.fixture(scope="session")
def lab(ft):
    """The lab's modules (lab/facetensor_lab: simulators, evaluation), which the zip does not
    ship: lab/ goes on the path here, and the lab's ``facetensor`` is the installed add-on."""
    lab_dir = os.path.join(ROOT, "lab")
    if lab_dir not in sys.path:
        sys.path.insert(0, lab_dir)
    from facetensor_lab.installed_addon import use_installed_addon
    use_installed_addon(ft.name)

    class Lab:
        simulate = importlib.import_module("facetensor_lab.simulate")
        scan_simulator = importlib.import_module("facetensor_lab.scan_simulator")
    assert Lab.simulate.FaceSet is importlib.import_module(f"{ft.name}.data.face_set").FaceSet
    return Lab


@pytest.fixture
def empty_scene(ft):
    bpy.ops.wm.read_homefile(use_empty=True)
    yield bpy.context.scene

# ict_path comes from tests/conftest.py.
