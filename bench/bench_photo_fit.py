"""The photo fit against eos-py 1.5.0 on the same ICT model and landmarks (fixed correspondences for
eos, the sliding jaw outline for us): time per fit and reprojection error on the four real photos,
and 3D error on synthetic photos of known faces (yaw up to 45 deg, 0-2 px noise).
Goal (issue 12): reprojection <= eos's at equal or lower 3D error; the fit, contours included, < 20 ms."""
import os
import statistics
import sys
import time

import numpy as np
from common import ROOT, ict_folder, median_time, report

sys.path[:0] = [os.path.join(ROOT, "addon"), os.path.join(ROOT, "lab"), os.path.join(ROOT, "scripts")]
from eval_photo import PHOTOS, measure, photo_set, rms  # noqa: E402

from facetensor.data.ict import FACE_AREA, load_ict  # noqa: E402
from facetensor.io.landmarks import read_image_landmarks  # noqa: E402
from facetensor.reconstruct import PhotoFitOptions, PhotoModel, fit_photo, read_photo_header  # noqa: E402
from facetensor_lab.eos_peer import eos_fit, eos_model  # noqa: E402
from tests.data_paths import shared_data  # noqa: E402

model = PhotoModel(load_ict(ict_folder()))
peer = eos_model(model.ict, FACE_AREA)  # eos composes its whole mesh each iteration: give it the face area only
folder = shared_data() / "photos"
def fit_times(fn, repeat=9):
    """Medians of the fit's own wall time (camera + outline + shape), of the mesh composition, and of
    the process CPU time of the whole call: on a shared machine, CPU time is the fairer figure."""
    fits, composes, cpus = [], [], []
    for _ in range(repeat):
        c0 = time.process_time()
        f = fn()
        cpus.append(time.process_time() - c0)
        fits.append(f.timings["fit"])
        composes.append(f.timings["compose"])
    return statistics.median(fits), statistics.median(composes), statistics.median(cpus)


for name, image, landmarks in PHOTOS:
    h = read_photo_header(folder / image)
    size, pts = (h.width, h.height), read_image_landmarks(folder / landmarks)
    fit = fit_photo(size, pts, model)
    ours, compose, cpu = fit_times(lambda: fit_photo(size, pts, model))
    V, proj, _, _ = eos_fit(peer, pts, model.landmarks68, size)
    theirs = median_time(lambda: eos_fit(peer, pts, model.landmarks68, size), repeat=3)
    c0 = time.process_time()
    eos_fit(peer, pts, model.landmarks68, size)
    theirs_cpu = time.process_time() - c0
    report(f"photo fit {name} (reprojection ours {fit.reprojection['all']['rms_px']:.2f} px, eos "
           f"{rms(proj, pts):.2f} px; composing the mesh {compose * 1e3:.1f} ms more; CPU time ours "
           f"{cpu * 1e3:.1f} ms all in, eos {theirs_cpu * 1e3:.1f} ms)", ours, theirs, "eos-py 1.5.0", target=0.020)

rows = measure(model, photo_set(model, 12, 0), PhotoFitOptions(), peer)
mean = lambda k: float(np.mean([r[k] for r in rows]))  # noqa: E731
print(f"synthetic photos (12, yaw <= 45 deg, 0-2 px noise): 3D error ours {mean('ours_mm'):.2f} mm, eos "
      f"{mean('eos_mm'):.2f} mm, mean face {mean('mean_mm'):.2f} mm; reprojection ours {mean('ours_px'):.2f} px, "
      f"eos {mean('eos_px'):.2f} px; ratios eos/ours: 3D {mean('eos_mm') / mean('ours_mm'):.2f}x, reprojection "
      f"{mean('eos_px') / mean('ours_px'):.2f}x", flush=True)
