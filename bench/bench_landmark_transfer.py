"""Landmark expression transfer onto the 26,719-vertex ICT head (issue 5's figure:
each new t or source under 10 ms once the target is prepared).

Ours: the thin-plate spline's weights prepared once per target (native), then
one n x L product per source and a scale per t. Peer: scipy's
RBFInterpolator with the same kernel (phi(r) = r, 'linear') and affine part
(degree=1), which solves and evaluates from scratch for each source.
"""
import numpy as np
from common import ict_folder, median_time, report

from facetensor.data.ict import load_ict
from facetensor.data.landmark_sets import landmark_indices
from facetensor.synthesise.landmark_transfer import LandmarkTransfer
from facetensor_lab.simulate import simulate

faces = simulate(load_ict(ict_folder()), n_subjects=2, expressions=["HA"], levels=(4,)).vertices.astype(np.float64)
src_ne, src_ha, target = faces[0], faces[1], faces[2]
for name in ("33", "43"):
    prepare = median_time(lambda: LandmarkTransfer(target, name), repeat=5)
    lt = LandmarkTransfer(target, name)
    field = lt.field(src_ne, src_ha)
    per_source = median_time(lambda: lt.field(src_ne, src_ha), repeat=21)
    per_t = median_time(lambda: lt.synthesise(field, 0.7), repeat=21)
    try:
        from scipy.interpolate import RBFInterpolator

        idx = landmark_indices(name)
        d = lt.landmark_displacements(src_ne[idx], src_ha[idx])
        peer = median_time(lambda: RBFInterpolator(target[idx], d, kernel="linear", degree=1)(target), repeat=5)
        theirs = RBFInterpolator(target[idx], d, kernel="linear", degree=1)(target)
        print(f"{name} landmarks: largest difference from scipy {np.abs(theirs - field).max():.2e} cm")
    except ImportError:
        peer = None
        print("scipy not installed: `make bench` installs scikit-learn, which brings it")
    print(f"{name} landmarks: prepare the target once: {prepare * 1e3:.1f} ms")
    report(f"{name} landmarks, new source on 26,719 vertices", per_source, peer, "scipy RBFInterpolator", target=0.010)
    report(f"{name} landmarks, new t on 26,719 vertices", per_t, target=0.010)
