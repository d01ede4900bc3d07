"""`make eval`: the paper's claims as numbers, on the SIMULATED expression set.

    PYTHONPATH=addon:lab python3 scripts/eval.py [--subjects 100] [--train 80] [--seed 0] [--out out/eval]

Simulates the BU-3DFE twin (face area, vertices 0-9408), trains every method
of ``facetensor_lab.evaluation.METHODS`` on the first ``--train`` subjects and,
given only each remaining subject's neutral face, predicts its expressions at
each intensity. Writes under ``--out``:

    table.md, table.csv   mean and 95th-percentile per-vertex error (mm), per
                          method x expression x level, plus an overall row per method
    errors.png            mean error against level, one panel per expression
    asm_modes.csv         how much of each leading ASM mode the expression explains
    real.md, real.csv     the real face-poses person: every method predicting their expressions
                          from their registered neutral, and their expressions against the
                          simulated level 4 (skipped, with a message, without the data; --no-real)
    controls_symmetry.md  each control's mirror asymmetry (--no-symmetry)
    fig4_smile_33_vs_43.png, fig5_caricature.png, fig6_asm_modes.png,
    fig8_neutral_anger.png, fig9_surprise_sadness.png
                          Blender renders (full heads) like the paper's figures 4-9
                          (skip with --no-render)

The protocol and what the numbers say: docs/evaluation.md.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path[:0] = [os.path.join(ROOT, "addon"), os.path.join(ROOT, "lab")]

from facetensor.data import facs  # noqa: E402
from facetensor_lab import evaluation as ev  # noqa: E402

FACE_AREA = "face"
ASM_SDS = (-3.0, -1.5, 0.0, 1.5, 3.0)
ASM_STRIP_MODES = 3


def parse(argv=None):
    ap = argparse.ArgumentParser(
        prog="scripts/eval.py", description=__doc__.split("\n\n")[0] + " Writes tables, a plot and renders.")
    ap.add_argument("--subjects", type=int, default=100, help="simulated subjects in all (default 100)")
    ap.add_argument("--train", type=int, default=80,
                    help="the first N subjects train, the rest are tested (default 80)")
    ap.add_argument("--seed", type=int, default=0, help="the simulation's seed (default 0)")
    ap.add_argument("--out", default=os.path.join(ROOT, "out", "eval"), help="output folder (default out/eval)")
    ap.add_argument("--expressions", nargs="+", default=None, metavar="CODE",
                    help="emotions to evaluate, codes or names (default: all six)")
    ap.add_argument("--methods", nargs="+", default=None, metavar="NAME",
                    help=f"methods to run (default: all of {', '.join(ev.METHODS)})")
    ap.add_argument("--ict", default=None, help="ICT Face Model folder (default: $FACETENSOR_ICT)")
    ap.add_argument("--no-plot", action="store_true", help="skip errors.png (needs matplotlib)")
    ap.add_argument("--no-render", action="store_true", help="skip the Blender renders")
    ap.add_argument("--blender", default=os.environ.get("BLENDER", "blender"),
                    help="Blender binary (default $BLENDER or blender)")
    ap.add_argument("--data", default=None,
                    help="shared data folder with expressions/face-poses (default: $FACETENSOR_DATA, "
                         "else ../shared/data beside the checkout)")
    ap.add_argument("--no-real", action="store_true", help="skip the real-face section (face-poses)")
    ap.add_argument("--no-symmetry", action="store_true", help="skip the controls' mirror asymmetry table")
    ap.add_argument("--samples", type=int, default=24, help="Cycles samples per tile (default 24)")
    ap.add_argument("--size", type=int, default=360, help="tile height in pixels (default 360)")
    args = ap.parse_args(argv)
    if args.subjects < 3:
        ap.error(f"--subjects must be at least 3, got {args.subjects}")
    if not 2 <= args.train < args.subjects:
        ap.error(f"--train must be between 2 and --subjects - 1 ({args.subjects - 1}), got {args.train}")
    if args.seed < 0:
        ap.error(f"--seed must be non-negative, got {args.seed}")
    if args.methods:
        unknown = [m for m in args.methods if m not in ev.METHODS]
        if unknown:
            ap.error(f"unknown methods {unknown}; known: {', '.join(ev.METHODS)}")
    return args


def say(text):
    print(f"eval: {text}", flush=True)


def table_stage(ict, args, timings):
    from facetensor_lab.simulate import simulate

    t0 = time.perf_counter()
    codes = facs.EMOTIONS if args.expressions is None else ev.expression_codes(args.expressions)
    data = simulate(ict, args.subjects, args.seed, expressions=[c for c in facs.EMOTIONS if c in codes],
                    crop=FACE_AREA)
    timings["simulate (face area)"] = time.perf_counter() - t0
    say(f"simulated {data.n_faces} faces of {len(data.subjects)} subjects, {data.n_vertices} vertices "
        f"(face area; SIMULATED from the ICT model) in {timings['simulate (face area)']:.1f} s")
    train, test = ev.split_subjects(data.subject, args.train)
    t0 = time.perf_counter()
    result = ev.evaluate(data, train, test, emotions=codes, methods=args.methods,
                         progress=lambda s: say(s))
    timings["fit + predict"] = time.perf_counter() - t0
    return data, result


def write_tables(result, args):
    note = ("The faces are **SIMULATED** from the ICT Face Model Light (docs/simulated-dataset.md), "
            f"not scans: {args.subjects} subjects, seed {args.seed}.")
    md, csv_path = os.path.join(args.out, "table.md"), os.path.join(args.out, "table.csv")
    ev.write_markdown(result, md, notes=["", note])
    ev.write_csv(result, csv_path)
    written = [md, csv_path]
    if not args.no_plot:
        try:
            png = os.path.join(args.out, "errors.png")
            ev.plot_errors(result, png)
            written.append(png)
        except ImportError:
            say("matplotlib is missing, no errors.png: run `bash scripts/install_deps.sh` "
                "(or pass --no-plot)")
            raise SystemExit(1) from None
    return written


def real_stage(ict, data, result, args, timings):
    """The face-poses person (real): every method, trained on the simulated training subjects,
    predicts their expressions from their registered neutral; and their expressions' size,
    symmetry and spread beside the simulated set's level 4. None when the data are absent."""
    from facetensor.data.mirror import ict_mirror_map
    from facetensor_lab import face_poses as fp
    from facetensor_lab import realism

    folder = fp.find_face_poses(args.data)
    if folder is None:
        where = args.data or f"{fp.data_root()} (${fp.DATA_ENV}, default ../shared/data beside the checkout)"
        say(f"real-face section skipped: no expressions/face-poses/{fp.NPZ} under {where} "
            "(set FACETENSOR_DATA or pass --data)")
        return []
    t0 = time.perf_counter()
    poses = fp.register_face_poses(ict, folder, cache=os.path.join(ROOT, "out", "face-poses", "registered.npz"),
                                   progress=say)
    timings["face-poses registration (or cache)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    methods = args.methods if args.methods is None or "no-change" in args.methods else ["no-change", *args.methods]
    real = ev.evaluate_real(data, result.train_subjects, poses, methods=methods, progress=say)
    timings["real face: fit + predict"] = time.perf_counter() - t0
    mirror = ict_mirror_map(ict)
    labels = realism.region_labels(ict.neutral.vertices[:poses.faces.shape[1]])
    real_stats = [realism.expression_stats(n, poses.expression(n) - poses.neutral, poses.covered, mirror, labels)
                  for n in poses.expressions]
    sim_stats = []
    for code in result.emotions:
        per = []
        for s in result.train_subjects:
            expression = data.vertices[data.select(code, level=4, subjects=s)[0]].astype(np.float64)
            neutral = data.vertices[data.select(facs.NEUTRAL, subjects=s)[0]]
            per.append(realism.expression_stats(code, expression - neutral, poses.covered, mirror, labels))
        sim_stats.append(realism.mean_stats(f"simulated {facs.expression_name(code)} level 4", per))
    cite = ("Real data: face-poses (Sumner & Popović, *Deformation Transfer for Triangle Meshes*, ACM TOG 23(3), "
            "2004; scans by Vlasic, Brand, Pfister & Popović, *Multilinear Models for Facial Synthesis*, "
            "SIGGRAPH 2004 sketch), one person, registered once onto the ICT face area and carried through "
            f"the poses by the set's own correspondence (facetensor_lab.face_poses); {real.n_covered} template "
            f"vertices lie on the real mask and are measured; registration scale {real.scale:.3f}.")
    text = ["# Real face: the face-poses person", "", cite, "",
            f"## Predicting the real expressions from the real neutral (mean / p95 mm, level {real.level})", "",
            "Trained on the simulated training subjects. Bold: better than the unchanged neutral.", "",
            ev.real_markdown(real, poses), "",
            "## The real expressions against the simulated set's level 4", "",
            "Displacement from the neutral over the covered vertices (mm), mirror asymmetry "
            "(mean |d - mirror(d)|; 0 symmetric, 2x the mean for a one-sided motion) and the share of the "
            "motion per region (%).", "",
            *realism.table_header(), *[r.row() for r in real_stats], *[r.row() for r in sim_stats], ""]
    path = os.path.join(args.out, "real.md")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(text))
    csv_path = os.path.join(args.out, "real.csv")
    with open(csv_path, "w", encoding="utf-8") as fh:
        fh.write("method,expression,emotion,mean_mm,p95_mm,no_change_mean_mm,no_change_p95_mm\n")
        for r in real.rows:
            fh.write(f"{r.method},{r.expression},{r.emotion},{r.mean_mm:.4f},{r.p95_mm:.4f},"
                     f"{r.no_change_mean_mm:.4f},{r.no_change_p95_mm:.4f}\n")
    say("real face (face-poses), mean / p95 mm:")
    print(ev.real_markdown(real, poses), flush=True)
    return [path, csv_path]


def symmetry_stage(ict, data, result, args, timings, n_subjects=30):
    """Each control's mirror asymmetry at t = 1, on the first ``n_subjects`` training subjects."""
    from facetensor.data.mirror import ict_mirror_map

    t0 = time.perf_counter()
    train = result.train_subjects[:n_subjects]
    rows = ev.control_symmetry(data, train, ict_mirror_map(ict), emotions=result.emotions)
    timings["controls' symmetry"] = time.perf_counter() - t0
    lines = [f"# Mirror asymmetry of the controls ({len(train)} simulated training subjects, face area)", "",
             "| control (t = 1) | mirror asymmetry (mm) | mean displacement (mm) | asymmetry / displacement |",
             "|---|---|---|---|"]
    lines += [f"| {r.control} | {r.asymmetry_mm:.3f} | {r.mean_mm:.3f} | {r.asymmetry_mm / r.mean_mm:.2f} |"
              for r in rows]
    path = os.path.join(args.out, "controls_symmetry.md")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("\n".join(lines) + "\n")
    say("mirror asymmetry of the controls:")
    print("\n".join(lines[2:]), flush=True)
    return [path]


def asm_stage(full, train, args):
    """The ASM of the training subjects' full heads (all expressions): its mode walks for
    figure 6 and how much of each mode the expression explains."""
    from facetensor.model.asm import fit_asm

    idx = full.select(subjects=list(train))
    asm = fit_asm(full.vertices[idx], energy=0.98, source="evaluation training set (SIMULATED)")
    groups = ev.mode_grouping(asm, full.subset(idx), n_modes=5)
    path = os.path.join(args.out, "asm_modes.csv")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write("mode,explained,by_expression,by_subject\n")
        for g in groups:
            fh.write(f"{g.mode + 1},{g.explained:.4f},{g.by_expression:.4f},{g.by_subject:.4f}\n")
    walks = np.stack([asm.mode_walk(i, ASM_SDS) for i in range(min(ASM_STRIP_MODES, asm.modes.shape[0]))])
    return asm, groups, walks, path


def tensor_strips(full, train, test):
    """Full-head tensor model of the training subjects: neutral -> anger on an unseen
    subject's neutral, and surprise -> sadness from the training surprise mean."""
    from facetensor.model.tensor import fit_tensor

    idx = full.select(subjects=list(train))
    m = fit_tensor(full.vertices[idx], full.subject[idx], full.expression[idx], full.level[idx],
                   pairs=[(facs.NEUTRAL, "AN"), ("SU", "SA")], class_names=facs.EXPRESSIONS,
                   source="evaluation training set (SIMULATED)")
    anger = m.pair("neutral", "anger")
    lo, hi = anger.control_range
    t_anger = np.array([lo, 0.0, 0.5, 1.0, (1.0 + hi) / 2, hi])
    base = full.vertices[full.select(facs.NEUTRAL, subjects=test[0])[0]]
    strip_anger = anger.synthesise(base, t_anger)
    frown = m.pair("surprise", "sadness")
    lo, hi = frown.control_range
    t_frown = np.array([0.0, 0.25, 0.5, 0.75, 1.0, hi])
    surprise_mean = full.vertices[full.select("SU", subjects=list(train))].astype(np.float64).mean(0)
    strip_frown = frown.synthesise(surprise_mean.astype(np.float32), t_frown)
    info = {
        "neutral_anger": {"base": f"unseen subject {test[0]}'s neutral", "t": t_anger.tolist(),
                          "control_range": list(anger.control_range),
                          "levels_at": [m.level_position("neutral", "anger", l) for l in m.levels]},
        "surprise_sadness": {"base": "mean of the training subjects' surprise faces (all levels)",
                             "t": t_frown.tolist(), "control_range": list(frown.control_range),
                             "base_projects_to": float(frown.project(surprise_mean)[0])},
    }
    return strip_anger, strip_frown, info


LANDMARK_TS = (0.0, 0.25, 0.5, 0.75, 1.0)
CARICATURE_TS = (1.0, 1.5, 2.0)


def landmark_strips(full, train, test):
    """The paper's figures 4 and 5 on full heads: the training subjects' mean smile
    (happiness level 4) moved onto an unseen neutral through 33 and through 43
    landmarks at rising t; and the true smile beside caricatures (t > 1)."""
    from facetensor.synthesise.landmark_transfer import LandmarkTransfer

    src_ne = full.vertices[full.select(facs.NEUTRAL, subjects=list(train))].astype(np.float64).mean(0)
    src_ha = full.vertices[full.select("HA", level=4, subjects=list(train))].astype(np.float64).mean(0)
    base = full.vertices[full.select(facs.NEUTRAL, subjects=test[0])[0]].astype(np.float64)
    rows, fields = [], {}
    for name in ("33", "43"):
        lt = LandmarkTransfer(base, name)
        fields[name] = lt.field(src_ne, src_ha)
        rows.append(np.stack([lt.synthesise(fields[name], t) for t in LANDMARK_TS]))
    lt = LandmarkTransfer(base, "43")
    truth = full.vertices[full.select("HA", level=4, subjects=test[0])[0]]
    caricature = np.stack([truth] + [lt.synthesise(fields["43"], t) for t in CARICATURE_TS])
    return np.concatenate(rows), caricature


def render_stage(ict, train, test, args, timings):
    from facetensor.io.mesh import write_mesh
    from facetensor_lab.simulate import simulate

    t0 = time.perf_counter()
    full = simulate(ict, args.subjects, args.seed, crop=None)
    timings["simulate (full heads)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    asm, groups, walks, asm_csv = asm_stage(full, train, args)
    timings["ASM fit (full heads)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    anger, frown, info = tensor_strips(full, train, test)
    timings["tensor fit (full heads)"] = time.perf_counter() - t0
    smiles, caricature = landmark_strips(full, train, test)
    del full

    rdir = os.path.join(args.out, "render")
    os.makedirs(rdir, exist_ok=True)
    template = os.path.join(rdir, "template.obj")
    write_mesh(template, ict.neutral)  # the full-head topology with the ICT UVs
    k = walks.shape[0]
    strips = {
        "fig6_asm_modes": (walks.reshape(-1, *walks.shape[2:]), (k, len(ASM_SDS)),
                           [f"mode {i + 1} {s:+g} sd" for i in range(k) for s in ASM_SDS]),
        "fig8_neutral_anger": (anger, (1, len(anger)), [f"anger t={t:.2f}" for t in info["neutral_anger"]["t"]]),
        "fig9_surprise_sadness": (frown, (1, len(frown)),
                                  [f"surprise->sadness t={t:.2f}" for t in info["surprise_sadness"]["t"]]),
        "fig4_smile_33_vs_43": (smiles, (2, len(LANDMARK_TS)),
                                [f"{n} landmarks t={t:g}" for n in (33, 43) for t in LANDMARK_TS]),
        "fig5_caricature": (caricature, (1, len(caricature)),
                            ["true smile"] + [f"43 landmarks t={t:g}" for t in CARICATURE_TS]),
    }
    faces = os.path.join(rdir, "faces.npz")
    arrays = {"names": np.array(list(strips))}
    for name, (v, grid, labels) in strips.items():
        arrays[f"{name}__faces"] = np.ascontiguousarray(v, np.float32)
        arrays[f"{name}__grid"] = np.array(grid, np.int64)
        arrays[f"{name}__labels"] = np.array(labels)
    np.savez(faces, **arrays)
    info["asm"] = {"modes": int(asm.modes.shape[0]), "sds": list(ASM_SDS),
                   "explained": [float(x) for x in asm.explained[:k]]}
    with open(os.path.join(rdir, "strips.json"), "w", encoding="utf-8") as fh:
        json.dump(info, fh, indent=2)
        fh.write("\n")

    t0 = time.perf_counter()
    tmp = tempfile.mkdtemp(prefix="facetensor-eval-")
    # Throw-away user folders, as `make demo` does. Blender's embedded Python finds its
    # standard library from the first python3 on PATH: drop this interpreter's own bin
    # folder (a pyenv or venv Python puts it first), or Blender's Python (system 3.11,
    # Debian's numpy) would start on this one's library.
    own_bin = os.path.abspath(os.path.join(sys.prefix, "bin"))
    path = os.pathsep.join(p for p in os.environ.get("PATH", "").split(os.pathsep)
                           if p and os.path.abspath(p) != own_bin)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}
    env.update(PATH=path, BLENDER_USER_CONFIG=os.path.join(tmp, "config"),
               BLENDER_USER_SCRIPTS=os.path.join(tmp, "scripts"),
               BLENDER_USER_EXTENSIONS=os.path.join(tmp, "extensions"))
    cmd = [args.blender, "-b", "--factory-startup", "--python-exit-code", "1",
           "--python", os.path.join(HERE, "eval_renders_blender.py"), "--",
           "--faces", faces, "--template", template, "--out", args.out,
           "--samples", str(args.samples), "--size", str(args.size)]
    say("rendering in Blender: " + " ".join(cmd[:2] + ["..."]))
    try:
        proc = subprocess.run(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    except FileNotFoundError:
        raise SystemExit(f"eval: no Blender at {args.blender!r} (pass --blender, or --no-render)") from None
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    for line in proc.stdout.splitlines():
        if line.startswith("eval_renders:"):
            print("  " + line, flush=True)
    if proc.returncode != 0:
        tail = "\n".join(proc.stdout.splitlines()[-25:])
        raise SystemExit(f"eval: Blender failed (exit {proc.returncode}):\n{tail}")
    timings["Blender renders"] = time.perf_counter() - t0
    pngs = [os.path.join(args.out, f"{name}.png") for name in strips]
    return groups, asm_csv, info, pngs


def main(argv=None):
    args = parse(argv)
    args.out = os.path.abspath(args.out)
    os.makedirs(args.out, exist_ok=True)
    start = time.perf_counter()
    timings = {}
    from facetensor.data.ict import load_ict
    ict = load_ict(args.ict)

    data, result = table_stage(ict, args, timings)
    written = write_tables(result, args)
    say(f"trained on {len(result.train_subjects)} subjects, tested on {len(result.test_subjects)} unseen subjects "
        f"({result.test_subjects[0]}..{result.test_subjects[-1]}), {result.n_vertices} face-area vertices:")
    print(ev.overall_markdown(result), flush=True)
    findings = ev.landmark_findings(data, result.train_subjects, result.test_subjects)
    lines = ["| method | smile amplitude (predicted / true, mouth corners and cheeks) | nose error (mm) "
             "| nose error of the neutral itself (mm) |", "|---|---|---|---|"]
    lines += [f"| {ev.METHODS[f.method].label} | {f.smile_amplitude:.2f} | {f.nose_error_mm:.3f} | "
              f"{f.nose_no_change_mm:.3f} |" for f in findings]
    findings_path = os.path.join(args.out, "landmark_findings.md")
    with open(findings_path, "w", encoding="utf-8") as fh:
        fh.write("Happiness level 4 on the unseen subjects (SIMULATED data; face area).\n\n" + "\n".join(lines) + "\n")
    say("the paper's landmark remarks, happiness level 4:")
    print("\n".join(lines), flush=True)
    written.append(findings_path)
    if not args.no_real:
        written += real_stage(ict, data, result, args, timings)
    if not args.no_symmetry:
        written += symmetry_stage(ict, data, result, args, timings)
    del data

    if not args.no_render:
        groups, asm_csv, info, pngs = render_stage(ict, result.train_subjects, result.test_subjects, args, timings)
        say("ASM modes of the training faces (full heads): share of each mode's variance explained by")
        for g in groups:
            print(f"  mode {g.mode + 1} ({g.explained * 100:4.1f}% of all variance): expression x level "
                  f"{g.by_expression * 100:4.1f}%, subject {g.by_subject * 100:4.1f}%")
        written += [asm_csv, *pngs]

    for k, v in timings.items():
        say(f"{k}: {v:.1f} s")
    say(f"done in {time.perf_counter() - start:.0f} s; wrote:")
    for p in written:
        print("  " + os.path.relpath(p, os.getcwd()))
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except (OSError, ValueError) as e:
        print(f"eval: error: {e}", file=sys.stderr)
        sys.exit(1)
