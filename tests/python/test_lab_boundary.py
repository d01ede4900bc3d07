"""The lab (lab/facetensor_lab) stays outside the shipped add-on: nothing in addon/ imports it,
every add-on module imports without it, and the zip does not hold it."""
import os
import subprocess
import sys
import zipfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
ADDON = os.path.join(ROOT, "addon")
PACKAGE = os.path.join(ADDON, "facetensor")


def addon_modules():
    """Every module of addon/facetensor but blender/ (it needs bpy)."""
    names = []
    for folder, dirs, files in os.walk(PACKAGE):
        dirs[:] = sorted(d for d in dirs if d not in ("__pycache__", "blender"))
        for f in sorted(files):
            if f.endswith(".py") and f != "__main__.py":
                rel = os.path.relpath(os.path.join(folder, f), ADDON)[:-3].split(os.sep)
                names.append(".".join(rel[:-1] if rel[-1] == "__init__" else rel))
    return names


def test_every_addon_module_imports_with_the_lab_off_the_path(tmp_path):
    modules = addon_modules()
    assert "facetensor.cli" in modules and "facetensor.data.face_set" in modules and len(modules) > 20
    code = ("import importlib, sys\n"
            "try:\n    import facetensor_lab\nexcept ImportError:\n    pass\n"
            "else:\n    raise SystemExit('facetensor_lab is on the path: ' + facetensor_lab.__file__)\n"
            f"for name in {modules!r}:\n    importlib.import_module(name)\n"
            "lab = [m for m in sys.modules if m.startswith('facetensor_lab')]\n"
            "assert not lab, lab\n"
            f"print('imported', {len(modules)})\n")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = ADDON
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert f"imported {len(modules)}" in out.stdout


def test_no_addon_file_names_the_lab():
    hits = []
    for folder, dirs, files in os.walk(PACKAGE):
        dirs[:] = [d for d in dirs if d != "__pycache__"]
        for f in files:
            if f.endswith((".py", ".toml")):
                path = os.path.join(folder, f)
                with open(path, encoding="utf-8") as fh:
                    if "facetensor_lab" in fh.read():
                        hits.append(os.path.relpath(path, ROOT))
    assert not hits, f"the add-on names the lab: {hits}"


def test_the_zip_holds_no_lab(tmp_path):
    sys.path.insert(0, ROOT)
    try:
        import build_addon
    finally:
        sys.path.remove(ROOT)
    path = tmp_path / "facetensor.zip"
    build_addon.pack(str(path))
    with zipfile.ZipFile(path) as z:
        names = z.namelist()
    assert "facetensor/__init__.py" in names and "facetensor/data/face_set.py" in names
    assert "facetensor/units.py" in names
    shipped = {part for n in names for part in n.split("/")}
    assert not shipped & set(build_addon.LAB_NAMES), sorted(shipped & set(build_addon.LAB_NAMES))
