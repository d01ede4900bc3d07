"""Non-rigid registration of the 9,409-vertex ICT face template onto a simulated scan of
about 29,000 vertices (the issue's figure: under 3 s on one core; at least 30x faster than
trimesh.registration.nricp_amberg on the same pair, at equal or lower error).

One core: OPENBLAS_NUM_THREADS=1 is set below before numpy and facetensor are imported
(our factorisation is CHOLMOD on OpenBLAS), and ours runs with threads=1. trimesh's
solver (scipy's spsolve, SuperLU) and its rtree queries are single-threaded as well.

The pair: a random ICT identity with a smile (mouthSmile_L/R 0.7, jawOpen 0.3) on the
face template, turned into a SIMULATED scan by simulate_scan(..., "holes_noise", seed=4)
(holes, noise, resampled to about 29k vertices; ground-truth correspondence for the
template vertices that survive). The source is the template rigidly aligned to the
scan by similarity Procrustes on the visible ibug68 landmarks.

Ours: facetensor._native.register.nonrigid_icp (Amberg 2007 optimal-step NICP) from that rigid
start with the landmark term and the default stage schedule
_native.register.default_nonrigid_stages() (and a short one: the same 8 stiffnesses, 3 iterations each);
the time includes building the scan's Surface. Its solver is the default, iterative one
(conjugate gradients preconditioned by the per-component systems, CHOLMOD).
Peer: trimesh.registration.nricp_amberg, the same algorithm, from the same start with
the same landmarks: once with its default steps, once with a schedule like ours (our
stiffness values scaled to trimesh's edge-length-weighted, bounding-box-normalised
stiffness term, our landmark weights, normal weight 0.5, 5 iterations a stage). Each
peer run takes about half a minute, so each runs once; ours is the median of 5.
Error: distance to the ground-truth correspondence per template vertex (mm).

A second row: the full pipeline, register_scan (rigid ICP, the ICT shape-model fit,
then NICP from the model fit). The simulated scan lies in that shape model's span,
so its error is optimistic compared with a real scan.
"""
import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"  # one core; before numpy/facetensor load OpenBLAS

import time  # noqa: E402

import numpy as np  # noqa: E402
from common import median_time, report  # noqa: E402

from facetensor import _native  # noqa: E402
from facetensor.data import ict as ictmod  # noqa: E402
from facetensor.registration import RegistrationOptions, ict_template, register_scan  # noqa: E402
from facetensor.units import mm_summary  # noqa: E402
from facetensor_lab.scan_simulator import correspondence_error_mm, corruption_presets, simulate_scan  # noqa: E402

TARGET = 3.0  # s

model = ictmod.load_ict()
tmpl = ict_template(model)
n = tmpl.n_vertices
rng = np.random.default_rng(3)
V = model.compose(rng.normal(size=model.n_identity),
                  model.expression_vector({"mouthSmile_L": 0.7, "mouthSmile_R": 0.7, "jawOpen": 0.3}), n_vertices=n)
scan = simulate_scan(tmpl.mesh.with_vertices(V), corruption_presets()["holes_noise"], seed=4)
lm = tmpl.landmarks["ibug68"]
has = np.isfinite(scan.template_truth[lm, 0])
lm_idx = lm[has]
lm_pts = scan.template_truth[lm_idx]
P = _native.register.procrustes(tmpl.mesh.vertices[lm_idx], lm_pts, True)
start = P.transform.apply(tmpl.mesh.vertices)  # rigidly aligned template, scan frame (cm)
T = tmpl.triangles()
scan_V, scan_T = scan.mesh.vertices, scan.mesh.triangles()
n_scan = len(scan_V)


def errors(vertices):
    return mm_summary(correspondence_error_mm(vertices, scan)[0])


def fmt(e):
    return f"{e['mean']:.2f} / {e['p95']:.2f}"


e_start = errors(start)
print(f"template {n:,} vertices -> simulated scan {n_scan:,} vertices, {len(lm_idx)} landmarks; "
      f"rigid start error (mean / p95 mm) {fmt(e_start)} over {e_start['n']:,} vertices with truth")


DEFAULT = [(s.stiffness, s.landmark_weight, s.max_iterations) for s in _native.register.default_nonrigid_stages()]
SHORT = [(a, b, 3) for a, b, _ in DEFAULT]  # the same stiffnesses, 3 iterations each


def ours(stages=None):
    surf = _native.register.Surface(scan_V, scan_T)
    o = _native.register.NonrigidIcpOptions()
    o.stages = [_native.register.NonrigidStage(*s) for s in stages or []]
    o.rules.threads = 1
    return _native.register.nonrigid_icp(start, T, surf, lm_idx, lm_pts, o)


r = ours()  # also the warm-up
e_ours = errors(r.vertices)
t_ours = median_time(ours, repeat=5, warmup=0)
print(f"ours: {len(r.stages)} stages, {r.iterations} iterations, error (mean / p95 mm) {fmt(e_ours)}")
r_short = ours(SHORT)
e_short = errors(r_short.vertices)
t_short = median_time(lambda: ours(SHORT), repeat=5, warmup=0)
print(f"ours, short schedule (8 stages x 3 iterations): {r_short.iterations} iterations, "
      f"error (mean / p95 mm) {fmt(e_short)}, {t_short * 1e3:.0f} ms")

options = RegistrationOptions(units="cm")
reg = register_scan(scan.mesh, tmpl, scan.template_truth[lm], options)
e_pipe = errors(reg.vertices)
t_pipe = median_time(lambda: register_scan(scan.mesh, tmpl, scan.template_truth[lm], options), repeat=3, warmup=0)
print(f"pipeline: NICP {reg.report['nonrigid_icp']['iterations']} iterations after the model fit, "
      f"error (mean / p95 mm) {fmt(e_pipe)}")

peers = []  # (label, seconds, errors)
try:
    import trimesh
    import trimesh.registration as treg

    def peer(steps):
        # nricp_amberg normalises (overwrites) the source's and target's vertices: fresh meshes each run
        source = trimesh.Trimesh(start, T, process=False)
        target = trimesh.Trimesh(scan_V, scan_T, process=False)
        t0 = time.perf_counter()
        out = treg.nricp_amberg(source, target, source_landmarks=lm_idx, target_positions=lm_pts, steps=steps,
                                return_records=False, use_faces=True, use_vertex_normals=True)
        return time.perf_counter() - t0, errors(out)

    probe = trimesh.Trimesh(start, T, process=False)
    edge = probe.edges_unique_length.mean() / probe.scale  # trimesh weights each edge by 1/length, normalised
    like_ours = [[a * edge, b, 0.5, k] for a, b, k in DEFAULT]
    for label, steps in (("default steps", None), ("our schedule", like_ours)):
        seconds, e = peer(steps)
        peers.append((label, seconds, e))
        print(f"trimesh {trimesh.__version__} nricp_amberg, {label}: {seconds:.1f} s (1 run), "
              f"error (mean / p95 mm) {fmt(e)}", flush=True)
except ImportError as exc:
    print(f"trimesh's nricp_amberg needs trimesh, scipy and rtree ({exc}): `make bench` installs them")

name = f"non-rigid ICP, {n:,} -> {n_scan:,} vertices, one core"
if not peers:
    report(name, t_ours, target=TARGET)
for label, seconds, _ in peers:
    report(name, t_ours, seconds, f"trimesh nricp_amberg ({label})", target=TARGET)
report(f"pipeline register_scan with the ICT shape model (simulated scan in its span: optimistic), {n:,} -> "
       f"{n_scan:,} vertices", t_pipe)
for label, seconds, e in peers:  # every pairing: the ratio, and whether our error is no larger
    for mine, t, em in (("default", t_ours, e_ours), ("short", t_short, e_short)):
        lower = em["mean"] <= e["mean"] and em["p95"] <= e["p95"]
        print(f"ours ({mine}) vs trimesh ({label}): {seconds / t:.1f}x faster, error {fmt(em)} vs {fmt(e)} mm: "
              f"{'<= peer' if lower else 'HIGHER than peer'}"
              f"{'; 30x at <= error: met' if lower and seconds / t >= 30 else ''}")
if peers:
    best = min(peers, key=lambda p: p[2]["mean"])
    ok = e_ours["mean"] <= best[2]["mean"] and e_ours["p95"] <= best[2]["p95"]
    print(f"error mm (mean / p95): ours {fmt(e_ours)}; pipeline {fmt(e_pipe)}; "
          + "; ".join(f"trimesh {label} {fmt(e)}" for label, _, e in peers)
          + f"; ours <= best peer ({best[0]}): {'yes' if ok else 'NO'}")
    ratio = best[1] / t_ours
    print(f"at least 30x faster than trimesh at equal or lower error: "
          f"{'met' if ratio >= 30 and ok else 'not met'} ({ratio:.1f}x against its best-error run)")
else:
    print(f"error mm (mean / p95): ours {fmt(e_ours)}; pipeline {fmt(e_pipe)}")
