"""The peer of the photo fit: eos-py 1.5.0 (Huber et al.) loaded with the same ICT model.

The mean, the 100 identity modes as a PCA basis (each ICT mode is sqrt(eigenvalue) x a unit
direction, so eos's coefficients are ICT's N(0, 1) weights), and the 53 fitting expression shapes
as blendshapes; ``fit_shape_and_pose`` with fixed correspondences (landmark names are vertex
indices, an identity mapper). Benchmark dependency only (requirements-bench.txt).
"""
from __future__ import annotations

import numpy as np


def eos_model(ict, n_vertices=None):
    import eos

    n = ict.n_vertices if n_vertices is None else n_vertices
    mean = ict.neutral.vertices[:n].reshape(-1).astype(np.float32)
    deltas = ict.identity_deltas[:, :n].reshape(ict.n_identity, -1).astype(np.float32)
    norms = np.linalg.norm(deltas, axis=1)
    basis = np.ascontiguousarray((deltas / norms[:, None]).T, np.float32)
    tris = ict.neutral.crop_prefix(n).triangles() if n < ict.n_vertices else ict.neutral.triangles()
    shape = eos.morphablemodel.PcaModel(mean, basis, (norms ** 2).astype(np.float32), tris.tolist())
    blends = [eos.morphablemodel.Blendshape(name, ict.expression_deltas[j, :n].reshape(-1).astype(np.float32))
              for j, name in enumerate(ict.expression_names)]
    return eos.morphablemodel.MorphableModel(shape, blends, eos.morphablemodel.PcaModel())


def eos_fit(model, points: np.ndarray, vertices: np.ndarray, image_size, lambda_identity: float = 30.0,
            iterations: int = 5):
    """(vertices (n, 3) model frame, projected landmarks (L, 2) px, identity, expression) of eos's fit
    of the present (finite) ``points`` (L, 2) to model ``vertices`` (L,)."""
    import eos

    keep = np.isfinite(points).all(1)
    lms = [eos.core.Landmark(str(int(v)), [float(p[0]), float(p[1])])
           for p, v in zip(points[keep], vertices[keep], strict=True)]
    mesh, params, c, e = eos.fitting.fit_shape_and_pose(
        model, lms, eos.core.LandmarkMapper(), int(image_size[0]), int(image_size[1]), iterations, None,
        lambda_identity)
    V = np.asarray(mesh.vertices, np.float64)
    P = np.asarray(eos.fitting.get_3x4_affine_camera_matrix(params, int(image_size[0]), int(image_size[1])))
    X = V[vertices]
    proj = np.hstack([X, np.ones((len(X), 1))]) @ P.T
    return V, proj[:, :2], np.asarray(c), np.asarray(e)
