"""Map mediapipe's 468 face-mesh points to ICT template vertices, once: writes
addon/facetensor/data/mediapipe_ict.json (indices only).

    PYTHONPATH=addon python3 scripts/map_mediapipe_to_ict.py [--ict FOLDER] [--size 768] [--out FILE]

Needs mediapipe (requirements-photo.txt). The ICT mean neutral head (the whole head, eyes and mouth
interior included, so that it looks like a face; framed on its face area) is rendered as registration renders a scan
(``facetensor.registration.dense_landmarks``: shaded, no texture) front on and turned by YAWS degrees;
mediapipe's points are found on each render and lifted to 3D through the depth buffer; each lifted
point's nearest face-area vertex (0..FACE_AREA-1) is its template vertex. A point that no view lifts,
or whose nearest face-area vertex is further than MAX_DISTANCE_CM (it is on the eyeball, or beyond the
face area), is left out of the map.
"""
from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [os.path.join(ROOT, "addon")]

from facetensor.data.ict import FACE_AREA, load_ict  # noqa: E402
from facetensor.registration import dense_landmarks as dl  # noqa: E402

YAWS = (0.0, -20.0, 20.0)
MAX_DISTANCE_CM = 0.35


def build_map(model, size: int):
    V = np.asarray(model.neutral.vertices, np.float64)
    T = model.neutral.triangles()
    dense = dl.dense_landmarks(V, T, yaws=YAWS, size=size, frame=np.arange(FACE_AREA), cm_per_unit=1.0)  # ICT: cm
    face = V[:FACE_AREA]
    ids, vertices, distances = [], [], []
    for i in np.flatnonzero(np.isfinite(dense.points).all(1)):
        d = np.linalg.norm(face - dense.points[i], axis=1)
        j = int(np.argmin(d))
        if d[j] <= MAX_DISTANCE_CM:
            ids.append(int(i))
            vertices.append(j)
            distances.append(float(d[j]))
    return dense, np.array(ids), np.array(vertices), np.array(distances)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ict", default=None, help="the ICT-FaceKit folder (default: $FACETENSOR_ICT)")
    ap.add_argument("--size", type=int, default=768, help="render side in pixels")
    ap.add_argument("--out", default=str(dl.MAP_FILE))
    args = ap.parse_args(argv)
    import mediapipe
    model = load_ict(args.ict)
    dense, ids, vertices, distances = build_map(model, args.size)
    derivation = (
        f"mediapipe face-mesh point -> ICT Face Model template vertex. Made by scripts/map_mediapipe_to_ict.py "
        f"(mediapipe {mediapipe.__version__}, FaceMesh static_image_mode, 468 points) on the ICT Face Model "
        f"Light's generic_neutral_mesh (MIT, USC ICT) rendered {args.size} px, shaded, untextured, at yaws "
        f"{', '.join(f'{y:g}' for y in YAWS)} degrees; points per view {dense.found}; each lifted point's "
        f"nearest face-area vertex (< {FACE_AREA}); {len(ids)} of {dl.N_POINTS} points mapped, those further "
        f"than {MAX_DISTANCE_CM} cm from a face-area vertex or not lifted left out; nearest-vertex distance "
        f"{10 * distances.mean():.2f} mm mean, {10 * distances.max():.2f} mm max. Indices only: no model data.")
    payload = {"derivation": derivation, "mediapipe": ids.tolist(), "ict_vertex": vertices.tolist()}
    tmp = args.out + ".tmp"
    with open(tmp, "w") as fh:
        json.dump(payload, fh, indent=None, separators=(",", ":"))
        fh.write("\n")
    os.replace(tmp, args.out)
    print(derivation)
    return 0


if __name__ == "__main__":
    sys.exit(main())
