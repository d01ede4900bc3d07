"""Texture bake plus lighting of a photo onto ICT's face tile (issue 12's figure: under 0.5 s at
1024^2; the peer, eos's render.extract_texture, 3.5-5.3 s at 512^2).

The photo: lenna.png (512 x 512) scaled to 1024 x 1024 by pixel repetition, seen by a
scaled-orthographic camera turned 20 degrees that puts ICT's neutral face over the image.
Ours: facetensor.reconstruct.texture.texture_face (the C++ bake with its z-buffer, view weights,
feathering, mirror fill and median fill, then the skin mask and the SH lighting fit with the
albedo divided out), at 1024^2 and 512^2. Peer: eos-py 1.5.0's extract_texture on the same
baked triangles (per-vertex UVs), the same image (RGBA) and the same camera (eos's own
estimate_orthographic_projection_linear from 2,000 exactly projected vertices), at 512^2 and
1024^2. Both on the same machine; ours uses its default threads (all this process may use).
"""
import os
import sys
import time

import numpy as np
from common import ict_folder, median_time, report

from facetensor import _native
from facetensor.data.ict import load_ict
from facetensor.reconstruct import texture

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
from tests.data_paths import shared_data  # noqa: E402


def main():
    model = load_ict(ict_folder())
    mesh = model.neutral
    layout = texture.ict_layout(mesh, model.landmarks68)
    photo = _native.reconstruct.read_image(str(shared_data() / "photos" / "lenna.png"))[..., :3]
    photo = np.ascontiguousarray(np.repeat(np.repeat(photo, 2, axis=0), 2, axis=1))
    h, w = photo.shape[:2]
    a = np.radians(20)
    yaw = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    camera = _native.reconstruct.Camera(np.diag([1.0, -1.0, -1.0]) @ yaw, 28.0, [w / 2, h / 2 - 40])
    print(f"photo {w} x {h}; ICT {mesh.n_vertices} vertices, {len(layout.triangles)} baked triangles")

    ours = {}
    for size in (1024, 512):
        ours[size] = median_time(lambda: texture.texture_face(mesh.vertices, layout, camera, photo, size=size),
                                 repeat=5)
        cpu = time.process_time()
        texture.texture_face(mesh.vertices, layout, camera, photo, size=size, threads=1)
        print(f"  {size}^2 on one thread: {(time.process_time() - cpu) * 1e3:.0f} ms of CPU time "
              f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs while measuring)")
        result = texture.texture_face(mesh.vertices, layout, camera, photo, size=size)
        print(f"  {size}^2: seen {result.baked.n_observed} / {result.baked.n_texels} texels, mirrored "
              f"{result.baked.n_mirrored}, lighting R^2 {result.lighting.r2:.3f}; "
              + ", ".join(f"{k} {v * 1e3:.0f} ms" for k, v in result.seconds.items()))
    bake_only = median_time(lambda: texture.texture_face(mesh.vertices, layout, camera, photo, size=1024,
                                                         lighting=False), repeat=5)
    report("bake only, 1024^2", bake_only)

    try:
        import eos
    except ImportError:
        print("eos-py is not installed (pip install eos-py==1.5.0): no peer figures")
        for size in (1024, 512):
            report(f"bake + lighting, {size}^2", ours[size], target=0.5 if size == 1024 else None)
        return
    used = np.unique(layout.triangles)
    uv = np.zeros((mesh.n_vertices, 2))
    uv[layout.triangles.reshape(-1)] = layout.triangle_uvs.reshape(-1, 2)
    eos_mesh = eos.core.Mesh([v.astype(np.float32) for v in mesh.vertices], layout.triangles.tolist(),
                             texcoords=[np.array([u, 1 - v], np.float32) for u, v in uv])
    rng = np.random.default_rng(0)
    pick = rng.choice(used, 2000, replace=False)
    pixels = camera.project(mesh.vertices[pick])
    ortho = eos.fitting.estimate_orthographic_projection_linear(
        [p.astype(np.float32) for p in pixels], [np.r_[mesh.vertices[i], 1].astype(np.float32) for i in pick],
        True, h)
    params = eos.fitting.RenderingParameters(ortho, w, h)
    rgba = np.ascontiguousarray(np.concatenate([photo, np.full((h, w, 1), 255, np.uint8)], axis=2))
    for size in (1024, 512):
        peer = median_time(lambda: eos.render.extract_texture(eos_mesh, params, rgba, size), repeat=3)
        report(f"bake + lighting, {size}^2 (eos extract_texture has no lighting)", ours[size], peer,
               "eos extract_texture", target=0.5 if size == 1024 else None)


if __name__ == "__main__":
    main()
