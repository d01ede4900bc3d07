"""``python -m facetensor reconstruct``: photo + landmarks -> ``<out>/<name>.obj`` (the fitted face
on the ICT topology, with its UVs) and ``<out>/<name>.json`` (the fit report). The texture step
adds ``<name>.png`` / ``<name>.mtl`` to the same folder (``Outputs.files``)."""
from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass, field
from typing import Dict, Optional

from ..errors import InputError
from .fit import PhotoFit, PhotoFitOptions, PhotoModel, fit_photo
from .photo_header import read_photo_header


def reconstruct_parser() -> argparse.ArgumentParser:
    d = PhotoFitOptions()
    ap = argparse.ArgumentParser(prog="python -m facetensor reconstruct",
                                 description="A face on the ICT topology from one photo and its 68 iBUG landmarks.")
    ap.add_argument("--image", required=True, help="the photo (JPEG, PNG or PPM)")
    ap.add_argument("--landmarks", default=None,
                    help="its 68 iBUG landmarks: .pts, .ljson, .json or CSV (NaN/null for a missing one); "
                         "omit with --detect")
    ap.add_argument("--detect", action="store_true", help="find the landmarks with mediapipe (optional package)")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--name", default=None, help="file names in --out (default: the image's name)")
    ap.add_argument("--ict", default=None, help="the ICT Face Model folder (default: $FACETENSOR_ICT)")
    ap.add_argument("--perspective", action="store_true",
                    help="a pinhole camera (focal length: --focal, else EXIF, else a 50 mm equivalent)")
    ap.add_argument("--focal", type=float, default=None, help="focal length in pixels (implies --perspective)")
    ap.add_argument("--identity-regularisation", type=float, default=d.identity_regularisation)
    ap.add_argument("--expression-regularisation", type=float, default=d.expression_regularisation)
    ap.add_argument("--fixed-contour", action="store_true", help="keep the jaw outline on fixed vertices")
    return ap


@dataclass
class Outputs:
    fit: PhotoFit
    files: Dict[str, str] = field(default_factory=dict)   # kind -> path written
    seconds: float = 0.0

    def summary(self) -> str:
        r = self.fit.reprojection["all"]
        lines = [f"fitted {self.fit.source}: reprojection {r['rms_px']:.2f} px rms ({r['rms_iod'] * 100:.1f}% of the "
                 f"inter-ocular distance), yaw {self.fit.angles['yaw']:.0f} deg, fit {self.fit.timings['fit'] * 1e3:.1f} ms; "
                 f"{self.seconds:.1f} s in all; wrote {', '.join(self.files.values())}"]
        lines += [f"  warning: {w}" for w in self.fit.warnings]
        return "\n".join(lines)


def write_reconstruction(args: argparse.Namespace, model: Optional[PhotoModel] = None) -> Outputs:
    """Fit the photo of ``args`` and write the face and the report; nothing is written on failure."""
    from ..data.ict import load_ict
    from ..io.landmarks import read_image_landmarks
    from ..io.mesh import write_mesh

    t0 = time.perf_counter()
    header = read_photo_header(args.image)
    if args.detect:
        from .detect import detect_landmarks
        try:
            landmarks, source = detect_landmarks(args.image), f"{args.image} (mediapipe)"
        except ImportError as e:  # the command line prints InputErrors as one line
            raise InputError(str(e)) from None
    elif args.landmarks:
        landmarks, source = read_image_landmarks(args.landmarks), args.landmarks
    else:
        raise InputError("give --landmarks FILE or --detect")
    options = PhotoFitOptions(identity_regularisation=args.identity_regularisation,
                              expression_regularisation=args.expression_regularisation,
                              contour=not args.fixed_contour, perspective=args.perspective or args.focal is not None,
                              focal=args.focal)
    model = model or PhotoModel(load_ict(args.ict))
    fit = fit_photo((header.width, header.height), landmarks, model, options, source=source,
                    focal_35mm=header.focal_35mm)
    name = args.name or os.path.splitext(os.path.basename(args.image))[0]
    os.makedirs(args.out, exist_ok=True)
    out = Outputs(fit)
    out.files["mesh"] = os.path.join(args.out, f"{name}.obj")
    write_mesh(out.files["mesh"], model.ict.neutral.with_vertices(fit.vertices, source=out.files["mesh"]))
    out.files["report"] = os.path.join(args.out, f"{name}.json")
    report = dict(fit.report(), image=os.fspath(args.image), image_size=[header.width, header.height])
    tmp = out.files["report"] + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=1)
    os.replace(tmp, out.files["report"])
    out.seconds = time.perf_counter() - t0
    return out
