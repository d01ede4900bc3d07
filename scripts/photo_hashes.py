"""sha256 (first 16 hex digits) of the photo fit's and the bake's output arrays, and of the textured
OBJ/MTL files and the OBJ as read back, on the real photos in $FACETENSOR_SHARED/photos (issue 18:
the refactor's bit-identical check; run before and after, then diff).

    PYTHONPATH=addon FACETENSOR_ICT=/work/shared/data/ict-facekit python3 scripts/photo_hashes.py
"""
import hashlib
import os
import tempfile

import numpy as np

from facetensor import _native
from facetensor.io.mesh import read_mesh
from facetensor.reconstruct import fit as _fit
from facetensor.reconstruct import pipeline, texture

_rc = _native.reconstruct
D = os.path.join(os.environ.get("FACETENSOR_SHARED", "/work/shared/data"), "photos")
def h(a):
    a = np.ascontiguousarray(np.asarray(a))
    return hashlib.sha256(a.tobytes() + str(a.dtype).encode() + str(a.shape).encode()).hexdigest()[:16]

out = tempfile.mkdtemp()
for name, ext in (("einstein", "jpg"), ("breakingbad", "jpg"), ("takeo", "ppm")):
    for persp in (False, True):
        opts = _fit.PhotoFitOptions(perspective=persp)
        f, t = pipeline.reconstruct_photo(f"{D}/{name}.{ext}", f"{D}/{name}.pts", opts, texture_size=256)
        cam = f.camera
        t_cam = np.asarray(cam.t) if persp else np.asarray(cam.t)[:2]  # pixels: x, y only
        rows = {"identity": f.identity, "expression": f.expression, "vertices": f.vertices, "projected": f.projected,
                "landmark_vertices": f.landmark_vertices, "R": np.asarray(cam.R), "t": t_cam,
                "albedo": t.albedo, "colour": t.colour, "alpha": t.alpha,
                "lighting": t.lighting.coefficients if t.lighting is not None else np.zeros(1)}
        if t.lighting is not None:  # the rest of the SH fit's result
            L = t.lighting
            rows["lighting_fit"] = np.r_[L.albedo, L.r2, L.r2_channel, L.r2_all, L.n_samples, L.n_used, L.direction,
                                         L.directional_ratio].astype(np.float64)
        for k, v in rows.items():
            print(f"{name} persp={int(persp)} {k:18s} {h(v)}")
        if not persp:
            mesh, layout = texture.ict_mesh_and_layout(len(f.vertices))
            files = texture.write_textured_face(out, name, f.vertices, mesh, layout, t)
            for k in ("obj", "mtl"):
                print(f"{name} file {k:18s} {hashlib.sha256(open(files[k], 'rb').read()).hexdigest()[:16]}")
            back = read_mesh(files["obj"])
            # corners as (vertex, u, v): what the OBJ says, whatever its vt numbering
            corners = np.c_[back.face_indices, back.uvs]
            keep = os.environ.get("PHOTO_HASHES_KEEP")
            if keep:
                np.savez(os.path.join(keep, f"{name}_obj.npz"), vertices=back.vertices, corners=corners,
                         face_offsets=back.face_offsets)
            for k, v in (("vertices", back.vertices), ("corners", corners), ("face_offsets", back.face_offsets)):
                print(f"{name} read {k:18s} {h(v)}")

# The depth render and the lift of image points back onto it (registration's dense-landmark cue).
mesh, _ = texture.ict_mesh_and_layout(26719)
R = np.diag([1.0, -1.0, -1.0])
cam = _rc.Camera(R, 14.0, [256.0, 256.0 - 14.0 * 2])
render = _rc.render_depth(mesh.vertices, mesh.triangles(), cam)
grid = np.stack(np.meshgrid(np.arange(8, 512, 23.5), np.arange(8, 512, 23.5)), -1).reshape(-1, 2)
lifted = _rc.lift_points(render, mesh.vertices, mesh.triangles(), cam, grid)
for k, v in (("depth", render.depth), ("triangle", render.triangle), ("image", render.image), ("lifted", lifted)):
    print(f"render {k:18s} {h(v)}")
