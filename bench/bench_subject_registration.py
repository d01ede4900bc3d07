"""Subject-consistent registration against registering the same scans one by one (issue 11's
figure: the joint per-subject fit costs at most 1.5x).

The scans: one SIMULATED subject outside the model's span (facetensor_lab.consistency: a
reduced-model face with per-subject detail) neutral and in four expressions, each scanned
on its own (scanner-like corruption, about 30,000 vertices). Without landmarks, one core
(OPENBLAS_NUM_THREADS=1, threads=1), defaults otherwise.

One by one: register_scan on each of the five. Joint: register_subject on the five (the
neutral registered as usual, the four others onto the subject's template with identity and
scale held). Median of 3 each; the ratio joint / one-by-one is printed.
"""
import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [os.path.join(os.path.dirname(HERE), "addon"), os.path.join(os.path.dirname(HERE), "lab")]

from common import ict_folder, median_time  # noqa: E402

from facetensor.data.ict import load_ict  # noqa: E402
from facetensor.registration import RegistrationOptions, ict_template, register_scan, register_subject  # noqa: E402
from facetensor_lab import consistency as cons  # noqa: E402


def main():
    model = load_ict(ict_folder())
    template = ict_template(model)
    subject = cons.simulated_subject(model, template.triangles(), template.n_vertices, seed=3,
                                     expressions=sorted(cons.EXPRESSION_MIXES))
    meshes = [s.mesh for s in cons.simulated_scans(subject, template.mesh, seed=3).values()]
    options = RegistrationOptions(units="cm", threads=1)
    one_by_one = median_time(lambda: [register_scan(m, template, None, options) for m in meshes], repeat=3, warmup=0)
    joint = median_time(lambda: register_subject(meshes, template, None, options), repeat=3, warmup=0)
    print(f"register {len(meshes)} scans of one subject one by one: {one_by_one * 1e3:.0f} ms", flush=True)
    print(f"register_subject (identity and scale held from the neutral): {joint * 1e3:.0f} ms; "
          f"ratio joint / one by one {joint / one_by_one:.2f}x (target <= 1.5x: "
          f"{'met' if joint <= 1.5 * one_by_one else 'NOT met'})", flush=True)


if __name__ == "__main__":
    main()
