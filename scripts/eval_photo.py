"""make eval-photo: the photo fit measured (docs/photo.md), written under out/photo/.

(a) synthetic photos with known answers (lab/facetensor_lab/photo.py): ICT faces of random identity
    and expression, yaw up to +-45 deg, 0-2 px landmark noise; 3D error over the face area after a
    similarity alignment, against the mean face's; the regularisation chosen on a separate tuning set;
(b) james: the real scan's 68 landmarks seen by a frontal camera; scan-to-face distance;
(c) the real photos: reprojection error per photo;
(d) eos-py 1.5.0 on the same landmarks (fixed correspondences), when installed.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path[:0] = [os.path.join(ROOT, "addon"), os.path.join(ROOT, "lab"), ROOT]

from facetensor import _native  # noqa: E402
from facetensor.data.ict import FACE_AREA, load_ict  # noqa: E402
from facetensor.io.landmarks import read_image_landmarks, read_scan_landmarks  # noqa: E402
from facetensor.io.mesh import read_mesh  # noqa: E402
from facetensor.reconstruct import PhotoFitOptions, PhotoModel, fit_photo, read_photo_header  # noqa: E402
from facetensor_lab.photo import FRONTAL, face_error_mm, synthetic_photo  # noqa: E402
from tests.data_paths import ict_folder, shared_data  # noqa: E402

PHOTOS = (("einstein", "einstein.jpg", "einstein.pts"), ("breakingbad", "breakingbad.jpg", "breakingbad.pts"),
          ("takeo", "takeo.ppm", "takeo.pts"), ("lenna", "lenna.png", "lenna.ljson"))
IDENTITY_GRID = (0.03, 0.1, 0.3, 1.0, 3.0)
EXPRESSION_GRID = (2.0, 8.0, 32.0, 128.0)


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--faces", type=int, default=24, help="synthetic test photos")
    ap.add_argument("--tuning", type=int, default=16, help="synthetic photos the regularisation is chosen on")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-eos", action="store_true")
    ap.add_argument("--out", default="out/photo")
    return ap.parse_args(argv)


def random_expression(model, rng):
    """Neutral one time in three; else 1-3 shapes at 0.2-0.8."""
    e = np.zeros(model.ict.n_expression)
    if rng.random() < 1 / 3:
        return e
    for j in rng.choice(model.ict.n_expression, rng.integers(1, 4), replace=False):
        e[j] = rng.uniform(0.2, 0.8)
    return e


def photo_set(model, n, seed):
    rng = np.random.default_rng(seed)
    return [synthetic_photo(model, rng, yaw=rng.uniform(-45, 45), pitch=rng.uniform(-10, 10), roll=rng.uniform(-5, 5),
                            noise_px=rng.uniform(0, 2), expression=random_expression(model, rng)) for _ in range(n)]


def rms(a, b):
    keep = np.isfinite(a).all(1) & np.isfinite(b).all(1)
    return float(np.sqrt(np.mean(np.sum((a[keep] - b[keep]) ** 2, 1))))


def measure(model, photos, options, eos_model=None):
    rows = []
    for p in photos:
        fit = fit_photo(p.image_size, p.points, model, options)
        row = {"yaw": float(np.degrees(np.arcsin(-(FRONTAL @ np.asarray(p.camera.R))[2, 0]))),
               "mean_mm": face_error_mm(model.mean, p.vertices), "ours_mm": face_error_mm(fit.vertices, p.vertices),
               "ours_px": fit.reprojection["all"]["rms_px"], "ours_ms": fit.timings["fit"] * 1e3,
               "ours_expression_max": float(fit.expression.max())}
        if eos_model is not None:
            from facetensor_lab.eos_peer import eos_fit
            t0 = time.perf_counter()
            V, proj, _, e = eos_fit(eos_model, p.points, model.landmarks68, p.image_size)
            row.update(eos_ms=(time.perf_counter() - t0) * 1e3, eos_px=rms(proj, p.points),
                       eos_mm=face_error_mm(V, p.vertices), eos_expression_max=float(np.max(e)))
        rows.append(row)
    return rows


def tune(model, photos):
    grid = []
    for li in IDENTITY_GRID:
        for le in EXPRESSION_GRID:
            o = PhotoFitOptions(identity_regularisation=li, expression_regularisation=le)
            rows = measure(model, photos, o)
            grid.append({"identity": li, "expression": le, "mm": float(np.mean([r["ours_mm"] for r in rows])),
                         "px": float(np.mean([r["ours_px"] for r in rows]))})
    return grid


def james(model, eos_model):
    """The james scan's landmarks seen frontally: the fitted face's distance to the scan, and the mean's."""
    folder = shared_data() / "scans" / "james"
    scan = read_mesh(folder / "james.obj", triangulate=True)
    lms = read_scan_landmarks(folder / "james.ljson", scan.vertices) / 10.0  # mm -> cm, the model's units
    V = scan.vertices / 10.0
    # The scan turned into the model's frame (rigidly, its size kept), then seen from the front.
    to_model = _native.register.procrustes(lms, model.mean[model.landmarks68], False).transform
    lms_m, V_m = to_model.apply(lms), to_model.apply(V)
    s, size = 20.0, (800, 800)
    cam = _native.reconstruct.Camera(FRONTAL, s, np.array([400.0, 400.0]) - s * (FRONTAL[:2] @ lms_m.mean(0)))
    points = cam.project(lms_m)
    faces = {"mean": model.mean, "ours": fit_photo(size, points, model).vertices}
    if eos_model is not None:
        from facetensor_lab.eos_peer import eos_fit
        faces["eos"] = eos_fit(eos_model, points, model.landmarks68, size)[0]
        lam = {}
        for l in (30.0, 300.0, 3000.0):
            lam[l] = eos_fit(eos_model, points, model.landmarks68, size, lambda_identity=l)[0]
    tris = model.ict.neutral.crop_prefix(FACE_AREA).triangles()
    normals = _native.register.vertex_normals(np.ascontiguousarray(V_m), scan.triangles())
    out = {}

    def distance(face):
        F = np.ascontiguousarray(face[:FACE_AREA], np.float64)
        init = _native.register.procrustes(np.ascontiguousarray(face[model.landmarks68]), lms_m, True).transform
        icp = _native.register.rigid_icp(F, np.ascontiguousarray(V_m), normals, None, init)
        surface = _native.register.Surface(np.ascontiguousarray(icp.transform.apply(F)), tris)
        cp = surface.closest_points(np.ascontiguousarray(V_m))
        keep = ~np.asarray(surface.boundary)[np.asarray(cp.nearest_vertices)]
        d = np.asarray(cp.distances)[keep] * 10.0
        return {"mean_mm": float(d.mean()), "median_mm": float(np.median(d)), "n_scan_points": int(keep.sum())}

    for name, face in faces.items():
        out[name] = distance(face)
    if eos_model is not None:
        out["eos_lambda"] = {str(l): distance(f) for l, f in lam.items()}
    return out


def real_photos(model, eos_model):
    rows = {}
    folder = shared_data() / "photos"
    for name, image, landmarks in PHOTOS:
        h = read_photo_header(folder / image)
        pts = read_image_landmarks(folder / landmarks)
        row = {}
        for label, opts in (("ours", PhotoFitOptions()), ("ours_fixed_contour", PhotoFitOptions(contour=False)),
                            ("ours_perspective", PhotoFitOptions(perspective=True))):
            fit = fit_photo((h.width, h.height), pts, model, opts, source=str(folder / landmarks))
            row[label] = {"px": fit.reprojection["all"]["rms_px"], "iod": fit.reprojection["all"]["rms_iod"],
                          "jaw_px": fit.reprojection["jaw"]["rms_px"], "ms": fit.timings["fit"] * 1e3,
                          "yaw": fit.angles["yaw"], "expression_max": float(fit.expression.max())}
        if eos_model is not None:
            from facetensor_lab.eos_peer import eos_fit
            t0 = time.perf_counter()
            _, proj, _, e = eos_fit(eos_model, pts, model.landmarks68, (h.width, h.height))
            row["eos"] = {"px": rms(proj, pts), "ms": (time.perf_counter() - t0) * 1e3, "expression_max": float(np.max(e))}
        rows[name] = row
    return rows


def main(argv=None):
    args = parse(argv)
    os.makedirs(args.out, exist_ok=True)
    model = PhotoModel(load_ict(ict_folder()))
    eos_model = None
    if not args.no_eos:
        try:
            from facetensor_lab.eos_peer import eos_model as make_eos
            eos_model = make_eos(model.ict, FACE_AREA)
        except ImportError:
            print("eos-py is not installed (pip install eos-py==1.5.0): the peer columns are left out")
    results = {"tuning": tune(model, photo_set(model, args.tuning, args.seed + 1000))}
    best = min(results["tuning"], key=lambda g: g["mm"])
    results["chosen"] = best
    test = photo_set(model, args.faces, args.seed)
    results["synthetic"] = measure(model, test, PhotoFitOptions(), eos_model)
    results["synthetic_fixed_contour"] = measure(model, test, PhotoFitOptions(contour=False))
    results["james"] = james(model, eos_model)
    results["photos"] = real_photos(model, eos_model)
    with open(os.path.join(args.out, "results.json"), "w") as fh:
        json.dump(results, fh, indent=1)
    write_markdown(results, os.path.join(args.out, "results.md"))
    print(open(os.path.join(args.out, "results.md")).read())
    return 0


def write_markdown(r, path):
    L = ["# Photo fit (make eval-photo)", ""]
    L += ["## Regularisation (tuning set: mean 3D error, mm / reprojection, px)", "",
          "| identity \\ expression | " + " | ".join(map(str, EXPRESSION_GRID)) + " |",
          "|---|" + "---|" * len(EXPRESSION_GRID)]
    for li in IDENTITY_GRID:
        cells = [g for g in r["tuning"] if g["identity"] == li]
        L.append(f"| {li} | " + " | ".join(f"{g['mm']:.2f} / {g['px']:.2f}" for g in cells) + " |")
    L += ["", f"Lowest 3D error: identity {r['chosen']['identity']}, expression {r['chosen']['expression']}.", ""]
    syn, fixed = r["synthetic"], r["synthetic_fixed_contour"]
    def m(rows, k):
        return np.mean([x[k] for x in rows]) if rows and k in rows[0] else float("nan")
    L += ["## Synthetic photos (test set)", "",
          "| method | 3D error mm (mean) | reprojection px | fit ms (median) | max expression weight |", "|---|---|---|---|---|",
          f"| mean face | {m(syn, 'mean_mm'):.2f} | | | |",
          f"| ours | {m(syn, 'ours_mm'):.2f} | {m(syn, 'ours_px'):.2f} | {np.median([x['ours_ms'] for x in syn]):.1f} | {max(x['ours_expression_max'] for x in syn):.2f} |",
          f"| ours, fixed jaw vertices | {m(fixed, 'ours_mm'):.2f} | {m(fixed, 'ours_px'):.2f} | {np.median([x['ours_ms'] for x in fixed]):.1f} | |"]
    if "eos_mm" in syn[0]:
        L.append(f"| eos 1.5.0 (λ = 30) | {m(syn, 'eos_mm'):.2f} | {m(syn, 'eos_px'):.2f} | {np.median([x['eos_ms'] for x in syn]):.1f} | {max(x['eos_expression_max'] for x in syn):.2f} |")
    L += ["", "## james (frontal projection of the scan's 68 landmarks): scan-to-face distance", "",
          "| face | mean mm | median mm |", "|---|---|---|"]
    for k, v in r["james"].items():
        if k == "eos_lambda":
            for lam, d in v.items():
                L.append(f"| eos λ = {lam} | {d['mean_mm']:.2f} | {d['median_mm']:.2f} |")
        else:
            L.append(f"| {k} | {v['mean_mm']:.2f} | {v['median_mm']:.2f} |")
    L += ["", "## Real photos: reprojection RMS px (fraction of the inter-ocular distance), fit ms", "",
          "| photo | ours | ours, fixed jaw | ours, perspective | eos 1.5.0 |", "|---|---|---|---|---|"]
    for name, row in r["photos"].items():
        cells = [f"{row[k]['px']:.2f} ({row[k]['iod'] * 100:.1f}%), {row[k]['ms']:.1f} ms" for k in ("ours", "ours_fixed_contour", "ours_perspective")]
        cells.append(f"{row['eos']['px']:.2f}, {row['eos']['ms']:.0f} ms" if "eos" in row else "")
        L.append(f"| {name} | " + " | ".join(cells) + " |")
    with open(path, "w") as fh:
        fh.write("\n".join(L) + "\n")


if __name__ == "__main__":
    sys.exit(main())
