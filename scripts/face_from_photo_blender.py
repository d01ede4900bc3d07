"""Face from Photo in headless Blender:

    blender -b --factory-startup --python-exit-code 1 --python scripts/face_from_photo_blender.py -- \
        --image photo.jpg --landmarks photo.pts [--model smile.npz] --out out/photo.blend

Installs the built add-on (dist/facetensor-*.zip), runs the *Face from Photo* operator
(facetensor.face_from_photo: the fit and the texture of ``reconstruct.reconstruct_photo``, a mesh
with the albedo in its material, a camera matched to the photo with the photo as its background,
and the model file's controls) and saves the .blend. The ICT data: $FACETENSOR_ICT.
"""
import argparse
import os
import sys

import bpy

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from blender_addon_install import install_built  # noqa: E402


def main():
    argv = sys.argv[sys.argv.index("--") + 1:] if "--" in sys.argv else []
    ap = argparse.ArgumentParser(prog="face_from_photo_blender.py")
    ap.add_argument("--image", required=True, help="the photo (JPEG, PNG or PPM)")
    ap.add_argument("--landmarks", default="", help="its 68 iBUG landmarks (.pts, .ljson, CSV, JSON); empty: detect")
    ap.add_argument("--model", default="", help="a model file whose controls to add")
    ap.add_argument("--texture-size", type=int, default=1024)
    ap.add_argument("--out", required=True, help="the .blend to write")
    args = ap.parse_args(argv)
    install_built()
    bpy.ops.wm.read_homefile(use_empty=True)
    landmarks = os.path.abspath(args.landmarks) if args.landmarks else ""
    result = bpy.ops.facetensor.face_from_photo(filepath=os.path.abspath(args.image),
                                                landmarks_path=landmarks,
                                                model_path=os.path.abspath(args.model) if args.model else "",
                                                texture_size=args.texture_size)
    if result != {"FINISHED"}:
        raise SystemExit(f"face_from_photo: {result}")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    bpy.ops.wm.save_as_mainfile(filepath=os.path.abspath(args.out))
    print(f"face_from_photo: wrote {args.out}", flush=True)


main()
