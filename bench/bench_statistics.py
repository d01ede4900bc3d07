"""The statistical core at BU-3DFE size (issue 3, "Speed"): ours vs scikit-learn + TensorLy.

Data: the simulated set, 100 subjects x (neutral + 6 emotions x 4 levels) = 2,500 faces
of the face area (9,409 vertices, 28,227 coordinates), float32 in cm, plus seeded
Gaussian noise of 0.01 cm per coordinate. The simulation is noise-free and low-rank
(about 125 modes), which would flatter every method; with the noise the data matrix
has full rank (2,499 modes after centring), like real scans.

Ours: one shared PCA (``asm.fit_pca``) + multi-class mLDA (``fit_discriminant``, 7
expression classes) + the full tensor model (``fit_tensor``: HOSVD, 21 pairwise
mLDA directions, the personalisation prior), and the same without sharing the PCA.
Peers, on the same matrix (as float64): ``PCA(svd_solver='full')`` then
``LinearDiscriminantAnalysis(solver='eigen', shrinkage='auto')`` on the PCA scores
(7 classes), and TensorLy's HOSVD (``tucker(..., n_iter_max=0)``) of the subjects x
expressions x levels x coordinates tensor (the neutral at every level, as ours), with
ranks matching ours: full subject, expression and level ranks, and our points-mode rank
for the coordinates (a full coordinates rank, 28,227, would need a 6.4 GB factor).

Each method runs in its own subprocess; its peak resident memory (VmHWM, reset once its
inputs are loaded) is printed against the float64 data matrix (2,500 x 28,227 x 8 B).
Synthesis from a model: medians over many calls, after the one-off costs, which are
printed too.

    env -u OPENBLAS_CORETYPE -u OPENBLAS_L2_SIZE PYTHONPATH=addon:lab python3 bench/bench_statistics.py
        [--repeat 3] [--peer-repeat 1] [--no-peers]
"""
import argparse
import gc
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
NOISE_CM = 0.01
SEED = 3
POINTS_ENERGY = 0.99999  # fit_tensor's default
TOTAL_TARGET_S = 15.0
RATIO_TARGET = 5.0
MEMORY_FACTOR = 3.0
SYNTH_TARGET_MS = 1.0


# --- the child side: one method, its times and its peak memory ------------------------

def memory_mb():
    """(VmRSS, VmHWM) of this process in MB (10^6 bytes)."""
    fields = {}
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith(("VmRSS", "VmHWM")):
                key, value = line.split(":")
                fields[key] = int(value.split()[0]) * 1024 / 1e6  # the kernel's kB are KiB
    return fields["VmRSS"], fields["VmHWM"]


def reset_peak():
    """Start VmHWM afresh (Linux: "5" > /proc/self/clear_refs); False where that is refused."""
    try:
        with open("/proc/self/clear_refs", "w") as f:
            f.write("5")
        return True
    except OSError:
        return False


def load(folder):
    f = np.load(os.path.join(folder, "labels.npz"))
    return np.load(os.path.join(folder, "faces.npy")), f["subject"], f["expression"], f["level"]


def tensor_of(X, subject, expression, level):
    """subjects x expressions (neutral first) x levels x coordinates, the neutral at every level."""
    from facetensor.data import facs

    subjects = list(dict.fromkeys(subject))
    codes = [facs.NEUTRAL] + [c for c in facs.EMOTIONS if c in set(expression)]
    levels = sorted(set(level[expression != facs.NEUTRAL]))
    index = {(s, e, int(l)): i for i, (s, e, l) in enumerate(zip(subject, expression, level, strict=False))}
    T = np.empty((len(subjects), len(codes), len(levels), X.shape[1]))
    for i, s in enumerate(subjects):
        for j, e in enumerate(codes):
            for k, l in enumerate(levels):
                T[i, j, k] = X[index[(s, e, 0 if e == facs.NEUTRAL else int(l))]]
    return T


def child(method, folder, repeat, extra):
    V, subject, expression, level = load(folder)
    N = len(V)
    out = {"method": method, "times": [], "stages": {}}

    if method in ("ours", "ours-separate"):
        from facetensor.data import facs
        from facetensor.model.asm import fit_pca
        from facetensor.model.discriminant import fit_discriminant
        from facetensor.model.tensor import fit_tensor

        def run():
            t0 = time.perf_counter()
            if method == "ours":
                pca = fit_pca(V, component_energy=POINTS_ENERGY)
                t1 = time.perf_counter()
                disc = fit_discriminant(V, expression, pca=pca)
                t2 = time.perf_counter()
                model = fit_tensor(V, subject, expression, level, class_names=facs.EXPRESSIONS,
                                   points_energy=POINTS_ENERGY, pca=pca)
            else:
                t1 = t0
                disc = fit_discriminant(V, expression)
                t2 = time.perf_counter()
                model = fit_tensor(V, subject, expression, level, class_names=facs.EXPRESSIONS,
                                   points_energy=POINTS_ENERGY)
            t3 = time.perf_counter()
            for name, t in (("fit_pca", t1 - t0), ("fit_discriminant", t2 - t1), ("fit_tensor", t3 - t2)):
                out["stages"].setdefault(name, []).append(t)
            return disc, model
    elif method == "sklearn":
        from sklearn.decomposition import PCA
        from sklearn.discriminant_analysis import LinearDiscriminantAnalysis

        X = V.reshape(N, -1).astype(np.float64)
        del V

        def run():
            t0 = time.perf_counter()
            Y = PCA(svd_solver="full").fit_transform(X)
            t1 = time.perf_counter()
            LinearDiscriminantAnalysis(solver="eigen", shrinkage="auto").fit(Y, expression)
            t2 = time.perf_counter()
            out["stages"].setdefault("PCA", []).append(t1 - t0)
            out["stages"].setdefault("LDA", []).append(t2 - t1)
    elif method == "tensorly":
        import tensorly
        from tensorly.decomposition import tucker

        T = tensor_of(V.reshape(N, -1), subject, expression, level)
        del V
        ranks = list(T.shape[:3]) + [int(extra)]
        out["ranks"] = ranks
        out["tensorly"] = tensorly.__version__

        def run():
            tucker(T, rank=ranks, n_iter_max=0)
    else:
        raise SystemExit(f"unknown method {method}")

    out["rss_before_mb"] = memory_mb()[0]
    out["peak_reset"] = reset_peak()
    peaks = []
    for _ in range(repeat):
        result = None  # each run's peak on its own, not on top of the last run's result
        gc.collect()
        reset_peak()
        start = time.perf_counter()
        result = run()
        out["times"].append(time.perf_counter() - start)
        peaks.append(memory_mb()[1])
    out["peak_mb"] = max(peaks)
    if method == "ours":
        disc, model = result
        out["n_modes"] = int(disc.n_modes)
        out["points_rank"] = int(model.components.shape[0])
        out["relative_error"] = model.relative_error
        model.save(os.path.join(folder, "tensor_model.npz"))
    print(json.dumps(out))


def synth_child(folder, calls):
    """Synthesis from the saved tensor model: one-off costs, then medians over many calls."""
    from facetensor.data import facs
    from facetensor.model.tensor import TensorModel

    V, subject, expression, level = load(folder)
    model = TensorModel.load(os.path.join(folder, "tensor_model.npz"))
    rng = np.random.default_rng(0)
    names = list(model.classes)
    neutrals = V[expression == facs.NEUTRAL].astype(np.float64)
    res = {}

    def per_call(fn, args):
        times = []
        for a in args:
            t = time.perf_counter_ns()
            fn(*a)
            times.append(time.perf_counter_ns() - t)
        return statistics.median(times) / 1e6, max(times) / 1e6

    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    res["pair_first"] = per_call(model.pair, pairs)  # each direction taken to vertex space once
    ordered = [(names[i], names[j]) for i, j in rng.integers(0, len(names), (calls, 2)) if i != j]
    res["pair"] = per_call(model.pair, ordered)
    happy = model.pair(model.neutral, names[4])
    base = neutrals[0].astype(np.float32)
    res["synthesise"] = per_call(happy.synthesise, [(base, t) for t in rng.uniform(-1, 2, calls)])
    res["pair_synthesise"] = per_call(lambda a, b, t: model.pair(a, b).synthesise(base, t),
                                      [(a, b, t) for (a, b), t in
                                       zip(ordered, rng.uniform(-1, 2, calls), strict=False)])
    people = []
    res["personalise"] = per_call(lambda x: people.append(model.personalise(x)), [(x,) for x in neutrals[:20]])
    res["expression_first"] = per_call(lambda p, e: p.expression(e, 2.5),
                                       [(p, e) for p in people[:3] for e in names[1:]])
    res["expression"] = per_call(lambda p, e, t: p.expression(e, t),
                                 [(people[int(rng.integers(3))], names[int(rng.integers(1, len(names)))], t)
                                  for t in rng.uniform(0, 5, calls)])
    print(json.dumps({"method": "synth", "vertices": model.vertex_count, "calls": calls, **res}))


# --- the parent side: data, subprocesses, the report -----------------------------------

def spawn(method, folder, repeat, extra="", calls=0):
    cmd = [sys.executable, os.path.abspath(__file__), "--child", method, "--data", folder,
           "--repeat", str(repeat), "--extra", str(extra), "--calls", str(calls)]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode:
        sys.stderr.write(proc.stderr[-3000:])
        raise SystemExit(f"{method} failed (exit {proc.returncode})")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def make_data(folder):
    from common import ict_folder

    from facetensor.data.ict import load_ict
    from facetensor.model.asm import fit_pca
    from facetensor_lab.simulate import simulate

    faces = simulate(load_ict(ict_folder()), n_subjects=100, crop="face")
    V = faces.vertices
    clean_modes = fit_pca(V, component_energy=0).variances.size
    rng = np.random.default_rng(SEED)
    V = V + (NOISE_CM * rng.standard_normal(V.shape, dtype=np.float32))
    np.save(os.path.join(folder, "faces.npy"), V)
    np.savez(os.path.join(folder, "labels.npz"), subject=faces.subject, expression=faces.expression,
             level=faces.level)
    return V.shape, clean_modes


def median(xs):
    return statistics.median(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="runs of ours (median); default 3")
    ap.add_argument("--peer-repeat", type=int, default=1, help="runs of each peer; default 1 (about 50 s and 90 s)")
    ap.add_argument("--no-peers", action="store_true")
    ap.add_argument("--calls", type=int, default=2000, help="synthesis calls per figure")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--data", help=argparse.SUPPRESS)
    ap.add_argument("--extra", default="", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child == "synth":
        return synth_child(args.data, args.calls)
    if args.child:
        return child(args.child, args.data, args.repeat, args.extra)

    folder = tempfile.mkdtemp(prefix="facetensor-bench-")
    try:
        shape, clean_modes = make_data(folder)
        N, n, _ = shape
        data_mb = N * n * 3 * 8 / 1e6
        print(f"data: {N} faces x {n} vertices ({n * 3} coordinates), simulated + {NOISE_CM} cm noise "
              f"(seed {SEED}); PCA modes {clean_modes} without the noise", flush=True)
        ours = spawn("ours", folder, args.repeat)
        print(f"data matrix rank with the noise: {ours['n_modes']} PCA modes (of at most {N - 1}); "
              f"points-mode rank {ours['points_rank']} at energy {POINTS_ENERGY}", flush=True)
        separate = spawn("ours-separate", folder, 1)
        peers = {}
        if not args.no_peers:
            try:
                import sklearn  # noqa: F401
                import tensorly  # noqa: F401
            except ImportError:
                print("scikit-learn or TensorLy not installed: `make bench` installs them")
            else:
                peers["sklearn"] = spawn("sklearn", folder, args.peer_repeat)
                peers["tensorly"] = spawn("tensorly", folder, args.peer_repeat, ours["points_rank"])
        synth = spawn("synth", folder, 1, calls=args.calls)
    finally:
        shutil.rmtree(folder, ignore_errors=True)

    t_ours = median(ours["times"])
    stages = ", ".join(f"{k} {median(v) * 1e3:,.0f} ms" for k, v in ours["stages"].items())
    met = "met" if t_ours < TOTAL_TARGET_S else "NOT met"
    print(f"ours, shared PCA + mLDA + tensor model: {t_ours * 1e3:,.0f} ms (median of {len(ours['times'])}; "
          f"{stages}) (target < {TOTAL_TARGET_S * 1e3:,.0f} ms: {met})")
    print(f"ours, each fit with its own PCA: {median(separate['times']) * 1e3:,.0f} ms "
          f"(1 run; " + ", ".join(f"{k} {median(v) * 1e3:,.0f} ms" for k, v in separate["stages"].items()
                                  if k != "fit_pca") + ")")
    if peers:
        sk, tl = peers["sklearn"], peers["tensorly"]
        t_sk, t_tl = median(sk["times"]), median(tl["times"])
        t_peer = t_sk + t_tl
        ratio = t_peer / t_ours
        print(f"scikit-learn PCA(full) + LDA(eigen, shrinkage='auto'): {t_sk * 1e3:,.0f} ms "
              f"(PCA {median(sk['stages']['PCA']) * 1e3:,.0f} ms, LDA {median(sk['stages']['LDA']) * 1e3:,.0f} ms; "
              f"{len(sk['times'])} run)")
        print(f"TensorLy {tl['tensorly']} tucker(n_iter_max=0), ranks {tl['ranks']}: {t_tl * 1e3:,.0f} ms "
              f"({len(tl['times'])} run)")
        print(f"peers together: {t_peer * 1e3:,.0f} ms; ratio {ratio:.1f}x against ours "
              f"(target >= {RATIO_TARGET:.0f}x: {'met' if ratio >= RATIO_TARGET else 'NOT met'}); "
              f"scikit-learn alone {t_sk / t_ours:.1f}x, TensorLy alone {t_tl / t_ours:.1f}x")
    limit = MEMORY_FACTOR * data_mb
    rows = [("ours", ours), ("ours, separate PCAs", separate)] + list(peers.items())
    print(f"float64 data matrix: {data_mb:,.0f} MB; peak memory limit {MEMORY_FACTOR:.0f}x = {limit:,.0f} MB")
    for name, r in rows:
        note = "" if r["peak_reset"] else " (peak not reset: includes loading)"
        verdict = f"{'met' if r['peak_mb'] <= limit else 'NOT met'}" if name.startswith("ours") else "peer"
        print(f"peak RSS: {name} {r['peak_mb']:,.0f} MB = {r['peak_mb'] / data_mb:.2f}x the data matrix "
              f"(inputs and interpreter before it: {r['rss_before_mb']:,.0f} MB){note}: {verdict}")
    s = synth
    print(f"synthesis, {s['vertices']:,} vertices, median of {s['calls']:,} calls each "
          f"(target < {SYNTH_TARGET_MS:.0f} ms):")
    for key, label in [("synthesise", "TwoClassModel.synthesise(base, t)"),
                       ("pair", "TensorModel.pair(a, b), after its first call"),
                       ("pair_synthesise", "TensorModel.pair(a, b).synthesise(base, t)"),
                       ("expression", "Personalised.expression(name, t), after its first call per expression")]:
        med, worst = s[key]
        print(f"  {label}: {med:.3f} ms (slowest {worst:.2f} ms; {'met' if med < SYNTH_TARGET_MS else 'NOT met'})")
    for key, label in [("pair_first", "first pair(a, b) of each of the 21 directions (to vertex space once)"),
                       ("personalise", "TensorModel.personalise(neutral)"),
                       ("expression_first", "first expression(name, t) per expression (its level knots once)")]:
        med, worst = s[key]
        print(f"  one-off, {label}: {med:.1f} ms median (slowest {worst:.1f} ms)")


if __name__ == "__main__":
    sys.path.insert(0, HERE)
    main()
