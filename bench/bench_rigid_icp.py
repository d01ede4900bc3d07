"""Rigid point-to-plane ICP of the 9,409-vertex ICT face area onto a denser scan-like copy
(issue 4's figure: within 2x of Open3D's registration_icp on the same pair).

The pair: the target is the face area subdivided once (every edge split at its midpoint,
37,280 points) with 0.02 cm noise, and area-weighted normals from its noisy triangles;
the source is the face area itself, with its own 0.02 cm noise, turned 10 degrees and
moved 1 cm. Ours: facetensor._native.register.rigid_icp. Peer: Open3D's
o3d.pipelines.registration.registration_icp with TransformationEstimationPointToPlane and
the same target normals. Both reject pairs farther than 2 cm and both run exactly 30
iterations (our tolerance 0; Open3D's relative criteria 0), each timing including its
kd-tree build over the target. Then both again with their own default stopping rules.
Open3D uses both cores (OpenMP); ours queries on 2 threads.
"""
import os

import numpy as np
from common import ict_folder, median_time, report

from facetensor import _native
from facetensor.data.ict import FACE_AREA
from facetensor.io.mesh import read_mesh

MAX_DISTANCE = 2.0  # cm
ITERATIONS = 30


def subdivide(V, T):
    """Split every edge at its midpoint: 4 triangles per triangle."""
    edges = np.sort(np.concatenate([T[:, [0, 1]], T[:, [1, 2]], T[:, [2, 0]]]), axis=1)
    unique, inverse = np.unique(edges, axis=0, return_inverse=True)
    mid = len(V) + inverse.reshape(3, -1).T  # the midpoints of edges 01, 12, 20 of each triangle
    V2 = np.vstack([V, V[unique].mean(1)])
    a, b, c = T.T
    m01, m12, m20 = mid.T
    T2 = np.concatenate([np.stack(x, 1) for x in ((a, m01, m20), (m01, b, m12), (m20, m12, c), (m01, m12, m20))])
    return V2, T2.astype(np.int32)


def errors(R, t, R_true, t_true):
    angle = np.degrees(np.arccos(np.clip((np.trace(R @ R_true.T) - 1) / 2, -1, 1)))
    return angle, np.linalg.norm(t - t_true)


mesh = read_mesh(os.path.join(ict_folder(), "FaceXModel", "generic_neutral_mesh.obj")).crop_prefix(FACE_AREA)
rng = np.random.default_rng(0)
V, T = subdivide(mesh.vertices, mesh.triangles())
target = V + rng.normal(scale=0.02, size=V.shape)
normals = _native.register.vertex_normals(target, T)
used = np.linalg.norm(normals, axis=1) > 0
target, normals = np.ascontiguousarray(target[used]), np.ascontiguousarray(normals[used])
R_move = _native.core.axis_angle_rotation([0.3, 1.0, 0.2], 10.0)
t_move = np.array([0.6, -0.5, 0.62])
face = mesh.vertices + rng.normal(scale=0.02, size=mesh.vertices.shape)
source = _native.core.Similarity(R_move, t_move).inverse().apply(face)  # R_move source + t_move is the face
print(f"source {len(source):,} points, target {len(target):,} points with normals; "
      f"truth: {10.0:.0f} degrees, {np.linalg.norm(t_move):.2f} cm")


def ours(iterations=ITERATIONS, tolerance=0.0):
    o = _native.register.RigidIcpOptions()
    o.max_iterations, o.tolerance, o.reject_distance, o.threads = iterations, tolerance, MAX_DISTANCE, 2
    return _native.register.rigid_icp(source, target, normals, options=o)


r = ours()
angle, shift = errors(r.transform.R, r.transform.t, R_move, t_move)
print(f"ours: {r.iterations} iterations, {r.n_inliers:,} inliers, point-to-plane rms {r.final_rms:.4f} cm, "
      f"error {angle:.4f} degrees, {shift:.4f} cm")
t_ours = median_time(ours, repeat=7)
r_def = ours(50, 1e-6)
t_ours_def = median_time(lambda: ours(50, 1e-6), repeat=7)

try:
    import open3d as o3d

    reg = o3d.pipelines.registration
    src_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(source))
    dst_pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(target))
    dst_pc.normals = o3d.utility.Vector3dVector(normals)

    def peer(iterations=ITERATIONS, relative=0.0):
        return reg.registration_icp(src_pc, dst_pc, MAX_DISTANCE, np.eye(4), reg.TransformationEstimationPointToPlane(),
                                    reg.ICPConvergenceCriteria(relative_fitness=relative, relative_rmse=relative,
                                                               max_iteration=iterations))

    p = peer()
    M = np.asarray(p.transformation)
    angle, shift = errors(M[:3, :3], M[:3, 3], R_move, t_move)
    print(f"Open3D {o3d.__version__}: {len(p.correspondence_set):,} inliers, "
          f"point-to-point rms {p.inlier_rmse:.4f} cm, "
          f"error {angle:.4f} degrees, {shift:.4f} cm")
    t_peer = median_time(peer, repeat=7)
    t_peer_def = median_time(lambda: peer(50, 1e-6), repeat=7)
except ImportError:
    t_peer = t_peer_def = None
    print("Open3D not installed: `make bench` installs it")

report(f"rigid point-to-plane ICP, {ITERATIONS} iterations, 9,409 -> {len(target):,} points", t_ours, t_peer,
       "Open3D registration_icp")
report(f"rigid point-to-plane ICP, default stopping (ours {r_def.iterations} iterations)", t_ours_def, t_peer_def,
       "Open3D registration_icp")
if t_peer is not None:
    print(f"within 2x of Open3D ({ITERATIONS} iterations): {'met' if t_ours < 2 * t_peer else 'NOT met'}")
