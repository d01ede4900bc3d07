"""The README's headless path, as written: its install line and its script, each in a
fresh child process of the Blender under test (Blender 3.4's binary, or PyPI's bpy),
with throw-away user folders; and the add-on preference for the ICT data."""
import os
import re
import shlex
import subprocess
import sys

import bpy
import numpy as np
import pytest

from .conftest import ROOT, USER_VARS, built_zip
from .helpers import addon_module, asm_model, tensor_model
from .test_controls import fixture_head

README = os.path.join(ROOT, "README.md")


def readme_block(marker: str) -> str:
    """The fenced block after ``<!-- marker -->`` in README.md."""
    with open(README, encoding="utf-8") as f:
        text = f.read()
    found = re.search(rf"<!-- {marker} -->\s*```\w*\n(.*?)```", text, re.S)
    assert found, f"README.md has no block marked {marker}"
    return found.group(1)


def in_this_blender(line: str) -> list:
    """A README command line for the Blender under test: ``blender`` is this binary, ``python3``
    this interpreter; the zip is the one built."""
    args = shlex.split(line)
    args[0] = bpy.app.binary_path if args[0] == "blender" else sys.executable
    return [a.replace("dist/facetensor-0.1.0-linux-x64.zip", built_zip()) for a in args]


def child_env(user):
    env = dict(os.environ)
    for var in USER_VARS:
        env[var] = os.path.join(user, var.lower())
    env.pop("PYTHONPATH", None)
    return env


def run(cmd, cwd, env):
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, f"{cmd} exited with {done.returncode}:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


def test_the_readme_install_line_and_script_work_as_written(ft, tmp_path):
    module_mode = bpy.app.binary_path == "" or not os.path.basename(bpy.app.binary_path).startswith("blender")
    (line,) = [l for l in readme_block("install-snippet").splitlines()
               if l.startswith("python3 -c" if module_mode else "blender -b")]
    env = child_env(str(tmp_path / "user"))  # a fresh user: nothing installed yet
    run(in_this_blender(line), ROOT, env)

    obj = fixture_head()  # a head and models on its topology, named as the script names them
    base = ft.objects.base_coordinates(obj).copy()
    work = tmp_path / "work"
    work.mkdir()
    mesh = addon_module(ft, "blender.registration").scan_mesh(obj)
    ft.mesh.write_mesh(str(work / "face.obj"), mesh.with_vertices(base))
    tensor_model(addon_module(ft, "model.tensor"), base, np.random.default_rng(50)).save(str(work / "tensor.npz"))
    asm_model(addon_module(ft, "model.asm"), base, np.random.default_rng(51),
              scales=(1.0, 0.8, 0.6, 0.5, 0.4, 0.3)).save(str(work / "asm.npz"))
    script = work / "script.py"
    script.write_text(readme_block("headless-snippet"), encoding="utf-8")
    if module_mode:
        cmd = [sys.executable, str(script)]
    else:
        cmd = [bpy.app.binary_path, "-b", "--factory-startup", "--python-exit-code", "1", "--python", str(script)]
    run(cmd, str(work), env)

    bpy.ops.wm.open_mainfile(filepath=str(work / "face.blend"), load_ui=False)
    head = bpy.data.objects["face"]
    groups = ft.controls.controls_by_group(head)
    assert len(groups["expression"]) == 6 and groups["transition"] == ["facetensor_surprise_to_sadness"]
    assert len(groups["asm_mode"]) == 5
    bpy.context.scene.frame_set(25)
    assert head["facetensor_happiness"] == pytest.approx(1.0)
    assert head.data.shape_keys.animation_data.action is not None  # baked for export

    broken = work / "broken.py"  # a failing script fails the process, as the README says
    broken.write_text("import bpy\nbpy.ops.facetensor.import_face(filepath='missing.obj')\n", encoding="utf-8")
    cmd[-1] = str(broken)
    assert subprocess.run(cmd, cwd=str(work), env=env, capture_output=True, timeout=300).returncode != 0


def test_the_ict_folder_comes_from_the_preferences_when_the_variable_is_unset(ft, ict_path, monkeypatch):
    prefs = addon_module(ft, "blender.preferences")
    ict = addon_module(ft, "data.ict")
    settings = prefs.preferences()
    assert settings is not None and settings.bl_rna.properties["ict_path"].subtype == "DIR_PATH"
    monkeypatch.delenv("FACETENSOR_ICT", raising=False)
    try:
        settings.ict_path = ""
        with pytest.raises(FileNotFoundError, match="ICT Data"):
            ict.find_ict()
        settings.ict_path = ict_path
        assert os.path.samefile(ict.find_ict()[0], ict_path)
        settings.ict_path = os.path.join(ict_path, "nowhere")
        with pytest.raises(FileNotFoundError, match="add-on preference 'ICT Data'"):
            ict.find_ict()
        monkeypatch.setenv("FACETENSOR_ICT", ict_path)  # the variable wins
        assert os.path.samefile(ict.find_ict()[0], ict_path)
    finally:
        settings.ict_path = ""
    assert ict.fallback_path is None
