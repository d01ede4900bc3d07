"""Register a whole data set from a headless Blender:

    blender -b --factory-startup --python scripts/register_dataset_blender.py -- \
        --data FOLDER --out OUT.npz [--blend OUT.blend] [--workers N] [--scheduler tcp://host:8786] [--units mm]

Installs the built add-on (dist/facetensor-*.zip), registers every scan of FOLDER (BU-3DFE
names or a manifest: docs/dataset.md) on local processes or a Dask cluster, writes the
registered set OUT.npz (for `python -m facetensor train-*`), and with --blend saves a .blend
with one object per registered face (residual attributes, report property).
"""
import argparse
import importlib
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
from blender_addon_install import install_built  # noqa: E402


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="register_dataset_blender.py")
    ap.add_argument("--data", required=True)
    ap.add_argument("--out", required=True, help="the registered set (.npz)")
    ap.add_argument("--blend", default=None, help="also save a .blend with the registered faces")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--scheduler", default=None)
    ap.add_argument("--units", choices=["mm", "cm", "m"], default=None)
    args = ap.parse_args(argv)
    ft = install_built()
    registration = importlib.import_module(ft + ".blender.registration")
    bpy.ops.wm.read_homefile(use_empty=True)
    objects = registration.register_dataset_objects(os.path.abspath(args.data), os.path.abspath(args.out),
                                                    args.workers, args.scheduler, args.units)
    print(f"register_dataset_blender: {len(objects)} registered faces; set written to {args.out}")
    if args.blend:
        bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.blend))
        print(f"register_dataset_blender: saved {args.blend}")


try:
    main()
except SystemExit:
    raise
except Exception as e:  # a clear message and a failing exit code for scripts
    print(f"register_dataset_blender: error: {e}", file=sys.stderr)
    sys.exit(1)
