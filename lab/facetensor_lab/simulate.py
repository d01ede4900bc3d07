"""A simulated twin of BU-3DFE, composed from the ICT Face Model Light.

BU-3DFE (Yin et al. 2006) has 100 subjects, each scanned neutral and in six
emotions (anger AN, disgust DI, fear FE, happiness HA, sadness SA, surprise
SU) at four intensity levels: 1 + 6 x 4 = 25 faces per subject, 2,500 in all.
This module builds a data set with the same design from the ICT model:

- each subject is an ICT identity, weights w ~ N(0, 1) over its 100 modes;
- each subject performs each emotion with its own FACS action-unit weights,
  drawn around the emotion's prototype (``facs.EMOTION_PROTOTYPES``), with
  left/right asymmetry, and a per-level ramp for the intensities 1-4;
- how strongly and how asymmetrically a subject uses each action unit
  depends on its identity: a fixed (seeded) linear map of its first
  identity weights, plus a smaller idiosyncratic term.

The faces are SIMULATED: sums of the ICT model's shapes, which were built
from light-stage scans of real people, but no face here is a scan.  They are
perfectly registered (one topology, no pose, no noise, no holes).  Units are
the ICT's: centimetres.  The exact formula is in ``docs/simulated-dataset.md``
and in ``_style`` / ``_au_weights`` below.

The faces come as a ``facetensor.data.face_set.FaceSet`` (the add-on's container, which
also writes them and reads them back). Command line (``PYTHONPATH=addon:lab``)::

    python -m facetensor_lab simulate --out DIR [--subjects N] [--seed S]
        [--crop face|narrow] [--format ply|obj] [--ict PATH]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import replace
from pathlib import Path

import numpy as np

from facetensor.data import facs
from facetensor.data.face_set import (
    MANIFEST,
    PARAMS_JSON,
    WEIGHTS_NPZ,
    FaceSet,
    prepare_folder,
    write_index,
    write_meshes,
)
from facetensor.data.ict import REGIONS, ICTModel, load_ict

FORMAT_NAME = "facetensor-simulated-bu3dfe"
FORMAT_VERSION = 3  # 2: manifest.csv in the data-set schema; 3: expressions calibrated on a real person

SIMULATED_NOTE = (
    "SIMULATED data: every face is a linear combination of the ICT Face Model Light's "
    "identity and expression shapes (built by USC ICT from light-stage scans of real "
    "people), composed by facetensor_lab.simulate. No face is a real scan, and the "
    "dependence of expression style on identity is an assumption of the simulation.")

# --- the generator's constants (documented in docs/simulated-dataset.md) ------
STYLE_MODES = 10  # K: the first identity weights the style depends on
TAU_GAIN = 0.30  # sd of the identity-explained part of log AU gain
SIGMA_GAIN = 0.10  # sd of the idiosyncratic part of log AU gain
TAU_ASYM = 0.30  # sd of the identity-explained part of AU asymmetry
SIGMA_ASYM = 0.15  # sd of the idiosyncratic part of AU asymmetry
ASYM_MAX = 0.7  # asymmetry clipped to [-ASYM_MAX, ASYM_MAX]
SIGMA_EMOTION = 0.10  # sd of the per-(subject, emotion, AU) log-weight noise
SIGMA_RAMP = 0.25  # sd of the log of the subject's intensity-ramp exponent
N_LEVELS = 4  # level l gives the fraction (l / 4) ** gamma of the apex weights

# The apex AU weights the simulator composes, per emotion: the FACS prototypes of
# facs.EMOTION_PROTOTYPES, strengthened and with co-activations (chin raiser, jaw drop, nose
# wrinkler, upper-lip raiser, lid tightener, lowered lids) so that level 4 moves the face about as
# much, and over the same regions, as one real person's expressions do (face-poses, Sumner &
# Popovic 2004 / Vlasic et al. 2004; docs/simulated-dataset.md, "Checked against a real face").
# The co-activations are our choice, calibrated on that one person: an assumption, not FACS.
SIMULATION_PROTOTYPES = {
    "AN": (("AU4", 1.00), ("AU5", 0.40), ("AU7", 0.80), ("AU9", 0.40), ("AU10", 0.30), ("AU17", 0.60),
           ("AU24", 0.60)),
    "DI": (("AU9", 1.00), ("AU10", 0.50), ("AU15", 0.60), ("AU16", 0.50), ("AU17", 0.40)),
    "FE": (("AU1", 0.80), ("AU2", 0.60), ("AU4", 0.55), ("AU5", 0.80), ("AU7", 0.40), ("AU20", 0.80),
           ("AU26", 0.80)),
    "HA": (("AU6", 0.90), ("AU7", 0.40), ("AU10", 0.25), ("AU12", 1.00), ("AU26", 0.60)),
    "SA": (("AU1", 1.00), ("AU4", 0.90), ("AU15", 1.00), ("AU17", 0.80), ("AU26", 0.40), ("AU45", 0.50)),
    "SU": (("AU1", 1.00), ("AU2", 1.00), ("AU5", 0.60), ("AU26", 1.00), ("AU27", 0.30)),
}
# the AUs the style is drawn for (fixed, whatever is simulated), in FACS order
AUS = tuple(sorted({a for p in SIMULATION_PROTOTYPES.values() for a, _ in p}, key=lambda a: int(a[2:])))
CHUNK = 256  # faces composed per matrix product


def _generators(seed: int, k: int):
    """Subject k's two generators, independent of how many subjects there are."""
    ident = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(1, k)))
    style = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(2, k)))
    return ident, style


def _style_maps(seed: int):
    """The global, seeded linear maps from identity weights to style."""
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(0,)))
    a_gain = rng.normal(0.0, TAU_GAIN / np.sqrt(STYLE_MODES), (len(AUS), STYLE_MODES))
    a_asym = rng.normal(0.0, TAU_ASYM / np.sqrt(STYLE_MODES), (len(AUS), STYLE_MODES))
    return a_gain, a_asym


def _style(seed: int, k: int, n_identity: int, maps):
    """Subject k: identity weights and style (log gain, asymmetry, emotion noise, ramp)."""
    ident, style = _generators(seed, k)
    w = ident.standard_normal(n_identity)
    eps_gain = style.standard_normal(len(AUS))
    eps_asym = style.standard_normal(len(AUS))
    zeta = style.standard_normal((len(facs.EMOTIONS), len(AUS)))
    xi = style.standard_normal()
    a_gain, a_asym = maps
    z = np.zeros(STYLE_MODES)
    m = min(STYLE_MODES, n_identity)
    z[:m] = w[:m]
    log_gain = a_gain @ z + SIGMA_GAIN * eps_gain
    asym = np.clip(a_asym @ z + SIGMA_ASYM * eps_asym, -ASYM_MAX, ASYM_MAX)
    return w, log_gain, asym, SIGMA_EMOTION * zeta, float(np.exp(SIGMA_RAMP * xi))


def _au_weights(proto, log_gain, asym, emotion_noise, gamma, e: int, level: int):
    """(n_au, 2) left/right AU weights of one face (emotion row e of the prototypes)."""
    apex = proto[e] * np.exp(log_gain + emotion_noise[e])
    ramp = (level / N_LEVELS) ** gamma
    lr = np.stack([apex * (1.0 + asym), apex * (1.0 - asym)], axis=1) * ramp
    return np.clip(lr, 0.0, 1.0)


def prototype_matrix() -> np.ndarray:
    """(6, len(AUS)) the simulator's apex AU weights (``SIMULATION_PROTOTYPES``), 0 where unused."""
    P = np.zeros((len(facs.EMOTIONS), len(AUS)))
    for i, e in enumerate(facs.EMOTIONS):
        for au, w in SIMULATION_PROTOTYPES[e]:
            P[i, AUS.index(au)] = w
    return P


def subject_id(k: int) -> str:
    """``S0001`` for subject index 0: S for simulated (BU-3DFE's F/M prefix is the
    subject's sex, which an ICT identity does not have)."""
    return f"S{k + 1:04d}"


# --- simulation ----------------------------------------------------------------

def _check_args(expressions, levels, crop, n_subjects, seed):
    expressions = tuple(expressions)
    bad = [e for e in expressions if e not in facs.EMOTIONS]
    if bad:
        raise ValueError(f"unknown emotion codes {bad}; use some of {', '.join(facs.EMOTIONS)} "
                         f"(neutral is always included)")
    levels = tuple(int(l) for l in levels)
    if any(not 1 <= l <= N_LEVELS for l in levels):
        raise ValueError(f"levels must be in 1..{N_LEVELS}, got {levels}")
    if crop is not None and crop not in REGIONS:
        raise ValueError(f"crop must be None or one of {', '.join(REGIONS)}, got {crop!r}")
    if int(n_subjects) < 1 or int(n_subjects) > 9999:
        raise ValueError(f"n_subjects must be in 1..9999, got {n_subjects}")
    if int(seed) < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed}")
    return expressions, levels


def simulate(ict: ICTModel, n_subjects: int = 100, seed: int = 0,
             expressions: Sequence[str] = facs.EMOTIONS,
             levels: Sequence[int] = facs.LEVELS,
             crop: str | None = None) -> FaceSet:
    """The simulated BU-3DFE twin, in memory.

    Per subject: neutral (level 0), then each of ``expressions`` (BU-3DFE
    order) at each of ``levels``.  ``crop`` ``"face"`` keeps vertices 0-9408,
    ``"narrow"`` 0-6705, None the full head (2,500 full heads are 800 MB of
    float32; the face area 280 MB).  The same call gives bit-identical
    faces, and subject k's faces do not depend on ``n_subjects``,
    ``expressions`` or ``levels`` (its weights are bit-identical; its vertices
    are float32 matrix products whose shape follows the set, so BLAS may round
    them differently in the last bits, about 1e-6 cm).
    """
    return _simulate(ict, range(int(n_subjects)), int(seed), expressions, levels, crop)


def _simulate(ict: ICTModel, ks: Iterable[int], seed: int, expressions, levels, crop,
              n_subjects: int | None = None) -> FaceSet:
    ks = list(ks)
    n_total = len(ks) if n_subjects is None else n_subjects
    expressions, levels = _check_args(expressions, levels, crop, n_total, seed)
    n = ict.n_vertices if crop is None else REGIONS[crop]
    mesh = ict.neutral if crop is None else ict.neutral.crop_prefix(n)
    maps = _style_maps(seed)
    proto = prototype_matrix()
    ML, MR = facs.side_matrices(AUS, ict.expression_names)
    emotion_row = {e: i for i, e in enumerate(facs.EMOTIONS)}

    plan = [(facs.NEUTRAL, 0)] + [(e, l) for e in facs.EMOTIONS if e in expressions for l in levels]
    S, P, A = len(ks), len(plan), len(AUS)
    F = S * P
    identity = np.empty((S, ict.n_identity))
    log_gain = np.empty((S, A))
    asym = np.empty((S, A))
    gamma = np.empty(S)
    au = np.zeros((F, A, 2))
    for s, k in enumerate(ks):
        w, log_gain[s], asym[s], noise, gamma[s] = _style(seed, k, ict.n_identity, maps)
        identity[s] = w
        for p, (e, l) in enumerate(plan):
            if e != facs.NEUTRAL:
                au[s * P + p] = _au_weights(proto, log_gain[s], asym[s], noise, gamma[s],
                                            emotion_row[e], l)
    shape = np.clip(au[:, :, 0] @ ML + au[:, :, 1] @ MR, 0.0, 1.0).astype(np.float32)
    subject_index = np.repeat(np.arange(S), P)

    vertices = np.empty((F, n, 3), np.float32)
    for a in range(0, F, CHUNK):
        b = min(F, a + CHUNK)
        ict.compose(identity[subject_index[a:b]], shape[a:b], n_vertices=n, out=vertices[a:b])

    subjects = [subject_id(k) for k in ks]
    params = {
        "format": FORMAT_NAME, "format_version": FORMAT_VERSION, "simulated": True,
        "note": SIMULATED_NOTE, "seed": seed, "n_subjects": n_total,
        "subject_indices": [int(ks[0]), int(ks[-1])] if ks else [],
        "expressions": list(expressions), "levels": list(levels), "crop": crop,
        "n_vertices": n, "units": "cm", "ict_source": ict.source,
        "constants": {
            "STYLE_MODES": STYLE_MODES, "TAU_GAIN": TAU_GAIN, "SIGMA_GAIN": SIGMA_GAIN,
            "TAU_ASYM": TAU_ASYM, "SIGMA_ASYM": SIGMA_ASYM, "ASYM_MAX": ASYM_MAX,
            "SIGMA_EMOTION": SIGMA_EMOTION, "SIGMA_RAMP": SIGMA_RAMP, "N_LEVELS": N_LEVELS,
            "AU26_JAW_GAIN": facs.AU26_JAW_GAIN,
            "prototypes": {e: dict(SIMULATION_PROTOTYPES[e]) for e in facs.EMOTIONS},
        },
    }
    return FaceSet(
        vertices=vertices,
        subject=np.array([subjects[i] for i in subject_index], dtype="<U5").reshape(F),
        expression=np.array([e for _ in ks for e, _l in plan], dtype="<U2").reshape(F),
        level=np.array([l for _ in ks for _e, l in plan], dtype=np.int64).reshape(F),
        subjects=subjects, subject_index=subject_index.astype(np.int64),
        identity_weights=identity, au_names=list(AUS), au_weights=au.astype(np.float32),
        shape_names=list(ict.expression_names), shape_weights=shape, mesh=mesh,
        params=params,
        style={"log_gain": log_gain, "asymmetry": asym, "ramp_exponent": gamma},
    )


# --- writing ---------------------------------------------------------------------

def _concat(parts: list[FaceSet]) -> FaceSet:
    """The labels and weights of several sets of disjoint subjects (no vertices)."""
    first = parts[0]
    offsets = np.cumsum([0] + [len(p.subjects) for p in parts[:-1]])
    cat = np.concatenate
    return replace(
        first, vertices=None,
        subject=cat([p.subject for p in parts]), expression=cat([p.expression for p in parts]),
        level=cat([p.level for p in parts]), subjects=[s for p in parts for s in p.subjects],
        subject_index=cat([p.subject_index + o for p, o in zip(parts, offsets, strict=True)]),
        identity_weights=cat([p.identity_weights for p in parts]),
        au_weights=cat([p.au_weights for p in parts]),
        shape_weights=cat([p.shape_weights for p in parts]),
        style={k: cat([p.style[k] for p in parts]) for k in first.style},
        params=dict(first.params,
                    subject_indices=[parts[0].params["subject_indices"][0],
                                     parts[-1].params["subject_indices"][1]]),
    )


def write_simulated(ict: ICTModel, folder: str | os.PathLike, n_subjects: int = 100,
                    seed: int = 0, expressions: Sequence[str] = facs.EMOTIONS,
                    levels: Sequence[int] = facs.LEVELS, crop: str | None = None,
                    format: str = "ply", overwrite: bool = False,
                    subjects_per_chunk: int = 10) -> Path:
    """Simulate and write the set a few subjects at a time (bounded memory).

    Writes exactly what ``simulate(...).write(folder, format)`` would.
    """
    _check_args(expressions, levels, crop, n_subjects, seed)
    if format not in ("ply", "obj"):
        raise ValueError(f"format must be 'ply' or 'obj', not {format!r}")
    folder = prepare_folder(folder, overwrite)
    parts, rows = [], []
    for a in range(0, int(n_subjects), subjects_per_chunk):
        part = _simulate(ict, range(a, min(int(n_subjects), a + subjects_per_chunk)), int(seed),
                         expressions, levels, crop, n_subjects=int(n_subjects))
        rows += write_meshes(part, folder, format)
        part.vertices = None
        parts.append(part)
    return write_index(folder, _concat(parts), rows, format)


# --- command line --------------------------------------------------------------------

def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m facetensor_lab.simulate",
        description="Write the simulated BU-3DFE twin (SIMULATED from the ICT Face Model "
                    "Light, not real scans): one mesh per face plus manifest.csv.")
    ap.add_argument("--out", required=True, help="output folder")
    ap.add_argument("--subjects", type=int, default=100, help="number of subjects (100)")
    ap.add_argument("--seed", type=int, default=0, help="random seed (0)")
    ap.add_argument("--crop", choices=["face", "narrow", "none"], default="none",
                    help="keep the face area (0-9408), the narrow face (0-6705) or the whole head")
    ap.add_argument("--format", choices=["ply", "obj"], default="ply", help="mesh format (ply)")
    ap.add_argument("--expressions", nargs="+", default=list(facs.EMOTIONS), metavar="CODE",
                    help="emotions besides neutral, as BU-3DFE codes (all six: AN DI FE HA SA SU)")
    ap.add_argument("--ict", default=None,
                    help="ICT-FaceKit folder (default: $FACETENSOR_ICT)")
    ap.add_argument("--overwrite", action="store_true", help="write over an existing set")
    args = ap.parse_args(argv)
    crop = None if args.crop == "none" else args.crop
    try:
        t0 = time.perf_counter()
        ict = load_ict(args.ict)
        t1 = time.perf_counter()
        print(f"loaded {ict} in {t1 - t0:.1f} s", flush=True)
        write_simulated(ict, args.out, n_subjects=args.subjects, seed=args.seed,
                        expressions=args.expressions, crop=crop, format=args.format, overwrite=args.overwrite)
    except (FileNotFoundError, FileExistsError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    t2 = time.perf_counter()
    n_faces = args.subjects * (1 + len(args.expressions) * len(facs.LEVELS))
    n = ict.n_vertices if crop is None else REGIONS[crop]
    print(f"wrote {n_faces} SIMULATED faces ({args.subjects} subjects, {n} vertices each, "
          f"{args.format}) + {MANIFEST}, {PARAMS_JSON}, {WEIGHTS_NPZ} to {args.out} "
          f"in {t2 - t1:.1f} s (seed {args.seed}, crop {crop or 'none'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
