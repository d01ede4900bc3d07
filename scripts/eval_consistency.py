"""`make eval-consistency`: drift of correspondence between one person's neutral and expression registrations.

    PYTHONPATH=addon:lab python3 scripts/eval_consistency.py [--subjects 3] [--seed 0] [--out out/consistency]
        [--methods independent subject ...] [--landmarks both|with|without] [--no-face-poses] [--colour-weight 1]

Simulated subjects outside the model's span, each scan re-tessellated, holed,
cropped, spiked and noised on its own (``facetensor_lab.consistency``), and the
real face-poses person (ten poses, one topology, registered without landmarks).
Drift (mm) = where the expression registration puts a material point minus where
the neutral registration's point truly moved; mean and p95 over the vertices seen
on both scans, beside the true motion of those points. Methods:

    independent        today's pipeline: register_scan on every scan on its own (defaults)
    subject            register_subject: identity (the neutral's registration) and scale held
                       over the subject's expressions; pose, expression and residual per scan
    subject-tangential subject, plus the non-rigid ICP's tangential prior (the template may not
                       slide along the surface away from the model fit)
    subject-colour     subject, plus the colour cue: the neutral's colour sampled onto the template, the
                       expressions' correspondences searched by position and colour (--colour-weight cm
                       per unit colour, default 1). The simulated scans get a SIMULATED skin texture that moves
                       exactly with the skin (facetensor_lab.consistency.with_skin_colour), which
                       flatters the cue; face-poses has no texture (the method is skipped there).
    subject-tangential-colour  both the tangential prior and the colour cue

--dense adds every method again with the dense-mediapipe cue: mediapipe's 468 face-mesh points found
on a shaded render of each scan (face-poses: front on; simulated: front on by the scan's true pose, and
without the 68), lifted through the depth buffer and given to registration as landmarks on their
mapped ICT vertices (facetensor.registration.dense_landmarks).
Needs mediapipe (requirements-photo.txt) unless the points are cached under --out already.

Writes consistency.md and consistency.csv under --out. SIMULATED subjects are made from
a model, not real people; the face-poses person is real (Sumner & Popovic 2004; Vlasic et al. 2004).
"""
from __future__ import annotations

import argparse
import csv
import os
import sys
import time
from dataclasses import replace

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [os.path.join(ROOT, "addon"), os.path.join(ROOT, "lab")]

from facetensor.data.ict import load_ict  # noqa: E402
from facetensor.registration import RegistrationOptions, ict_template, register_scan  # noqa: E402
from facetensor_lab import consistency as cons  # noqa: E402

METHODS = {
    "independent": "today's pipeline, every scan on its own",
    "subject": "subject-consistent (identity and scale from the neutral, held)",
    "subject-tangential": "subject-consistent + tangential prior in the non-rigid ICP",
    "subject-colour": "subject-consistent + the colour cue (simulated skin texture)",
    "subject-tangential-colour": "subject-consistent + tangential prior + the colour cue",
}
COLOUR_METHODS = ("subject-colour", "subject-tangential-colour")


def parse(argv=None):
    ap = argparse.ArgumentParser(prog="scripts/eval_consistency.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--subjects", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "consistency"))
    ap.add_argument("--methods", nargs="+", default=list(METHODS), choices=list(METHODS))
    ap.add_argument("--landmarks", choices=("both", "with", "without"), default="both")
    ap.add_argument("--no-face-poses", action="store_true", help="skip the real face-poses person")
    ap.add_argument("--colour-weight", type=float, default=1.0,
                    help="subject-colour's weight, cm per unit colour (colours in [0, 1])")
    ap.add_argument("--dense", action="store_true",
                    help="every method again with the dense-mediapipe cue (mediapipe, or the cached points)")
    ap.add_argument("--dense-yaws", type=float, nargs="+", default=[0.0],
                    help="render yaws (degrees) the dense points are found on")
    ap.add_argument("--data", default=os.path.join(ROOT, "..", "shared", "data"),
                    help="the shared data folder (holds expressions/face-poses)")
    args = ap.parse_args(argv)
    if args.subjects < 0:
        ap.error("--subjects must be >= 0")
    return args


def say(text):
    print(f"eval-consistency: {text}", flush=True)


def register_all(method, meshes, landmarks, template, units, landmark_set="ibug68", colour_weight=1.0):
    """Registrations (Registration objects) of one person's scans, the neutral first."""
    options = RegistrationOptions(units=units)
    if method == "independent":
        return [register_scan(m, template, lm, options, landmark_set) for m, lm in zip(meshes, landmarks, strict=True)]
    from facetensor.registration import register_subject
    if method.startswith("subject-tangential"):
        options = replace(options, tangential_weight=1.0)
    if method in COLOUR_METHODS:
        options = replace(options, colour_weight=colour_weight)
    return register_subject(meshes, template, landmarks, options, landmark_set=landmark_set)


def simulated_rows(args, model, template, method, use_landmarks, timings, dense=False):
    """dense: the dense-mediapipe cue instead of the 68 (``use_landmarks`` False), each scan rendered
    front on by its TRUE pose (the simulated scans are posed at random; a real scan would need its
    front found first)."""
    rows = []
    T = template.triangles()
    label = method + ("+dense" if dense else "")
    for s in range(args.subjects):
        seed = 100 * args.seed + s
        subject = cons.simulated_subject(model, T, template.n_vertices, seed)
        scans = cons.with_skin_colour(cons.simulated_scans(subject, template.mesh, seed), subject)
        names = list(scans)
        lm = [cons.true_landmarks(scans[n], template.landmarks["ibug68"]) if use_landmarks else None
              for n in names]
        t, landmark_set, found = template, "ibug68", [None] * len(names)
        if dense:
            from facetensor.registration import dense_landmarks as dl
            points = cons.dense_points([scans[n].mesh for n in names], 1.0,  # the simulated scans: cm
                                       os.path.join(args.out, f"simulated-S{seed}-dense.npz"), args.dense_yaws,
                                       progress=say, fronts=[dl.FRONT @ scans[n].rotation.T for n in names])
            found = [int(np.isfinite(p).all(1).sum()) for p in points]
            pairs = [dl.registration_landmarks(template, p) for p in points]
            t, landmark_set, lm = pairs[0][0], pairs[0][2], [p[1] for p in pairs]
        t0 = time.perf_counter()
        regs = register_all(method, [scans[n].mesh for n in names], lm, t, "cm", landmark_set, args.colour_weight)
        timings[label] = timings.get(label, 0.0) + time.perf_counter() - t0
        for k, (n, reg) in enumerate(zip(names[1:], regs[1:], strict=True), 1):
            drift, motion, _ = cons.simulated_drift_mm(regs[0].vertices, reg.vertices, scans["NE"], scans[n])
            extra = {}
            if dense:  # the cue's own drift, through the true faces in the template frame
                a, b = (np.where(np.isfinite(p), scans[m].to_template(np.nan_to_num(p)), np.nan)
                        for p, m in ((points[0], "NE"), (points[k], n)))
                cue = cons.summary(cons.detector_drift_mm(a, b, scans["NE"].template.vertices,
                                                          scans[n].template.vertices, T, 10.0))
                extra = {"dense_found": found[k], "dense_found_neutral": found[0],
                         "dense_cue_drift_mean_mm": cue["mean"], "dense_cue_drift_p95_mm": cue["p95"]}
            rows.append(dict(data="simulated", method=label, landmarks=use_landmarks, subject=f"S{seed}",
                             expression=n, **_stats(drift, motion),
                             scale_ratio=(reg.scale / scans[n].scale) / (regs[0].scale / scans['NE'].scale),
                             **extra))
    return rows


def face_poses_rows(args, template, method, timings, dense=False):
    names, V, F = cons.read_face_poses(args.data)
    meshes = [cons.face_poses_mesh(V[k], F, names[k]) for k in range(len(names))]
    landmarks, landmark_set, found, points = [None] * len(meshes), "ibug68", [None] * len(meshes), None
    if dense:
        from facetensor.registration import dense_landmarks as dl
        points = cons.dense_points(meshes, 1.0, os.path.join(args.out, "face-poses-dense.npz"), args.dense_yaws,
                                   progress=say)
        found = [int(np.isfinite(p).all(1).sum()) for p in points]
        pairs = [dl.registration_landmarks(template, p) for p in points]
        template, landmark_set = pairs[0][0], pairs[0][2]
        landmarks = [p[1] for p in pairs]
        method = method + "+dense"
    t0 = time.perf_counter()
    regs = register_all(method.removesuffix("+dense"), meshes, landmarks, template, "cm", landmark_set)
    timings[method + " face-poses"] = time.perf_counter() - t0
    T = template.triangles()
    nose = cons.nose_non_rigidity_mm(V)
    rows = []
    for k in range(1, len(names)):
        drift, motion, _ = cons.carried_drift_mm(V[0], V[k], regs[0].vertices, regs[k].vertices, T,
                                                 max_distance=0.1, mm_per_unit=10.0)
        cue = cons.summary(cons.detector_drift_mm(points[0], points[k], V[0], V[k], F, 10.0)) if dense else None
        rows.append(dict(data="face-poses", method=method, landmarks=False, subject="face-poses",
                         expression=names[k], **_stats(drift, motion), scale_ratio=regs[k].scale / regs[0].scale,
                         data_nose_non_rigid_mm=nose[k - 1],
                         dense_found=found[k], dense_found_neutral=found[0],
                         dense_cue_drift_mean_mm=cue and cue["mean"], dense_cue_drift_p95_mm=cue and cue["p95"]))
    return rows


def _stats(drift, motion):
    d, m = cons.summary(drift), cons.summary(motion)
    return {"drift_mean_mm": d["mean"], "drift_p95_mm": d["p95"], "motion_mean_mm": m["mean"], "points": d["n"]}


def table(rows):
    """One line per data x method x landmarks: the means over its scans of each scan's mean and p95."""
    out = ["| data | method | landmarks | drift mean (mm) | drift p95 (mm) | motion mean (mm) | "
           "scale ratio expr/neutral (min-max) | scans |", "|---|---|---|---|---|---|---|---|"]
    keys = list(dict.fromkeys((r["data"], r["method"], r["landmarks"]) for r in rows))
    for key in keys:
        g = [r for r in rows if (r["data"], r["method"], r["landmarks"]) == key]
        sr = [r["scale_ratio"] for r in g]
        out.append(f"| {key[0]} | {key[1]} | {'yes' if key[2] else 'no'} | "
                   f"{np.mean([r['drift_mean_mm'] for r in g]):.2f} | {np.mean([r['drift_p95_mm'] for r in g]):.2f} | "
                   f"{np.mean([r['motion_mean_mm'] for r in g]):.2f} | {min(sr):.3f}-{max(sr):.3f} | {len(g)} |")
    return "\n".join(out)


def main(argv=None):
    args = parse(argv)
    os.makedirs(args.out, exist_ok=True)
    model = load_ict()
    template = ict_template(model)
    lms = {"both": (True, False), "with": (True,), "without": (False,)}[args.landmarks]
    rows, timings = [], {}
    for method in args.methods:
        for use in lms:
            if args.subjects:
                say(f"simulated, {method}, landmarks {'yes' if use else 'no'}")
                rows += simulated_rows(args, model, template, method, use, timings)
        if args.subjects and args.dense:
            say(f"simulated, {method} + dense-mediapipe (no 68)")
            rows += simulated_rows(args, model, template, method, False, timings, dense=True)
        if not args.no_face_poses and method not in COLOUR_METHODS:  # face-poses has no texture
            say(f"face-poses, {method}")
            rows += face_poses_rows(args, template, method, timings)
            if args.dense:
                say(f"face-poses, {method} + dense-mediapipe")
                rows += face_poses_rows(args, template, method, timings, dense=True)
    with open(os.path.join(args.out, "consistency.csv"), "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(dict.fromkeys(k for r in rows for k in r)), restval="")
        w.writeheader()
        w.writerows(rows)
    text = table(rows)
    nose = {r["expression"]: r["data_nose_non_rigid_mm"] for r in rows if r["data"] == "face-poses"}
    if nose:  # what the real measure can reach: the data's correspondence is itself a registration
        text += (f"\n\nface-poses, the data's own correspondence on the nose (2 cm around the tip, the least "
                 f"moving part), fitted rigidly pose onto neutral: mean residual {min(nose.values()):.2f}-"
                 f"{max(nose.values()):.2f} mm per pose (mean {np.mean(list(nose.values())):.2f}).")
    per_scan = "\n".join(f"- {r['data']} {r['method']} lm={'y' if r['landmarks'] else 'n'} {r['subject']} "
                         f"{r['expression']}: drift {r['drift_mean_mm']:.2f} / p95 {r['drift_p95_mm']:.2f} mm, "
                         f"motion {r['motion_mean_mm']:.2f} mm"
                         + (f", dense points {r['dense_found']} (neutral {r['dense_found_neutral']})"
                            if r.get("dense_found") is not None else "")
                         + (f", the points' own drift {r['dense_cue_drift_mean_mm']:.2f} / p95 "
                            f"{r['dense_cue_drift_p95_mm']:.2f} mm" if r.get("dense_cue_drift_mean_mm") is not None
                            else "") for r in rows)
    md = (f"# Correspondence drift between a person's neutral and expression registrations\n\n"
          f"Goal: mean <= {cons.GOAL_MEAN_MM} mm, p95 <= {cons.GOAL_P95_MM} mm. {args.subjects} simulated "
          f"subjects (SIMULATED, outside the model's span; seed {args.seed}) and the real face-poses person. "
          f"Each figure is the mean over the scans of that scan's mean (or p95) over its points; motion: "
          f"the points' true expression motion (face-poses: the head's rigid motion removed).\n\n"
          f"{text}\n\nSeconds: {', '.join(f'{k} {v:.1f}' for k, v in timings.items())}\n\n## Per scan\n\n{per_scan}\n")
    with open(os.path.join(args.out, "consistency.md"), "w") as fh:
        fh.write(md)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
