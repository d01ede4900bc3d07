"""``python -m facetensor reconstruct``: photo + landmarks -> ``<out>/<name>.obj`` + ``.mtl`` (the
fitted face on the ICT topology, with its UVs and texture), ``<name>.png`` (the albedo),
``<name>_alpha.png`` (the bake's confidence) and ``<name>.json`` (the fit report, with the
``texture`` and ``lighting`` fields). The work is ``pipeline.reconstruct_photo``'s."""
from __future__ import annotations

import argparse
import os
import time
from dataclasses import dataclass, field

from ..errors import InputError
from ..io.landmarks import LANDMARK_SET_CHOICES
from . import texture as _texture
from .fit import PhotoFit, PhotoFitOptions, PhotoModel
from .pipeline import reconstruct_photo, texture_layout_of


def reconstruct_parser() -> argparse.ArgumentParser:
    """The ``reconstruct`` command's arguments, with the photo fit's defaults."""
    d = PhotoFitOptions()
    ap = argparse.ArgumentParser(prog="python -m facetensor reconstruct",
                                 description="A textured face on the ICT topology from one photo and its 68 iBUG "
                                             "landmarks.")
    ap.add_argument("--image", required=True, help="the photo (JPEG, PNG or PPM)")
    ap.add_argument("--landmarks", default=None,
                    help="its iBUG landmarks: .pts, .ljson, .json or CSV (NaN/null for a missing one); "
                         "omit with --detect")
    ap.add_argument("--landmark-set", choices=LANDMARK_SET_CHOICES, default="auto",
                    help="the file's points: ibug68 (all 68), ibug51 (the 68 without the 17 jaw points) or auto "
                         "(by their count; the default)")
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
    ap.add_argument("--texture-size", type=int, default=_texture.DEFAULT_SIZE, help="texture side in pixels")
    ap.add_argument("--no-lighting", action="store_true", help="keep the photo's lighting in the texture")
    return ap


@dataclass
class Outputs:
    """What a reconstruction wrote: the fit, the files by kind, the time and the lighting fit's R^2."""
    fit: PhotoFit
    files: dict[str, str] = field(default_factory=dict)   # kind -> path written
    seconds: float = 0.0
    lighting_r2: float | None = None

    def summary(self) -> str:
        r = self.fit.reprojection["all"]
        light = f", lighting R^2 {self.lighting_r2:.3f}" if self.lighting_r2 is not None else ""
        lines = [f"fitted {self.fit.source}: reprojection {r['rms_px']:.2f} px rms ({r['rms_iod'] * 100:.1f}% of the "
                 f"inter-ocular distance), yaw {self.fit.angles['yaw']:.0f} deg, "
                 f"fit {self.fit.timings['fit'] * 1e3:.1f} ms"
                 f"{light}; {self.seconds:.1f} s in all; wrote {', '.join(self.files.values())}"]
        lines += [f"  warning: {w}" for w in self.fit.warnings]
        return "\n".join(lines)


def write_reconstruction(args: argparse.Namespace, model: PhotoModel | None = None) -> Outputs:
    """Fit and texture the photo of ``args`` and write the face and the report; nothing is written
    on failure."""
    from ..data.ict import load_ict

    t0 = time.perf_counter()
    if not args.detect and not args.landmarks:
        raise InputError("give --landmarks FILE or --detect")
    options = PhotoFitOptions(identity_regularisation=args.identity_regularisation,
                              expression_regularisation=args.expression_regularisation,
                              contour=not args.fixed_contour, perspective=args.perspective or args.focal is not None,
                              focal=args.focal)
    model = model or PhotoModel(load_ict(args.ict))
    fit, texture = reconstruct_photo(args.image, None if args.detect else args.landmarks, options, model=model,
                                     texture_size=args.texture_size, lighting=not args.no_lighting,
                                     landmark_set=args.landmark_set)
    name = args.name or os.path.splitext(os.path.basename(args.image))[0]
    files = _texture.write_textured_face(args.out, name, fit.vertices, model.ict.neutral, texture_layout_of(model),
                                         texture)
    out = Outputs(fit, files={"mesh": files["obj"], "material": files["mtl"], "texture": files["texture"],
                              "alpha": files["alpha"]})
    out.files["report"] = os.path.join(args.out, f"{name}.json")
    report = dict(fit.report(), image=os.fspath(args.image), image_size=list(texture.image_size),
                  texture={**texture.report(), "files": files},
                  lighting=texture.lighting.report() if texture.lighting is not None else None)
    out.lighting_r2 = report["lighting"]["r2"] if report["lighting"] else None
    _texture.write_report(out.files["report"], report)
    out.seconds = time.perf_counter() - t0
    return out
