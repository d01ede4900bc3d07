"""Command line: ``python -m facetensor <command>`` (plain Python, no Blender).

    train-two-class  learn a PCA + mLDA direction between two classes of a written set
    train-tensor     learn the tensor model (HOSVD, pairwise directions, personalisation)
    train-asm        learn the active shape model (PCA modes within ±3 sqrt(lambda))
    register         register the template to every scan of a data set (-> a registered set .npz,
                     which the train-* commands take as --data)
    info             describe a model file (any kind)
    reconstruct      a textured face on the ICT topology from a photo and its 68 landmarks
                     (-> OBJ + MTL + albedo PNG + alpha PNG + JSON report)

Exit codes: 0 done; 1 an error (one line naming the file or argument); 2 a usage error; 3
``register`` finished but some scans failed (0 with ``--allow-failures``); 130 interrupted (Ctrl-C;
``register`` keeps the scans finished so far in a partial set, see ``--resume``).

From a checkout, the lab's command line (lab/, not shipped; see the README) offers these and the
lab's commands (``simulate``, and a held-out report after ``train-two-class``).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from .controls.model_kinds import describe
from .data import facs
from .errors import FileError, InputError
from .io.landmarks import LANDMARK_SET_CHOICES
from .model import load_model
from .model.asm import fit_asm
from .model.tensor import fit_tensor
from .model.two_class import fit_two_class

EXIT_FAILED_SCANS = 3  # register: done, but some scans did not register
EXIT_INTERRUPTED = 130  # Ctrl-C, as a shell reports SIGINT


def check_out(path: str, what: str = "model") -> str:
    """``--out``, refused before any work: it must end in .npz (it is written at exactly that
    name), not be a folder, and its folder must exist and take a new file (tried, not guessed)."""
    if not path.lower().endswith(".npz"):
        raise InputError(f"--out {path}: {what} files end in .npz (e.g. {path}.npz)", path)
    if os.path.isdir(path):
        raise FileError(f"--out {path}: is a folder", path)
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise FileError(f"--out {path}: no such folder {folder}", path)
    try:
        fd, probe = tempfile.mkstemp(dir=folder, prefix=f".{os.path.basename(path)}.", suffix=".probe")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise FileError(f"--out {path}: cannot write in {folder} ({e.strerror or e})", path) from None
    return path


def train_two_class(argv: Sequence[str], held_out_report: Callable | None = None) -> int:
    """``held_out_report(model, data, train, test, faces)``, when given, reports on the
    held-out subjects (``faces(code, subjects)``: indices of those faces in ``data``)."""
    ap = argparse.ArgumentParser(prog="python -m facetensor train-two-class",
                                 description="PCA + mLDA direction between two classes of a written data set.")
    ap.add_argument("--data", required=True, help="folder with manifest.csv (e.g. the lab's `simulate`)")
    ap.add_argument("--classes", nargs=2, default=[facs.NEUTRAL, "HA"], metavar=("FROM", "TO"),
                    help="two expressions, codes or names (default: NE HA)")
    ap.add_argument("--levels", nargs="+", type=int, default=[4],
                    help="intensity levels of a non-neutral class to train on (default: 4)")
    ap.add_argument("--train-subjects", type=int, default=None,
                    help="train on the first N subjects, hold out the rest (default: all but 20%%)")
    ap.add_argument("--out", required=True, help="model file to write (.npz)")
    args = ap.parse_args(argv)
    check_out(args.out)

    t0 = time.perf_counter()
    codes = [facs.expression_code(c) for c in args.classes]
    data, train, test, source = _written_set(args.data, args.train_subjects, default_fraction=0.8)

    def faces(code, subj):
        levels = [0] if code == facs.NEUTRAL else args.levels
        return list(data.select(expression=code, level=levels, subjects=list(subj)))

    tr = [faces(c, set(train)) for c in codes]
    X = data.vertices[tr[0] + tr[1]]
    labels = [facs.EXPRESSIONS[codes[0]]] * len(tr[0]) + [facs.EXPRESSIONS[codes[1]]] * len(tr[1])
    model = fit_two_class(X, labels, (facs.EXPRESSIONS[codes[0]], facs.EXPRESSIONS[codes[1]]),
                          source=source)
    model.save(args.out)
    print(f"trained {model.classes[0]} -> {model.classes[1]} on {len(X)} faces of {len(train)} subjects "
          f"({X.shape[1]} vertices, {model.n_modes} PCA modes, {model.n_raised} eigenvalues raised) "
          f"in {time.perf_counter() - t0:.1f} s; control range [{model.control_range[0]:.2f}, "
          f"{model.control_range[1]:.2f}]; wrote {args.out}")

    if test and held_out_report is not None:
        held_out_report(model, data, train, test, faces)
    return 0


def _written_set(path: str, train_subjects: int | None, default_fraction: float = 1.0):
    """A written data set (a folder from ``simulate``, or a registered set .npz from ``register``),
    its training subjects (the first N) and the held-out rest."""
    from .data.face_set import read_face_set

    if os.path.isfile(path) or str(path).lower().endswith(".npz"):  # a registered set (a data set is a folder)
        from .registration.batch import RegisteredSet
        data = RegisteredSet.load(path).face_set(source=str(path))
    else:
        data = read_face_set(path)
    subjects = list(dict.fromkeys(data.subject))
    if len(subjects) < 2:
        raise InputError(f"{path}: the data has {len(subjects)} subject{'s' if len(subjects) != 1 else ''} "
                         f"({len(data.subject)} faces); training needs at least 2", path)
    n = max(2, int(len(subjects) * default_fraction)) if train_subjects is None else train_subjects
    if not 2 <= n <= len(subjects):
        raise InputError(f"--train-subjects {n}: the data has {len(subjects)} subjects, so it must be between "
                         f"2 and {len(subjects)}")
    kind = "SIMULATED" if data.params.get("simulated") else "data"
    return data, subjects[:n], subjects[n:], f"{path} ({n} subjects; {kind})"


def train_tensor(argv: Sequence[str]) -> int:
    """`python -m facetensor train-tensor`: the tensor model of a data set; returns the exit code."""
    ap = argparse.ArgumentParser(prog="python -m facetensor train-tensor",
                                 description="Tensor model: subjects x expressions x levels x points.")
    ap.add_argument("--data", required=True, help="folder with manifest.csv")
    ap.add_argument("--classes", nargs="+", default=None, help="expression codes, NE first (default: all)")
    ap.add_argument("--levels", nargs="+", type=int, default=None, help="levels (default: all present)")
    ap.add_argument("--ranks", nargs=3, type=int, default=[-1, -1, -1], metavar=("SUBJ", "EXPR", "LEVEL"),
                    help="HOSVD ranks of the subject, expression and level modes (-1: full)")
    ap.add_argument("--points-energy", type=float, default=0.99999,
                    help="variance the PCA points basis keeps (default 0.99999)")
    ap.add_argument("--drop-incomplete", action="store_true", help="leave out subjects lacking a cell")
    ap.add_argument("--train-subjects", type=int, default=None, help="the first N subjects (default: all)")
    ap.add_argument("--out", required=True, help="model file to write (.npz)")
    args = ap.parse_args(argv)
    check_out(args.out)
    t0 = time.perf_counter()
    data, train, _, source = _written_set(args.data, args.train_subjects)
    idx = data.select(subjects=train)
    classes = [facs.expression_code(c) for c in args.classes] if args.classes else None
    m = fit_tensor(data.vertices[idx], data.subject[idx], data.expression[idx], data.level[idx],
                   classes=classes, use_levels=args.levels, ranks=args.ranks, points_energy=args.points_energy,
                   drop_incomplete=args.drop_incomplete, class_names=facs.EXPRESSIONS, source=source)
    m.save(args.out)
    for mode, asked, present in zip(("SUBJ", "EXPR", "LEVEL"), args.ranks,
                                    (len(m.subjects), len(m.classes), len(m.levels)), strict=True):
        if asked > present:
            print(f"warning: --ranks {mode} {asked} is more than the data's {present}; used {present}",
                  file=sys.stderr)
    print(f"trained a tensor model of {len(m.subjects)} subjects x {len(m.classes)} expressions x "
          f"{len(m.levels)} levels x {m.vertex_count} vertices in {time.perf_counter() - t0:.1f} s: core "
          f"{'x'.join(map(str, m.core.shape))}, relative reconstruction error {m.relative_error:.2e}, "
          f"{len(m.pairs)} pairwise directions; wrote {args.out}")
    return 0


def train_asm(argv: Sequence[str]) -> int:
    """`python -m facetensor train-asm`: the active shape model of a data set; returns the exit code."""
    ap = argparse.ArgumentParser(prog="python -m facetensor train-asm", description="Active shape model.")
    ap.add_argument("--data", required=True, help="folder with manifest.csv")
    ap.add_argument("--energy", type=float, default=0.98, help="variance the modes keep (default 0.98)")
    ap.add_argument("--train-subjects", type=int, default=None, help="the first N subjects (default: all)")
    ap.add_argument("--out", required=True, help="model file to write (.npz)")
    args = ap.parse_args(argv)
    check_out(args.out)
    data, train, _, source = _written_set(args.data, args.train_subjects)
    idx = data.select(subjects=train)
    m = fit_asm(data.vertices[idx], energy=args.energy, source=source)
    m.save(args.out)
    print(f"trained an ASM of {m.modes.shape[0]} modes ({m.explained.sum() * 100:.1f}% of the variance) on "
          f"{len(idx)} faces; wrote {args.out}")
    return 0


def info(argv: Sequence[str]) -> int:
    """`python -m facetensor info`: what a model file holds (``controls.model_kinds``' lines for its kind)."""
    ap = argparse.ArgumentParser(prog="python -m facetensor info", description="describe a model file")
    ap.add_argument("model")
    path = ap.parse_args(argv).model
    m = load_model(path)
    first, *rest = describe(m)
    print(f"{path}: {first}")
    for line in rest:
        print(line)
    return 0


def register(argv: Sequence[str]) -> int:
    """`python -m facetensor register`: the template registered to every scan of a data set."""
    ap = argparse.ArgumentParser(prog="python -m facetensor register",
                                 description="Register the ICT face template to every scan of a data set "
                                             "(BU-3DFE names or a manifest; see docs/dataset.md).")
    ap.add_argument("--data", required=True, help="folder of scans (BU-3DFE naming, or with manifest.csv/.json)")
    ap.add_argument("--manifest", default=None, help="a manifest elsewhere (default: the folder's, if any)")
    ap.add_argument("--units", choices=["mm", "cm", "m"], default=None, help="the scans' units (default: detect)")
    ap.add_argument("--landmark-set", choices=LANDMARK_SET_CHOICES, default="auto",
                    help="the points in the scans' landmark files: ibug68 (all 68), ibug51 (the 68 without the 17 "
                         "jaw points, as FLAME tools write them) or auto (by their count; the default)")
    ap.add_argument("--workers", type=int, default=None, help="local processes (default: one per core)")
    ap.add_argument("--scheduler", default=None, help="a Dask scheduler address: run the batch on that cluster")
    ap.add_argument("--ict", default=None, help="the ICT Face Model folder (default: $FACETENSOR_ICT)")
    ap.add_argument("--out", required=True, help="registered set to write (.npz)")
    ap.add_argument("--allow-failures", action="store_true",
                    help="exit 0 even when some scans failed (default: exit 3)")
    ap.add_argument("--resume", default=None, metavar="PARTIAL",
                    help="a partial set an interrupted run wrote: its scans are kept, not registered again")
    args = ap.parse_args(argv)
    check_out(args.out, "registered set")
    from .data.ict import load_ict
    from .io.dataset import read_dataset
    from .registration import RegistrationOptions, ict_template
    from .registration.batch import BatchInterrupted, RegisteredSet, merge_sets, register_dataset

    records = [replace(r, landmark_set=args.landmark_set) for r in read_dataset(args.data, manifest=args.manifest)]
    earlier = RegisteredSet.load(args.resume) if args.resume else None
    done = set(earlier.files) if earlier else set()
    todo = [r for r in records if r.path not in done]
    template = ict_template(load_ict(args.ict))
    try:
        result = register_dataset(todo, template, RegistrationOptions(units=args.units), workers=args.workers,
                                  scheduler=args.scheduler) if todo else None
    except BatchInterrupted as stop:
        kept = merge_sets(earlier, stop.partial, records)
        if kept is None:
            print("interrupted: no scan had finished; nothing written", file=sys.stderr)
        else:
            partial = args.out[:-4] + ".partial.npz"
            kept.save(partial)
            print(f"interrupted: kept the {len(kept.files)} of {len(records)} scans registered so far in {partial} "
                  f"(go on with --resume {partial})", file=sys.stderr)
        return EXIT_INTERRUPTED
    result = merge_sets(earlier, result, records)
    result.save(args.out)
    errors = [r["surface_distance_mm"]["inliers"]["median"] for r in result.reports]
    print(f"registered {len(result.files)} of {len(records)} scans in {result.seconds:.1f} s "
          f"(median surface distance {np.median(errors):.2f} mm); {len(result.failed)} failed; wrote {args.out}")
    for _path, message in result.failed:
        print(f"  failed: {message}", file=sys.stderr)
    return EXIT_FAILED_SCANS if result.failed and not args.allow_failures else 0


def reconstruct(argv: Sequence[str]) -> int:
    """`python -m facetensor reconstruct`: a textured face from one photo (``reconstruct.command``)."""
    from .reconstruct.command import reconstruct_parser, write_reconstruction

    args = reconstruct_parser().parse_args(argv)
    outputs = write_reconstruction(args)
    print(outputs.summary())
    return 0


COMMANDS: dict[str, Callable[[Sequence[str]], int]] = {
    "train-two-class": train_two_class, "train-tensor": train_tensor, "train-asm": train_asm,
    "register": register, "info": info, "reconstruct": reconstruct}


def main(argv: Sequence[str] | None = None, commands: dict[str, Callable] | None = None,
         usage: str = __doc__) -> int:
    """Run one of ``commands`` (default ``COMMANDS``; the lab passes more)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    commands = COMMANDS if commands is None else commands
    if not argv or argv[0] in ("-h", "--help"):
        print(usage)
        return 0 if argv else 2
    cmd, rest = argv[0], argv[1:]
    if cmd not in commands:
        print(f"unknown command {cmd!r}\n{usage}", file=sys.stderr)
        return 2
    try:
        return commands[cmd](rest)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"interrupted: {cmd} stopped, nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
