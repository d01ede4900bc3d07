"""`make eval-registration`: correspondence error (mm) of scan registration, per kind of corruption.

    PYTHONPATH=addon:lab python3 scripts/eval_registration.py [--subjects 4] [--seed 0] [--out out/registration]
        [--kinds clean holes_noise ...] [--methods nicp landmarks no-landmarks reduced]

For each kind of corruption (``corruption_presets()``) and each of ``--subjects``
random ICT faces (identity ~ N(0, 1) over all 100 modes, plus a few of the 57
expression blendshapes at weights 0-0.8), it simulates one raw scan with the
scan simulator, registers the template onto it with each method, and measures
the error of every template vertex that has a true position on the scan:

    nicp           NICP only: the template posed by landmark Procrustes, then the
                   native optimal-step non-rigid ICP (Amberg 2007) with its default
                   schedule and the landmark term; no morphable model
    landmarks      pipeline, landmarks: register_scan with the landmarks (defaults)
    no-landmarks   pipeline, no landmarks: register_scan without landmarks
    reduced        pipeline, reduced model (out of span): register_scan with a template
                   holding 40 identity + 20 expression shapes, while the faces use all
                   100 identity modes and expressions from all 57 shapes

The landmarks are the template's 68 landmark vertices of the true face, posed into
the scan's frame (``scan.to_scan``): what an exact annotator would click, including
points that fall in a hole. Writes under ``--out``: registration.md (tables),
registration.csv (per kind x method), registration_subjects.csv (per scan).

SIMULATED scans made from the ICT model, not real scans: see docs/registration.md.
"""
from __future__ import annotations

import argparse
import csv
import datetime
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [os.path.join(ROOT, "addon"), os.path.join(ROOT, "lab")]

from facetensor import _native  # noqa: E402
from facetensor.registration import RegistrationOptions, ict_template, register_scan  # noqa: E402
from facetensor.units import mm_summary  # noqa: E402
from facetensor_lab.scan_simulator import correspondence_error_mm, corruption_presets, simulate_scan  # noqa: E402

METHODS = {
    "nicp": "NICP only",
    "landmarks": "pipeline, landmarks",
    "no-landmarks": "pipeline, no landmarks",
    "reduced": "pipeline, reduced model (out of span)",
}
REDUCED = (40, 20)  # identity, expression shapes of the reduced template
GOAL_KIND = "holes_noise"
GOAL_MEAN, GOAL_P95 = 0.5, 2.0  # mm
EXPRESSION_SHAPES = (2, 4)  # how many blendshapes a subject's expression mixes (inclusive)
MAX_WEIGHT = 0.8


def parse(argv=None):
    kinds = list(corruption_presets())
    ap = argparse.ArgumentParser(prog="scripts/eval_registration.py",
                                 description=__doc__.split("\n\n")[0].strip("`"))
    ap.add_argument("--subjects", type=int, default=4, help="random faces per kind (default 4)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the faces and scans (default 0)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "registration"),
                    help="output folder (default out/registration)")
    ap.add_argument("--kinds", nargs="+", default=None, metavar="KIND",
                    help=f"kinds of corruption (default all: {' '.join(kinds)})")
    ap.add_argument("--methods", nargs="+", default=None, metavar="NAME",
                    help=f"methods (default all: {' '.join(METHODS)})")
    ap.add_argument("--ict", default=None, help="ICT Face Model folder (default: $FACETENSOR_ICT)")
    args = ap.parse_args(argv)
    if args.subjects < 1:
        ap.error(f"--subjects must be at least 1, got {args.subjects}")
    if args.seed < 0:
        ap.error(f"--seed must be non-negative, got {args.seed}")
    args.kinds = args.kinds or kinds
    bad = [k for k in args.kinds if k not in kinds]
    if bad:
        ap.error(f"unknown kinds {bad}; known: {', '.join(kinds)}")
    args.methods = args.methods or list(METHODS)
    bad = [m for m in args.methods if m not in METHODS]
    if bad:
        ap.error(f"unknown methods {bad}; known: {', '.join(METHODS)}")
    return args


def say(text):
    print(f"eval-registration: {text}", flush=True)


def subject_face(model, n_vertices, seed, subject):
    """A random face: identity ~ N(0, 1) over every mode, 2-4 blendshapes drawn from all
    of them at weights U(0, 0.8), at least one beyond the reduced template's first 20."""
    rng = np.random.default_rng([seed, subject, 17])
    identity = rng.normal(size=model.n_identity)
    k = int(rng.integers(EXPRESSION_SHAPES[0], EXPRESSION_SHAPES[1] + 1))
    while True:
        shapes = rng.choice(model.n_expression, size=k, replace=False)
        if (shapes >= REDUCED[1]).any():
            break
    weights = {model.expression_names[j]: float(rng.uniform(0.0, MAX_WEIGHT)) for j in sorted(shapes)}
    V = model.compose(identity, model.expression_vector(weights), n_vertices=n_vertices)
    return V, weights


def nicp_only(scan_mesh, tmpl, lm_idx, lm_pts):
    """Landmark Procrustes (with scale), then the native NICP with its default schedule."""
    tV = tmpl.mesh.vertices
    start = _native.register.procrustes(tV[lm_idx], lm_pts, True).transform.apply(tV)
    surf = _native.register.Surface(scan_mesh.vertices, scan_mesh.triangles())
    return _native.register.nonrigid_icp(start, tmpl.triangles(), surf, lm_idx, lm_pts).vertices


def register(method, scan, templates, landmarks):
    options = RegistrationOptions(units="cm")
    if method == "nicp":
        tmpl = templates["full"]
        return nicp_only(scan.mesh, tmpl, tmpl.landmarks["ibug68"], landmarks)
    if method == "landmarks":
        return register_scan(scan.mesh, templates["full"], landmarks, options).vertices
    if method == "no-landmarks":
        return register_scan(scan.mesh, templates["full"], None, options).vertices
    if method == "reduced":
        return register_scan(scan.mesh, templates["reduced"], landmarks, options).vertices
    raise ValueError(method)


def run(args, model, timings):
    templates = {"full": ict_template(model)}
    if "reduced" in args.methods:
        templates["reduced"] = ict_template(model, n_identity=REDUCED[0], n_expression=REDUCED[1])
    tmpl = templates["full"]
    lm = tmpl.landmarks["ibug68"]
    presets = corruption_presets()
    faces = [subject_face(model, tmpl.n_vertices, args.seed, s) for s in range(args.subjects)]
    rows = []  # one per kind x subject x method
    for kind in args.kinds:
        for s, (V, weights) in enumerate(faces):
            t0 = time.perf_counter()
            scan = simulate_scan(tmpl.mesh.with_vertices(V), presets[kind], seed=1000 * args.seed + s)
            timings["simulate"] = timings.get("simulate", 0.0) + time.perf_counter() - t0
            landmarks = scan.to_scan(scan.template.vertices[lm])
            for method in args.methods:
                t0 = time.perf_counter()
                try:
                    X = register(method, scan, templates, landmarks)
                    error = None
                except ValueError as e:
                    X, error = None, str(e)
                seconds = time.perf_counter() - t0
                row = {"kind": kind, "subject": s, "method": method, "seconds": seconds, "error": error,
                       "expression": " ".join(f"{k}={w:.2f}" for k, w in weights.items()),
                       "scan_vertices": scan.mesh.n_vertices}
                if X is not None:
                    row.update(mm_summary(correspondence_error_mm(X, scan)[0]))
                rows.append(row)
                summary = (f"mean {row['mean']:.3f} p95 {row['p95']:.3f} mm" if error is None
                           else f"FAILED: {error}")
                say(f"{kind:12s} S{s} {METHODS[method]:40s} {summary} ({seconds:.1f} s)")
    return rows


def aggregate(rows, args):
    table = []
    for kind in args.kinds:
        for method in args.methods:
            cell = [r for r in rows if r["kind"] == kind and r["method"] == method]
            ok = [r for r in cell if r["error"] is None]
            def mean(key):  # noqa: B023  (called at once, within this iteration)
                return float(np.mean([r[key] for r in ok])) if ok else float("nan")  # noqa: B023

            table.append({"kind": kind, "method": method, "label": METHODS[method], "subjects": len(ok),
                          "failed": len(cell) - len(ok), "mean_mm": mean("mean"), "p95_mm": mean("p95"),
                          "worst_mean_mm": max((r["mean"] for r in ok), default=float("nan")),
                          "worst_p95_mm": max((r["p95"] for r in ok), default=float("nan")),
                          "seconds": float(np.mean([r["seconds"] for r in cell])),
                          "vertices_with_truth": int(np.mean([r["n"] for r in ok])) if ok else 0})
    return table


def goal_lines(table):
    lines = []
    for t in table:
        if t["kind"] != GOAL_KIND:
            continue
        met = t["failed"] == 0 and t["mean_mm"] <= GOAL_MEAN and t["p95_mm"] <= GOAL_P95
        worst = t["failed"] == 0 and t["worst_mean_mm"] <= GOAL_MEAN and t["worst_p95_mm"] <= GOAL_P95
        lines.append(f"| {t['label']} | {t['mean_mm']:.3f} | {t['p95_mm']:.3f} | {'met' if met else 'NOT met'} "
                     f"| {'yes' if worst else 'no'} |")
    return lines


def write(table, rows, args, seconds):
    os.makedirs(args.out, exist_ok=True)
    md = os.path.join(args.out, "registration.md")
    head = ["| kind | method | mean (mm) | p95 (mm) | worst subject's mean (mm) | s / registration | failed |",
            "|---|---|---:|---:|---:|---:|---:|"]
    body = [f"| {t['kind']} | {t['label']} | {t['mean_mm']:.3f} | {t['p95_mm']:.3f} | {t['worst_mean_mm']:.3f} "
            f"| {t['seconds']:.2f} | {t['failed']} |" for t in table]
    goal = goal_lines(table)
    if goal:
        goal = [f"Goal ({GOAL_KIND}: mean <= {GOAL_MEAN} mm and p95 <= {GOAL_P95} mm, on the averages over "
                f"faces; last column: every face meets it):", "",
                "| method | mean (mm) | p95 (mm) | goal | every face |", "|---|---:|---:|---|---|"] + goal
    text = ["# Registration on SIMULATED scans: correspondence error (mm)", "",
            f"{args.subjects} random ICT faces per kind (seed {args.seed}), one simulated scan each; "
            f"mean and p95 over the template vertices with truth, averaged over the faces. "
            f"{datetime.date.today().isoformat()}, {seconds:.0f} s in all. See docs/registration.md.", ""]
    text += head + body + [""]
    if goal:
        text += goal + [""]
    with open(md, "w") as f:
        f.write("\n".join(text))
    keys = ["kind", "method", "subjects", "failed", "mean_mm", "p95_mm", "worst_mean_mm", "worst_p95_mm",
            "seconds", "vertices_with_truth"]
    with open(os.path.join(args.out, "registration.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(keys)
        for t in table:
            w.writerow([t[k] if isinstance(t[k], (str, int)) else f"{t[k]:.4f}" for k in keys])
    keys = ["kind", "subject", "method", "mean", "median", "p95", "max", "n", "seconds", "scan_vertices",
            "expression", "error"]
    with open(os.path.join(args.out, "registration_subjects.csv"), "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["mean_mm" if k == "mean" else k for k in keys])
        for r in rows:
            w.writerow(["" if r.get(k) is None else (f"{r[k]:.4f}" if isinstance(r[k], float) else r[k])
                        for k in keys])
    return "\n".join(head + body + ([""] + goal if goal else []))


def main(argv=None):
    args = parse(argv)
    start = time.perf_counter()
    _native.core.set_blas_threads(1)  # one core per registration, as in the batch workers
    from facetensor.data import ict as ictmod
    model = ictmod.load_ict(args.ict)
    timings = {}
    rows = run(args, model, timings)
    table = aggregate(rows, args)
    seconds = time.perf_counter() - start
    printed = write(table, rows, args, seconds)
    print(printed)
    say(f"wrote {args.out}/registration.md, registration.csv, registration_subjects.csv "
        f"({seconds:.0f} s; simulating {timings.get('simulate', 0):.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
