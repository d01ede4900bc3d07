"""A whole data set onto the template: in parallel over local processes, or on
a Dask cluster when a scheduler address is given, with progress reporting.

Each worker builds (or receives) the template once, then registers scans one
after another with a single-threaded BLAS, so N workers use N cores. A scan
that fails (a malformed file, too little overlap) is reported with its file
and message; the others go on. The result, a ``RegisteredSet``, is the
hand-off to the statistical models: faces (N, n, 3) in the template's frame
with their subject, expression and level labels, saved as a versioned .npz.
"""
from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from .. import _native
from ..errors import InputError
from ..io.mesh import Mesh
from .scan_registration import RegistrationOptions, register_scan
from .subject import register_expression, register_neutral, subject_template
from .template import RegistrationTemplate, ict_template

SET_FORMAT = "facetensor-registered-set"
SET_VERSION = 1

Progress = Callable[[int, int, str, str | None], None]  # done, total, file, error (None when it worked)


@dataclass
class RegisteredSet:
    """faces : (N, n, 3) float32, the registered faces in the template's frame (cm).
    files, subjects, expressions (BU-3DFE codes), levels : one per face.
    residual_mm : (N, n) float32 distance of each vertex to its scan surface.
    reports : the per-scan reports (dicts). failed : (file, message) of scans that did not register.
    template : its description; template_vertices : n."""
    faces: np.ndarray
    files: list[str]
    subjects: list[str]
    expressions: list[str]
    levels: list[int]
    residual_mm: np.ndarray
    reports: list[dict] = field(default_factory=list)
    failed: list[tuple[str, str]] = field(default_factory=list)
    template: str = ""
    seconds: float = 0.0  # wall time of the batch
    template_mesh: Mesh | None = None  # the topology of the faces (saved with them)

    @property
    def template_vertices(self) -> int:
        return int(self.faces.shape[1])

    def face_set(self, source: str = ""):
        """The faces as the models' input (a ``FaceSet``, without a simulation's weights;
        ``params['simulated']`` False): ``select``, ``vertices``, labels."""
        from ..data.face_set import FaceSet
        subjects = list(dict.fromkeys(self.subjects))
        return FaceSet(vertices=self.faces, subject=np.array(self.subjects), expression=np.array(self.expressions),
                       level=np.array(self.levels, np.int64), subjects=subjects,
                       subject_index=np.array([subjects.index(s) for s in self.subjects], np.int64),
                       mesh=self.template_mesh, params={"simulated": False, "registered": True,
                                                        "template": self.template, "source": source})

    def save(self, path: str | os.PathLike) -> None:
        """A .npz without object arrays (loads with allow_pickle=False): see docs/registration.md.
        Written at exactly ``path``, atomically: a failed or interrupted save leaves the previous file
        as it was (``io.npz.write_npz``)."""
        from ..io.npz import write_npz
        write_npz(path, dict(
            format=np.array(SET_FORMAT), version=np.array(SET_VERSION),
            faces=self.faces, residual_mm=self.residual_mm, files=np.array(self.files, dtype=str),
            subjects=np.array(self.subjects, dtype=str), expressions=np.array(self.expressions, dtype=str),
            levels=np.array(self.levels, np.int64), reports=np.array(json.dumps(self.reports)),
            failed=np.array(json.dumps(self.failed)), template=np.array(self.template),
            **({} if self.template_mesh is None else {
                "template_vertices": self.template_mesh.vertices,
                "template_face_indices": self.template_mesh.face_indices,
                "template_face_offsets": self.template_mesh.face_offsets})), compressed=False)

    @classmethod
    def load(cls, path: str | os.PathLike) -> RegisteredSet:
        """A saved set, checked: every field present and of its type, one label of each kind per
        face, the faces matching the template's vertices. Any problem is an InputError (or a
        FileError: unreadable) naming ``path``."""
        from ..io.npz import read_npz
        path = os.fspath(path)
        z = read_npz(path, what="registered set")
        fmt = z.get("format")
        if fmt is None or fmt.shape != () or fmt.dtype.kind != "U" or str(fmt) != SET_FORMAT:
            raise InputError(f"{path}: not a facetensor registered set (format {SET_FORMAT!r})", path)
        return _SetFields(path, z).registered_set(cls)


class _SetFields:
    """The checked fields of a registered-set file (``RegisteredSet.load``)."""

    def __init__(self, path: str, data: dict):
        self.path, self.data = path, data

    def bad(self, message: str) -> InputError:
        return InputError(f"{self.path}: {message}", self.path)

    def field(self, name: str, kinds: str, ndim: int) -> np.ndarray:
        if name not in self.data:
            raise self.bad(f"field {name!r} is missing")
        a = self.data[name]
        if a.dtype.kind not in kinds or a.ndim != ndim:
            raise self.bad(f"field {name!r} should be {'text' if kinds == 'U' else 'numbers'} of {ndim} "
                           f"dimension{'s' if ndim != 1 else ''}, is {a.dtype} of shape {a.shape}")
        return a

    def json(self, name: str):
        try:
            return json.loads(str(self.field(name, "U", 0)))
        except ValueError as e:
            raise self.bad(f"field {name!r} is not valid JSON ({e})") from None

    def labels(self, name: str, n: int, kinds: str = "U") -> np.ndarray:
        a = self.field(name, kinds, 1)
        if a.shape[0] != n:
            raise self.bad(f"{a.shape[0]} {name} for {n} faces (one per face)")
        return a

    def registered_set(self, cls) -> RegisteredSet:
        """The file's set as ``cls``, every field checked (InputError naming the file and field)."""
        version = self.field("version", "iu", 0)
        if int(version) > SET_VERSION:
            raise self.bad(f"registered-set version {int(version)} is newer than this facetensor reads "
                           f"({SET_VERSION})")
        faces, residual = self.faces()
        n, nv = faces.shape[:2]
        levels = self.labels("levels", n, "iu")
        if (levels < 0).any():
            raise self.bad("levels should be 0 or more")
        subjects = self.labels("subjects", n)
        if any(not s for s in subjects):
            raise self.bad("a face has an empty subject")
        reports, failed = self.outcomes()
        return cls(faces=faces, files=[str(s) for s in self.labels("files", n)],
                   subjects=[str(s) for s in subjects],
                   expressions=[str(s) for s in self.labels("expressions", n)], levels=[int(v) for v in levels],
                   residual_mm=residual, reports=reports, failed=[tuple(f) for f in failed],
                   template=str(self.field("template", "U", 0)), template_mesh=self.template_mesh(nv))

    def faces(self) -> tuple[np.ndarray, np.ndarray]:
        """(faces (n, nv, 3), residual_mm (n, nv)), checked."""
        faces = self.field("faces", "fiu", 3)
        n, nv = faces.shape[:2]
        if n < 1 or nv < 1 or faces.shape[2] != 3:
            raise self.bad(f"faces should be (faces, vertices, 3) with at least one face, is {faces.shape}")
        if not np.isfinite(faces).all():
            raise self.bad("faces have NaN or infinite coordinates")
        residual = self.field("residual_mm", "fiu", 2)
        if residual.shape != (n, nv):
            raise self.bad(f"residual_mm is {residual.shape}, the faces need ({n}, {nv})")
        return faces, residual

    def outcomes(self) -> tuple[list, list]:
        """(reports, failed): the registrations' reports and the [file, message] pairs that failed."""
        reports = self.json("reports")
        if not isinstance(reports, list) or not all(isinstance(r, dict) for r in reports):
            raise self.bad("reports should be a JSON list of objects")
        failed = self.json("failed")
        if not isinstance(failed, list) or not all(
                isinstance(f, list) and len(f) == 2 and all(isinstance(x, str) for x in f) for f in failed):
            raise self.bad("failed should be a JSON list of [file, message] pairs")
        return reports, failed

    def template_mesh(self, n_vertices: int) -> Mesh | None:
        if "template_vertices" not in self.data:
            return None
        vertices = self.field("template_vertices", "fiu", 2)
        indices = self.field("template_face_indices", "iu", 1)
        offsets = self.field("template_face_offsets", "iu", 1)
        if vertices.shape != (n_vertices, 3):
            raise self.bad(f"the faces have {n_vertices} vertices, the template {vertices.shape[0]} "
                           f"(template_vertices {vertices.shape})")
        if not np.isfinite(vertices).all():
            raise self.bad("the template has NaN or infinite vertices")
        if (offsets.size < 1 or offsets[0] != 0 or offsets[-1] != indices.size or (np.diff(offsets) < 3).any()
                or (indices.size and (indices.min() < 0 or indices.max() >= n_vertices))):
            raise self.bad("the template's faces are not valid (face offsets from 0 to the corner count, "
                           "3 or more corners a face, vertex indices in range)")
        return Mesh(vertices.astype(np.float64), indices.astype(np.int32), offsets.astype(np.int32),
                    source=f"{self.path} (template)")


# --- the worker side ------------------------------------------------------------------

_WORKER: dict[str, object] = {}
UNUSABLE_LANDMARKS = (".bnd", ".pts")  # found beside scans, but not 68 3D iBUG points


def _init_worker(template: RegistrationTemplate | None, blas_threads: int) -> None:
    _native.core.set_blas_threads(blas_threads)
    _WORKER["template"] = template


def _init_pool_worker(template: RegistrationTemplate | None, blas_threads: int) -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it (keeps what finished, one
    # line), instead of every worker printing its own KeyboardInterrupt traceback.
    import signal
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _init_worker(template, blas_threads)


def _worker_template(template: RegistrationTemplate | None) -> RegistrationTemplate:
    if template is not None:
        return template
    if _WORKER.get("template") is None:
        _WORKER["template"] = ict_template()
    return _WORKER["template"]


def _read_record(record, options: RegistrationOptions | None):
    """(scan mesh, landmarks or None, note on skipped landmarks or None, the record's options)."""
    from ..io.landmarks import read_scan_landmarks
    from ..io.mesh import read_mesh
    scan = read_mesh(record.path)
    lm, skipped = None, None
    if record.landmarks_path:
        if record.landmarks_path.lower().endswith(UNUSABLE_LANDMARKS):
            skipped = (f"{record.landmarks_path}: not used (BU-3DFE's 83 .bnd points and 2D .pts points "
                       f"have no template vertices); registered without landmarks")
        else:
            lm = read_scan_landmarks(record.landmarks_path, scan.vertices, getattr(record, "landmark_set", "auto"))
    opts = options or RegistrationOptions()
    if record.units and opts.units is None:
        opts = replace(opts, units=record.units)
    return scan, lm, skipped, opts


def _result(r, skipped: str | None) -> dict:
    if skipped:
        r.report["landmarks_skipped"] = skipped
    return {"normalised": r.normalised.astype(np.float32), "residual_mm": r.residuals_mm.astype(np.float32),
            "report": r.report}


def _error(record, e: Exception) -> dict:  # the scan's own errors already name it (.path)
    return {"error": str(e) if getattr(e, "path", None) == record.path else f"{record.path}: {e}"}


def register_record(record, template: RegistrationTemplate | None = None,
                    options: RegistrationOptions | None = None) -> dict:
    """Register one data-set record (a ScanRecord-like object with path, landmarks_path, units).
    Returns a dict with 'normalised' (n, 3) float32, 'residual_mm', 'report', or 'error' (message)."""
    try:
        tmpl = _worker_template(template)
        scan, lm, skipped, opts = _read_record(record, options)
        return _result(register_scan(scan, tmpl, lm, opts), skipped)
    except (ValueError, OSError) as e:
        return _error(record, e)
    except Exception as e:  # outside the error contract (a bug): still this scan's failure, not the batch's
        return {"error": _unexpected(record.path, e)}


def _neutral_first(records) -> list[int]:
    """The order in which a subject's scans are tried as the one fixing its identity: neutral ones first."""
    from ..data.facs import NEUTRAL
    return sorted(range(len(records)), key=lambda k: records[k].expression != NEUTRAL)


def register_subject_records(records: Sequence, template: RegistrationTemplate | None = None,
                             options: RegistrationOptions | None = None) -> list[dict]:
    """Register one subject's records consistently (``subject.register_subject``): the neutral
    (the first that registers, neutral expressions first) fixes the identity and scale, the others
    are registered with them held. One result dict per record, as ``register_record`` gives."""
    tmpl = _worker_template(template)
    results: list[dict | None] = [None] * len(records)
    order = _neutral_first(records)
    first = person = None
    for k in order:
        try:
            scan, lm, skipped, opts = _read_record(records[k], options)
            if first is None:  # set only once the person's template exists, so a failure tries the next
                neutral = register_neutral(scan, tmpl, lm, opts)
                person = subject_template(tmpl, neutral)
                first = neutral
                results[k] = _result(first, skipped)
            else:
                results[k] = _result(register_expression(scan, person, first, lm, opts), skipped)
        except (ValueError, OSError) as e:
            results[k] = _error(records[k], e)
        except Exception as e:  # outside the error contract (a bug): still this scan's failure, not the batch's
            results[k] = {"error": _unexpected(records[k].path, e)}
    return results


def _unexpected(path: str, e: BaseException) -> str:
    return f"{path}: unexpected {type(e).__name__}: {e}"


class BatchInterrupted(KeyboardInterrupt):
    """Ctrl-C during ``register_dataset``. ``partial``: a ``RegisteredSet`` of the scans finished
    so far (those in progress were let finish), or None when none registered; ``total``: the scans
    the batch had."""

    def __init__(self, partial: RegisteredSet | None, total: int):
        super().__init__(f"interrupted after {0 if partial is None else len(partial.files)} of {total} scans")
        self.partial, self.total = partial, total


def _outcome(future, records, task: list[int]) -> list[dict]:
    """A finished future's results, one per scan of its task; a worker that died or raised is the
    failure of each of the task's scans."""
    try:
        return future.result()
    except Exception as e:  # BrokenProcessPool, a Dask worker lost, ...
        return [{"error": _unexpected(records[i].path, e)} for i in task]


def _print_progress(done: int, total: int, path: str, error: str | None) -> None:
    status = f"FAILED: {error}" if error else "ok"
    print(f"registered {done}/{total} {os.path.basename(path)} {status}", file=sys.stderr, flush=True)


def register_dataset(records: Sequence, template: RegistrationTemplate | None = None,
                     options: RegistrationOptions | None = None, workers: int | None = None,
                     scheduler: str | None = None, progress: Progress | None = _print_progress,
                     client=None, by_subject: bool = True) -> RegisteredSet:
    """Register every record (from ``facetensor.io.dataset.read_dataset``).

    ``template``: default the ICT face; it goes to each worker once. ``workers``:
    local processes (default: the cores this process may use; 1 runs in this process).
    ``scheduler``: a Dask scheduler address ("tcp://host:8786"), or ``client``:
    a dask.distributed Client; then the scans run on that cluster instead (its
    workers must import facetensor and read the scan paths).
    ``progress(done, total, file, error)`` is called as each scan finishes. A scan that fails for
    any reason is recorded in ``failed`` and the others go on; Ctrl-C raises ``BatchInterrupted``
    with the scans finished so far.
    ``by_subject`` (default): the scans are grouped by their record's subject (a BU-3DFE name's or
    the manifest's column) and each subject registered consistently (``register_subject_records``:
    one identity and one scale per person, from their neutral); False: every scan on its own."""
    records = list(records)
    if not records:
        raise InputError("register_dataset: the data set is empty")
    template = template if template is not None else ict_template()  # here, so a missing model fails once
    total = len(records)
    results: list[dict | None] = [None] * total
    report = progress or (lambda *a: None)
    start = time.perf_counter()
    done = 0

    def finished(indices: list[int], res: list[dict]) -> None:
        nonlocal done
        for i, r in zip(indices, res, strict=True):
            results[i] = r
            done += 1
            report(done, total, records[i].path, r.get("error"))

    # The units of work: one subject's scans (registered together), or one scan.
    groups: dict[str, list[int]] = {}
    for i, rec in enumerate(records):
        groups.setdefault(rec.subject if by_subject else str(i), []).append(i)
    tasks = list(groups.values())
    n = _native.core.available_threads() if workers is None else int(workers)
    if n < 1:
        raise InputError(f"register_dataset: workers={workers} must be >= 1")
    try:
        _run(records, tasks, template, options, n, scheduler, client, finished, results)
    except KeyboardInterrupt:
        raise BatchInterrupted(_collect(records, results, template, time.perf_counter() - start, partial=True),
                               total) from None
    return _collect(records, results, template, time.perf_counter() - start)


def _run(records, tasks, template, options, n, scheduler, client, finished, results) -> None:
    if scheduler is not None or client is not None:
        _run_dask(records, tasks, template, options, scheduler, client, finished)
    elif n == 1:  # in this process, with its own BLAS threads
        for task in tasks:
            finished(task, _register_task([records[i] for i in task], template, options))
    else:
        # Imported here: Blender 3.4 (on Python 3.11) crashes at exit once multiprocessing was
        # imported in its process, and the Blender layer only needs RegisteredSet from here.
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed
        # Spawned, not forked: a fork copies the parent's OpenMP/BLAS thread pools in whatever
        # state they are, and can deadlock. The template goes to each worker once.
        with ProcessPoolExecutor(max_workers=min(n, len(tasks)), mp_context=multiprocessing.get_context("spawn"),
                                 initializer=_init_pool_worker, initargs=(template, 1)) as pool:
            futures = {pool.submit(_register_task, [records[i] for i in task], None, options): task
                       for task in tasks}
            try:
                for fut in as_completed(futures):
                    finished(futures[fut], _outcome(fut, records, futures[fut]))
            except KeyboardInterrupt:  # the tasks in progress finish and are kept; the rest are dropped
                pool.shutdown(wait=True, cancel_futures=True)
                for fut, task in futures.items():
                    if results[task[0]] is None and fut.done() and not fut.cancelled():
                        for i, r in zip(task, _outcome(fut, records, task), strict=True):
                            results[i] = r
                raise


def _register_task(records: Sequence, template: RegistrationTemplate | None,
                   options: RegistrationOptions | None) -> list[dict]:
    """One unit of work: a single scan on its own, or one subject's scans together."""
    if len(records) == 1:
        return [register_record(records[0], template, options)]
    return register_subject_records(records, template, options)


def _run_dask(records, tasks, template, options, scheduler, client, finished) -> None:
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError:
        raise ImportError("register_dataset: a Dask scheduler was given but dask.distributed is not "
                          "installed (pip install 'dask[distributed]')") from None
    own = client is None
    client = Client(scheduler) if own else client
    try:
        client.run(_init_worker, None, 1)  # single-threaded BLAS in every worker
        tmpl = client.scatter(template, broadcast=True)
        futures = [client.submit(_register_task, [records[i] for i in task], tmpl, options, pure=False)
                   for task in tasks]
        index = {f.key: task for f, task in zip(futures, tasks, strict=True)}
        for fut in dask_completed(futures):
            finished(index[fut.key], _outcome(fut, records, index[fut.key]))
    finally:
        if own:
            client.close()


def _collect(records, results, template, seconds, partial: bool = False) -> RegisteredSet | None:
    """The registered set of the finished scans (``partial``: an interrupted batch's, None when none
    registered; results of unfinished scans are None)."""
    ok = [i for i, r in enumerate(results) if r is not None and "error" not in r]
    failed = [(records[i].path, r["error"]) for i, r in enumerate(results) if r is not None and "error" in r]
    if not ok:
        if partial:
            return None
        raise InputError("register_dataset: no scan registered; first failure: " + failed[0][1])
    faces = np.stack([results[i]["normalised"] for i in ok])
    residual = np.stack([results[i]["residual_mm"] for i in ok])
    reports = [dict(results[i]["report"], file=records[i].path) for i in ok]
    name = template.name
    out = RegisteredSet(faces=faces, files=[records[i].path for i in ok],
                        subjects=[records[i].subject for i in ok], expressions=[records[i].expression for i in ok],
                        levels=[int(records[i].level) for i in ok], residual_mm=residual, reports=reports,
                        failed=failed, template=name, template_mesh=template.mesh)
    out.seconds = round(seconds, 3)
    return out


def merge_sets(earlier: RegisteredSet | None, later: RegisteredSet | None,
               records: Sequence = ()) -> RegisteredSet | None:
    """One set of two runs over the same data set (``register --resume``): ``later``'s scans after
    ``earlier``'s, in ``records``' order; an earlier failure that ``later`` registered or failed
    again is dropped. Either may be None."""
    if earlier is None or later is None:
        return later if earlier is None else earlier
    if earlier.template_vertices != later.template_vertices:
        raise InputError(f"the partial set has faces of {earlier.template_vertices} vertices, this run "
                         f"{later.template_vertices}: registered on another template")
    files = earlier.files + later.files
    position = {r.path: i for i, r in enumerate(records)}
    order = sorted(range(len(files)), key=lambda i: position.get(files[i], len(position)))
    both = [(s, i) for s in (earlier, later) for i in range(len(s.files))]
    tried = set(later.files) | {f for f, _ in later.failed}
    pick = [both[i] for i in order]
    return RegisteredSet(
        faces=np.stack([s.faces[i] for s, i in pick]), files=[s.files[i] for s, i in pick],
        subjects=[s.subjects[i] for s, i in pick], expressions=[s.expressions[i] for s, i in pick],
        levels=[s.levels[i] for s, i in pick], residual_mm=np.stack([s.residual_mm[i] for s, i in pick]),
        reports=[s.reports[i] for s, i in pick if i < len(s.reports)],
        failed=[f for f in earlier.failed if f[0] not in tried] + list(later.failed),
        template=later.template, seconds=round(earlier.seconds + later.seconds, 3),
        template_mesh=later.template_mesh if later.template_mesh is not None else earlier.template_mesh)
