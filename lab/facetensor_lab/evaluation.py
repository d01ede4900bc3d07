"""Held-out measurements of expression models, in millimetres.

Given only an unseen subject's neutral face, a method predicts its expression;
the error is the per-vertex Euclidean distance to the subject's true face.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from facetensor.data import facs
from facetensor.data.landmark_sets import NOSE_TIP
from facetensor.units import MM_PER, ErrorStats, to_mm


def vertex_errors_mm(predicted: np.ndarray, truth: np.ndarray, units: str = "cm") -> np.ndarray:
    """Per-vertex distances (faces, n) in mm between (faces, n, 3) arrays in ``units``."""
    predicted, truth = np.asarray(predicted, np.float64), np.asarray(truth, np.float64)
    if predicted.shape != truth.shape:
        raise ValueError(f"predicted faces {predicted.shape} and true faces {truth.shape} differ in shape")
    return to_mm(np.linalg.norm(predicted - truth, axis=-1), units)


def error_stats(predicted: np.ndarray, truth: np.ndarray, units: str = "cm") -> ErrorStats:
    return ErrorStats.of(vertex_errors_mm(predicted, truth, units))


@dataclass(frozen=True)
class TwoClassReport:
    accuracy: float          # held-out faces on the right side of the midpoint (t = 0.5)
    neutral_t: np.ndarray    # control coordinate of each held-out class-0 face
    expression_t: np.ndarray
    model_error: ErrorStats      # neutral + delta vs the true expression
    mean_shift_error: ErrorStats  # neutral + training-mean displacement (method (a))
    no_change_error: ErrorStats   # the neutral itself, for scale

    def lines(self) -> list[str]:
        return [
            f"held-out separation: {self.accuracy * 100:.0f}% of faces on the right side of t = 0.5 "
            f"(neutral t {self.neutral_t.mean():+.2f} ± {self.neutral_t.std():.2f}, "
            f"expression t {self.expression_t.mean():+.2f} ± {self.expression_t.std():.2f})",
            f"PCA+mLDA direction at t = 1: {self.model_error}",
            f"mean training displacement:  {self.mean_shift_error}",
            f"unchanged neutral face:      {self.no_change_error}",
        ]


def two_class_report(model, train_from, train_to, test_from, test_to, units: str = "cm") -> TwoClassReport:
    """Measure ``model`` on held-out pairs: ``test_from[i]`` (neutral) and ``test_to[i]``
    (the same subject's expression); ``train_*`` give the mean-displacement baseline."""
    tn, te = model.project(test_from), model.project(test_to)
    accuracy = float(np.mean(np.r_[tn < 0.5, te > 0.5]))
    predicted = np.stack([model.synthesise(f, 1.0) for f in test_from])
    mean_shift = np.mean(np.asarray(train_to, np.float64) - train_from, axis=0)
    return TwoClassReport(
        accuracy, tn, te,
        error_stats(predicted, test_to, units),
        error_stats(np.asarray(test_from, np.float64) + mean_shift, test_to, units),
        error_stats(test_from, test_to, units),
    )


# --- the held-out table: methods x expressions x intensity levels ------------------
#
# ``evaluate`` trains every method of ``METHODS`` on the training subjects and,
# given only each test subject's neutral face, predicts that subject's
# expressions at each level. A method is a name, a label and a ``fit``
# function: fit(Training) -> predict, predict(neutrals (k, n, 3), expression
# code, level) -> (k, n, 3). To add one, ``register(Method(...))``.

OVERALL = "all"
CSV_COLUMNS = ("method", "expression", "level", "mean_mm", "p95_mm", "n_faces")


@dataclass(frozen=True)
class LabelledFaces:
    """Faces in correspondence with their labels, as the evaluation reads them."""
    vertices: np.ndarray    # (N, n, 3)
    subject: np.ndarray     # (N,) str
    expression: np.ndarray  # (N,) str, BU-3DFE codes (NE AN DI FE HA SA SU)
    level: np.ndarray       # (N,) int, 0 for neutral
    triangles: np.ndarray | None = None  # (t, 3) the faces' topology, when known

    @classmethod
    def of(cls, data) -> LabelledFaces:
        """From anything with ``vertices``, ``subject``, ``expression`` and ``level`` (a FaceSet)."""
        if isinstance(data, cls):
            return data
        from facetensor.model.inputs import faces_array, labels_array
        v = faces_array(data.vertices)
        n = v.shape[0]
        s, e = labels_array(data.subject, n, "subject labels"), labels_array(data.expression, n, "expression labels")
        lv = labels_array(data.level, n, "level labels").astype(np.int64)
        mesh = getattr(data, "mesh", None)
        return cls(v, s, e, lv, mesh.triangles() if mesh is not None else None)

    def index(self) -> dict:
        """(subject, expression, level) -> face index (neutral at level 0)."""
        out = {}
        labels = zip(self.subject.tolist(), self.expression.tolist(), self.level.tolist(), strict=False)
        for i, key in enumerate(labels):
            if key in out:
                s, e, l = key
                raise ValueError(f"subject {s} has more than one {e} face at level {l}")
            out[key] = i
        return out


@dataclass
class Training:
    """What the methods learn from: the training subjects' faces, the emotions
    and levels under test, and a cache so that methods can share one fit."""
    faces: LabelledFaces
    subjects: tuple
    emotions: tuple          # codes, e.g. ("AN", "HA")
    levels: tuple            # e.g. (1, 2, 3, 4)
    units: str = "cm"
    cache: dict = field(default_factory=dict)

    def __post_init__(self):
        self._index = self.faces.index()

    def face(self, subject, code, level):
        """Index of that face, or None."""
        return self._index.get((subject, code, 0 if code == facs.NEUTRAL else int(level)))

    def pairs(self, code, level):
        """(neutral indices, expression indices) of the training subjects that have both."""
        a, b = [], []
        for s in self.subjects:
            i, j = self.face(s, facs.NEUTRAL, 0), self.face(s, code, level)
            if i is not None and j is not None:
                a.append(i), b.append(j)
        if not a:
            raise ValueError(f"no training subject has both a neutral and {code} level {level}")
        return np.array(a), np.array(b)

    def tensor(self):
        """The tensor model of the training faces (neutral + the emotions, the levels), fitted once."""
        if "tensor" not in self.cache:
            from facetensor.model.tensor import fit_tensor
            keep = np.isin(self.faces.subject, self.subjects) & (
                (self.faces.expression == facs.NEUTRAL)
                | (np.isin(self.faces.expression, self.emotions) & np.isin(self.faces.level, self.levels)))
            idx = np.flatnonzero(keep)
            f = self.faces
            self.cache["tensor"] = fit_tensor(
                f.vertices[idx], f.subject[idx], f.expression[idx], f.level[idx],
                classes=[facs.NEUTRAL, *self.emotions], use_levels=list(self.levels),
                pairs=[(facs.NEUTRAL, e) for e in self.emotions], class_names=facs.EXPRESSIONS,
                units=self.units, source=f"evaluation training set ({len(self.subjects)} subjects)")
        return self.cache["tensor"]


@dataclass(frozen=True)
class Method:
    name: str          # key in the table and the CSV
    label: str         # for people: "(a) mean displacement"
    fit: object        # Training -> predict(neutrals (k, n, 3), code, level) -> (k, n, 3); None: not implemented
    description: str = ""

    @property
    def implemented(self) -> bool:
        return self.fit is not None


METHODS: dict = {}


def register(method: Method) -> Method:
    METHODS[method.name] = method
    return method


def _fit_no_change(training: Training):
    return lambda neutrals, code, level: np.asarray(neutrals, np.float64).copy()


def _fit_mean_displacement(training: Training):
    f = training.faces.vertices
    shift = {}
    for e in training.emotions:
        for l in training.levels:
            a, b = training.pairs(e, l)
            shift[(e, l)] = np.mean(np.asarray(f[b], np.float64) - f[a], axis=0)
    return lambda neutrals, code, level: np.asarray(neutrals, np.float64) + shift[(code, level)]


def _fit_two_class(training: Training):
    from facetensor.model.two_class import fit_two_class
    f = training.faces
    models, positions = {}, {}
    for e in training.emotions:
        name = facs.expression_name(e)
        neu = [training.face(s, facs.NEUTRAL, 0) for s in training.subjects]
        by_level = {l: [i for i in (training.face(s, e, l) for s in training.subjects) if i is not None]
                    for l in training.levels}
        neu = [i for i in neu if i is not None]
        expr = [i for l in training.levels for i in by_level[l]]
        m = fit_two_class(f.vertices[neu + expr], ["neutral"] * len(neu) + [name] * len(expr),
                          ("neutral", name), units=training.units)
        models[e] = m
        for l in training.levels:
            positions[(e, l)] = float(np.mean(m.project(f.vertices[by_level[l]])))
    training.cache["two_class"] = (models, positions)

    def predict(neutrals, code, level):
        m = models[code]
        return np.asarray(neutrals, np.float64) + positions[(code, level)] * m.delta.astype(np.float64)
    return predict


def _fit_tensor_direction(training: Training):
    m = training.tensor()
    cache = {}

    def predict(neutrals, code, level):
        name = facs.expression_name(code)
        if code not in cache:
            cache[code] = m.pair("neutral", name).delta.astype(np.float64)
        t = m.level_position("neutral", name, level)
        return np.asarray(neutrals, np.float64) + t * cache[code]
    return predict


def _per_face(prepare):
    """``prepare(face)`` once per distinct test face (a fit, a factorisation), then from memory."""
    made = {}

    def get(face):
        key = face.tobytes()
        if key not in made:
            made[key] = prepare(face)
        return made[key]
    return get


def _fit_personalised(training: Training):
    m = training.tensor()
    person = _per_face(m.personalise)

    def predict(neutrals, code, level):
        name = facs.expression_name(code)
        return np.stack([person(x).expression(name, level) for x in np.asarray(neutrals)])
    return predict


register(Method("no-change", "neutral unchanged (reference)", _fit_no_change,
                "the test subject's neutral face itself: the error of predicting no expression"))
register(Method("mean-displacement", "(a) mean displacement", _fit_mean_displacement,
                "neutral + the training subjects' mean displacement from neutral to the expression at that level"))
register(Method("two-class", "(b) two-class PCA+mLDA", _fit_two_class,
                "neutral + t_l * delta of fit_two_class(neutral vs the emotion, all levels); t_l is the mean "
                "control coordinate of the training faces at level l"))
register(Method("tensor-direction", "(c) tensor pairwise direction", _fit_tensor_direction,
                "neutral + level_position(neutral, emotion, l) * delta of the tensor model's neutral -> "
                "emotion direction"))
register(Method("personalised", "(d) personalised multilinear", _fit_personalised,
                "the tensor model's personalised synthesis from the test subject's neutral (MAP subject "
                "coefficients)"))


def _mean_source(training: Training):
    """The average training subject: mean neutral and mean expression per (code, level).

    Landmark and dense transfer move one source's expression; the fairest
    single source the training set offers is its average face."""
    if "mean_source" not in training.cache:
        f = training.faces.vertices
        neu = [training.face(s, facs.NEUTRAL, 0) for s in training.subjects]
        mean_neutral = np.mean(np.asarray(f[[i for i in neu if i is not None]], np.float64), axis=0)
        expr = {}
        for e in training.emotions:
            for l in training.levels:
                _, b = training.pairs(e, l)
                expr[(e, l)] = np.mean(np.asarray(f[b], np.float64), axis=0)
        training.cache["mean_source"] = (mean_neutral, expr)
    return training.cache["mean_source"]


def _landmark_fit(landmarks: str, anchors=None):
    def fit(training: Training):
        from facetensor.synthesise.landmark_transfer import LandmarkTransfer
        src_neutral, src_expr = _mean_source(training)
        transfer = _per_face(lambda x: LandmarkTransfer(x, landmarks, anchors=anchors))

        def predict(neutrals, code, level):
            out = []
            for x in np.asarray(neutrals, np.float64):
                lt = transfer(x)
                out.append(lt.synthesise(lt.field(src_neutral, src_expr[(code, level)]), 1.0))
            return np.stack(out).astype(np.float64)
        return predict
    return fit


def _fit_dense_transfer(training: Training):
    from facetensor.synthesise.landmark_transfer import dense_transfer_field
    src_neutral, src_expr = _mean_source(training)

    def predict(neutrals, code, level):
        return np.stack([x + dense_transfer_field(src_neutral, src_expr[(code, level)], x)
                         for x in np.asarray(neutrals, np.float64)])
    return predict


def _fit_deformation_transfer(training: Training):
    from facetensor.synthesise.landmark_transfer import DeformationTransfer
    if training.faces.triangles is None:
        raise ValueError("deformation transfer needs the faces' topology (a data set with a mesh)")
    src_neutral, src_expr = _mean_source(training)
    transfer = _per_face(lambda x: DeformationTransfer(x, training.faces.triangles))

    def predict(neutrals, code, level):
        return np.stack([x + transfer(x).field(src_neutral, src_expr[(code, level)])
                         for x in np.asarray(neutrals, np.float64)])
    return predict


register(Method("landmarks-33", "(e) landmark interpolation, 33 landmarks", _landmark_fit("33"),
                "the average training subject's landmark displacements (set 1, docs/landmarks.md), aligned by "
                "similarity onto the test neutral and spread by a thin-plate spline; the paper's method"))
register(Method("landmarks-43", "(e) landmark interpolation, 43 landmarks", _landmark_fit("43"),
                "as above with set 2 (set 1 + 10 around the mouth and cheeks)"))
register(Method("landmarks-43-rim", "(e') 43 landmarks + rim anchors", _landmark_fit("43", "rim"),
                "set 2 with 20 rim vertices held still (not in the paper): the spline no longer drifts at the "
                "rim of the face"))
register(Method("dense-transfer", "(e'') dense transfer", _fit_dense_transfer,
                "every vertex's displacement of the average training subject, rotated and scaled onto the test "
                "neutral (needs correspondence)"))
register(Method("deformation-transfer", "(e''') deformation transfer", _fit_deformation_transfer,
                "the average training subject's per-triangle deformation gradients imposed on the test neutral "
                "(Sumner & Popovic 2004; needs correspondence)"))


@dataclass(frozen=True)
class RegionFinding:
    method: str
    smile_amplitude: float   # predicted / true mean displacement around the mouth corners and cheeks
    nose_error_mm: float     # mean error over the nose
    nose_no_change_mm: float  # the same for the neutral itself: more means the method distorts the nose


MOUTH_CORNERS, CHEEKS = (5708, 6213), (2170, 4363)  # ICT vertices (docs/landmarks.md)


def landmark_findings(data, train_subjects, test_subjects, code: str = "HA", level: int = 4,
                      methods=("landmarks-33", "landmarks-43", "landmarks-43-rim", "mean-displacement")) -> list:
    """The paper's section 6 remarks as numbers: does a landmark smile show (its
    amplitude around the mouth corners and cheeks against the true smile's), and
    does it distort the nose (error within 1.5 cm of the nose tip)?"""
    faces = LabelledFaces.of(data)
    V0 = faces.vertices[0]
    def near(centres, r):
        return np.flatnonzero(np.min(np.linalg.norm(
            V0[:, None, :] - V0[list(centres)][None], axis=2), axis=1) < r)

    smile_region, nose = near(MOUTH_CORNERS + CHEEKS, 1.5), near((NOSE_TIP,), 1.5)
    training = Training(faces, tuple(train_subjects), (code,), (level,))
    idx = faces.index()
    ne = np.array([idx[(s, facs.NEUTRAL, 0)] for s in test_subjects])
    ex = np.array([idx[(s, code, level)] for s in test_subjects])
    neutral, truth = faces.vertices[ne].astype(np.float64), faces.vertices[ex].astype(np.float64)
    true_amp = np.linalg.norm(truth - neutral, axis=2)[:, smile_region].mean()
    nose_none = np.linalg.norm(truth - neutral, axis=2)[:, nose].mean() * MM_PER[training.units]
    out = []
    for name in methods:
        pred = METHODS[name].fit(training)(neutral, code, level)
        amp = np.linalg.norm(pred - neutral, axis=2)[:, smile_region].mean() / true_amp
        nose_err = np.linalg.norm(pred - truth, axis=2)[:, nose].mean() * MM_PER[training.units]
        out.append(RegionFinding(name, float(amp), float(nose_err), float(nose_none)))
    return out


@dataclass(frozen=True)
class Row:
    method: str
    expression: str    # the expression's name, or "all"
    level: object      # int, or "all"
    mean_mm: float
    p95_mm: float
    n_faces: int


@dataclass
class Evaluation:
    rows: list                 # Row, per method x expression x level, then each method's overall row
    methods: list              # the Method objects that ran, in order
    not_implemented: list      # the Method objects listed but not run
    train_subjects: tuple
    test_subjects: tuple
    emotions: tuple
    levels: tuple
    n_vertices: int
    fit_seconds: dict = field(default_factory=dict)
    predict_seconds: dict = field(default_factory=dict)

    def overall(self, method: str) -> Row:
        for r in self.rows:
            if r.method == method and r.expression == OVERALL:
                return r
        raise KeyError(method)

    def row(self, method: str, expression: str, level) -> Row:
        for r in self.rows:
            if r.method == method and r.expression == expression and r.level == level:
                return r
        raise KeyError((method, expression, level))


def split_subjects(subjects, n_train: int):
    """The first ``n_train`` distinct subjects (in order of appearance) for training, the rest for testing."""
    subjects = list(dict.fromkeys(np.asarray(subjects).astype(str).tolist()))
    n_train = int(n_train)
    if n_train < 2:
        raise ValueError(f"need at least 2 training subjects, got {n_train}")
    if n_train >= len(subjects):
        raise ValueError(f"{n_train} training subjects leave none of the {len(subjects)} subjects to test on; "
                         f"train on fewer than {len(subjects)}")
    return tuple(subjects[:n_train]), tuple(subjects[n_train:])


def expression_codes(expressions) -> tuple:
    """BU-3DFE codes of emotions given as codes or names ("HA", "happiness"); ValueError on
    anything else, and on the neutral (the methods start from it)."""
    out = []
    for e in expressions:
        code = facs.expression_code(e)
        if code == facs.NEUTRAL:
            raise ValueError("the neutral is what the methods start from; choose emotions to predict")
        if code not in out:
            out.append(code)
    if not out:
        raise ValueError("no emotions to evaluate")
    return tuple(out)


def _check_codes(emotions, data: LabelledFaces):
    present = [c for c in facs.EXPRESSIONS if c != facs.NEUTRAL and c in set(data.expression.tolist())]
    if emotions is None:
        if not present:
            raise ValueError("the data have no expression faces besides the neutral")
        return tuple(present)
    codes = expression_codes(emotions)
    for code in codes:
        if code not in present:
            raise ValueError(f"the data have no {code} ({facs.EXPRESSIONS[code]}) faces")
    return codes


def evaluate(data, train_subjects, test_subjects, emotions=None, levels=None, methods=None,
             units: str = "cm", progress=None) -> Evaluation:
    """Train each method on ``train_subjects`` and measure, on ``test_subjects``, its
    predictions of every (emotion, level) face from the subject's neutral alone.

    data: a FaceSet or LabelledFaces; emotions: codes or names (default all
    present); levels: default all non-zero present; methods: names from ``METHODS``
    (default all; unimplemented ones are listed, not run). ``progress(text)`` is
    called as methods are fitted.
    """
    import time

    f = LabelledFaces.of(data)
    train, test = tuple(str(s) for s in train_subjects), tuple(str(s) for s in test_subjects)
    known = set(f.subject.tolist())
    for role, subs in (("training", train), ("test", test)):
        missing = [s for s in subs if s not in known]
        if missing:
            raise ValueError(f"{role} subjects {missing[:5]} are not in the data")
    if len(set(train)) < 2:
        raise ValueError(f"need at least 2 training subjects, got {len(set(train))}")
    if not test:
        raise ValueError("no test subjects: hold some out")
    both = sorted(set(train) & set(test))
    if both:
        raise ValueError(f"subjects {both[:5]} are both training and test subjects")
    emotions = _check_codes(emotions, f)
    present_levels = sorted(set(f.level[np.isin(f.expression, emotions)].tolist()))
    if levels is None:
        levels = tuple(present_levels)
    else:
        levels = tuple(int(l) for l in levels)
        bad = [l for l in levels if l not in present_levels]
        if bad:
            raise ValueError(f"levels {bad} are not in the data (it has {present_levels})")
    if not levels:
        raise ValueError("no intensity levels to evaluate")
    names = list(METHODS) if methods is None else list(methods)
    unknown = [n for n in names if n not in METHODS]
    if unknown:
        raise ValueError(f"unknown methods {unknown}; known: {', '.join(METHODS)}")
    chosen = [METHODS[n] for n in names]
    if not any(m.implemented for m in chosen):
        raise ValueError(f"none of the methods {names} is implemented yet")

    training = Training(f, train, emotions, levels, units)
    idx = training._index
    for s in train + test:
        if (s, facs.NEUTRAL, 0) not in idx:
            raise ValueError(f"subject {s} has no neutral face")

    result = Evaluation([], [m for m in chosen if m.implemented], [m for m in chosen if not m.implemented],
                        train, test, emotions, levels, int(f.vertices.shape[1]))
    cells = []
    for e in emotions:
        for l in levels:
            pairs = [(idx[(s, facs.NEUTRAL, 0)], idx[(s, e, l)]) for s in test if (s, e, l) in idx]
            if pairs:
                cells.append((e, l, np.array([a for a, _ in pairs]), np.array([b for _, b in pairs])))
    for m in result.methods:
        if progress:
            progress(f"fitting {m.label}")
        t0 = time.perf_counter()
        predict = m.fit(training)
        t1 = time.perf_counter()
        pooled = []
        for e, l, a, b in cells:
            pred = np.asarray(predict(f.vertices[a], e, l))
            if pred.shape != (len(a),) + f.vertices.shape[1:]:
                raise ValueError(f"method {m.name} predicted shape {pred.shape} for {len(a)} faces")
            err = vertex_errors_mm(pred, f.vertices[b], units)
            pooled.append(err.astype(np.float32))
            cell = ErrorStats.of(err)
            result.rows.append(Row(m.name, facs.expression_name(e), int(l), cell.mean_mm, cell.p95_mm, cell.n_faces))
        allerr = np.concatenate(pooled, axis=0)
        result.rows.append(Row(m.name, OVERALL, OVERALL, float(allerr.mean(dtype=np.float64)),
                               float(np.percentile(allerr, 95)), int(allerr.shape[0])))
        result.fit_seconds[m.name] = t1 - t0
        result.predict_seconds[m.name] = time.perf_counter() - t1
    return result


# --- writers -----------------------------------------------------------------------

def write_csv(result: Evaluation, path) -> None:
    """Long format, one row per method x expression x level (and each method's
    overall row, expression and level "all"); implemented methods only."""
    import csv
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(CSV_COLUMNS)
        for r in result.rows:
            w.writerow([r.method, r.expression, r.level, f"{r.mean_mm:.4f}", f"{r.p95_mm:.4f}", r.n_faces])


def read_csv(path) -> list:
    """The rows ``write_csv`` wrote, as Row objects."""
    import csv
    with open(path, newline="", encoding="utf-8") as fh:
        rd = csv.reader(fh)
        header = tuple(next(rd))
        if header != CSV_COLUMNS:
            raise ValueError(f"{path}: columns {header}, expected {CSV_COLUMNS}")
        return [Row(m, e, l if l == OVERALL else int(l), float(a), float(b), int(n)) for m, e, l, a, b, n in rd]


def overall_markdown(result: Evaluation) -> str:
    """The overall table: one row per method (unimplemented ones say so)."""
    lines = ["| method | mean error (mm) | 95th percentile (mm) | held-out faces |", "|---|---|---|---|"]
    for m in result.methods:
        r = result.overall(m.name)
        lines.append(f"| {m.label} | {r.mean_mm:.3f} | {r.p95_mm:.3f} | {r.n_faces} |")
    for m in result.not_implemented:
        lines.append(f"| {m.label} | {m.description or 'not yet implemented'} | | |")
    return "\n".join(lines)


def level_markdown(result: Evaluation, level) -> str:
    """Mean / 95th percentile per expression at one level: expressions down, methods across."""
    head = "| expression | " + " | ".join(m.label for m in result.methods) + " |"
    lines = [head, "|---|" + "---|" * len(result.methods)]
    for e in result.emotions:
        name = facs.expression_name(e)
        cells = []
        for m in result.methods:
            r = result.row(m.name, name, level)
            cells.append(f"{r.mean_mm:.2f} / {r.p95_mm:.2f}")
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def full_markdown(result: Evaluation) -> str:
    lines = ["| method | expression | level | mean (mm) | p95 (mm) | faces |", "|---|---|---|---|---|---|"]
    label = {m.name: m.label for m in result.methods}
    for r in result.rows:
        lines.append(f"| {label.get(r.method, r.method)} | {r.expression} | {r.level} | "
                     f"{r.mean_mm:.3f} | {r.p95_mm:.3f} | {r.n_faces} |")
    return "\n".join(lines)


def markdown_report(result: Evaluation, title: str = "Held-out expression prediction", notes=()) -> str:
    """The whole Markdown report: overall, per expression at the highest level, everything."""
    top = max(result.levels)
    parts = [
        f"# {title}", "",
        f"Trained on {len(result.train_subjects)} subjects, tested on {len(result.test_subjects)} unseen ones "
        f"({result.test_subjects[0]}…{result.test_subjects[-1]}); each prediction starts from the test "
        f"subject's neutral face alone. Per-vertex Euclidean error in millimetres over {result.n_vertices} "
        f"vertices; emotions {', '.join(result.emotions)}, levels {', '.join(map(str, result.levels))}.",
        *[str(n) for n in notes], "",
        "## Overall (all emotions and levels)", "", overall_markdown(result), "",
        f"## Per expression at level {top} (mean / 95th percentile, mm)", "", level_markdown(result, top), "",
        "## Every method, expression and level", "", full_markdown(result), "",
        "## Methods", "",
        *[f"- **{m.label}** (`{m.name}`): {m.description}" for m in result.methods + result.not_implemented],
        "",
    ]
    return "\n".join(parts)


def write_markdown(result: Evaluation, path, **kw) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(markdown_report(result, **kw))


def plot_errors(result: Evaluation, path) -> None:
    """Mean per-vertex error against level, a line per method, one panel per expression
    (the reference "no change" dashed grey). Needs matplotlib (requirements-eval.txt)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(result.emotions)
    cols = min(3, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows + 0.6), squeeze=False)
    colours = iter(plt.rcParams["axes.prop_cycle"].by_key()["color"])
    style = {m.name: ({"color": "0.55", "linestyle": "--", "marker": "."} if m.name == "no-change"
                      else {"color": next(colours), "linestyle": "-", "marker": "o"}) for m in result.methods}
    for k, e in enumerate(result.emotions):
        ax = axes[k // cols][k % cols]
        name = facs.expression_name(e)
        for m in result.methods:
            ax.plot(result.levels, [result.row(m.name, name, l).mean_mm for l in result.levels],
                    label=m.label, **style[m.name])
        ax.set_title(name)
        ax.set_xticks(result.levels)
        ax.set_xlabel("intensity level")
        if k % cols == 0:
            ax.set_ylabel("mean per-vertex error (mm)")
        ax.set_ylim(0, None)
        ax.grid(alpha=0.3)
    for k in range(n, rows * cols):
        axes[k // cols][k % cols].axis("off")
    handles, labels = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(len(labels), 3), fontsize=8, frameon=False)
    fig.suptitle(f"Predicting unseen subjects' expressions from their neutral face: {len(result.test_subjects)} "
                 f"test subjects, {len(result.train_subjects)} training (SIMULATED data)", fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 0.96))
    fig.savefig(path, dpi=110)
    plt.close(fig)


# --- do the active shape model's modes group by expression? ---------------------

@dataclass(frozen=True)
class ModeGrouping:
    mode: int                 # 0-based
    explained: float          # fraction of the total variance
    by_expression: float      # fraction of the mode's coefficient variance explained by expression x level
    by_subject: float         # ... by subject


def mode_grouping(shape_model, data, n_modes: int = 3) -> list:
    """For the leading modes of a ``ShapeModel``, how much of each coefficient's
    variance over ``data``'s faces the expression (class and level) explains,
    and how much the subject: eta squared, between-group over total variance."""
    f = LabelledFaces.of(data)
    k = min(int(n_modes), shape_model.modes.shape[0])
    M = shape_model.modes[:k].reshape(k, -1).astype(np.float64)
    X = f.vertices.reshape(len(f.subject), -1)
    b = np.concatenate([(X[i:i + 256].astype(np.float64) - shape_model.mean.reshape(1, -1)) @ M.T
                        for i in range(0, X.shape[0], 256)])  # (N, k) coefficients, in chunks

    def eta2(groups, col):
        total = np.var(col)
        if total <= 0:
            return 0.0
        keys, inv = np.unique(groups, return_inverse=True)
        means = np.bincount(inv, col) / np.bincount(inv)
        return float(np.var(means[inv]) / total)

    cell = np.char.add(np.char.add(f.expression.astype(str), "_"), f.level.astype(str))
    return [ModeGrouping(i, float(shape_model.explained[i]), eta2(cell, b[:, i]), eta2(f.subject, b[:, i]))
            for i in range(k)]


# --- real faces: the face-poses person (facetensor_lab.face_poses) ----------------------
#
# Every method, trained on the simulated set, predicts the real person's expressions
# from their registered neutral. The nine real expressions are mapped onto BU-3DFE's
# emotions by face_poses.EMOTION_OF and predicted at the highest level (the real poses
# have no levels; they are the person's full expressions). Errors are over the template
# vertices the real mask covers.

@dataclass(frozen=True)
class RealRow:
    method: str
    expression: str     # the real pose's name, or an emotion's name for a pooled row
    emotion: str        # the BU-3DFE code it is predicted as
    mean_mm: float
    p95_mm: float
    no_change_mean_mm: float   # the unchanged neutral's error on the same pose(s): the expression's size
    no_change_p95_mm: float


@dataclass
class RealEvaluation:
    rows: list          # RealRow per method x pose, then per method x emotion (pooled)
    methods: list       # Method objects, in order
    level: int
    n_covered: int
    scale: float
    train_subjects: tuple
    failed: dict = field(default_factory=dict)   # method name -> why it could not predict the real face

    def row(self, method: str, expression: str) -> RealRow:
        for r in self.rows:
            if r.method == method and r.expression == expression:
                return r
        raise KeyError((method, expression))


def pooled_label(code: str) -> str:
    """The row that pools every real pose mapped onto emotion ``code``."""
    return f"all {facs.expression_name(code)} poses"


def evaluate_real(data, train_subjects, poses, methods=None, level: int | None = None,
                  units: str = "cm", progress=None) -> RealEvaluation:
    """Train each method on ``train_subjects`` of the simulated ``data`` (a FaceSet of the
    ICT face area) and predict each of ``poses``' (a ``face_poses.FacePoses``) mapped
    expressions from its neutral, at ``level`` (default the highest in the data)."""
    from .face_poses import EMOTION_OF

    f = LabelledFaces.of(data)
    if f.vertices.shape[1] != poses.faces.shape[1]:
        raise ValueError(f"the simulated faces have {f.vertices.shape[1]} vertices, the real ones "
                         f"{poses.faces.shape[1]}: simulate the face area")
    mapped = [(n, EMOTION_OF[n]) for n in poses.expressions if n in EMOTION_OF]
    emotions = tuple(c for c in facs.EMOTIONS if c in {c for _, c in mapped})
    levels = tuple(sorted(set(f.level[np.isin(f.expression, emotions)].tolist())))
    level = max(levels) if level is None else int(level)
    names = list(METHODS) if methods is None else list(methods)
    chosen = [METHODS[n] for n in names if METHODS[n].implemented]
    training = Training(f, tuple(str(s) for s in train_subjects), emotions, levels, units)
    keep = poses.covered
    neutral = poses.neutral[None].astype(np.float64)
    truth = {n: poses.expression(n)[None].astype(np.float64) for n, _ in mapped}

    def stats(pred_by_pose, pose_names):
        err = np.concatenate([vertex_errors_mm(pred_by_pose[n], truth[n], units)[:, keep] for n in pose_names])
        return ErrorStats.of(err)

    reference = {n: neutral for n, _ in mapped}
    result = RealEvaluation([], chosen, level, int(keep.sum()), float(poses.scale), training.subjects)
    for m in chosen:
        if progress:
            progress(f"real face: fitting {m.label}")
        predict = m.fit(training)
        try:
            pred = {n: np.asarray(predict(neutral, code, level), np.float64) for n, code in mapped}
        except ValueError as e:  # e.g. a spline through template points the registration put together
            result.failed[m.name] = str(e)
            continue
        groups = [([n], n, c) for n, c in mapped] + [([n for n, c2 in mapped if c2 == c], pooled_label(c), c)
                                                    for c in emotions]
        for pose_names, label, code in groups:
            s, s0 = stats(pred, pose_names), stats(reference, pose_names)
            result.rows.append(RealRow(m.name, label, code, s.mean_mm, s.p95_mm, s0.mean_mm, s0.p95_mm))
    return result


def real_markdown(result: RealEvaluation, poses) -> str:
    """Per pose and per emotion: each method's mean / p95 error beside the unchanged neutral's,
    and a plain statement of which methods do not beat the mean displacement."""
    from .face_poses import EMOTION_OF
    shown = [m for m in result.methods if m.name != "no-change" and m.name not in result.failed]
    head = "| pose (as emotion) | neutral unchanged | " + " | ".join(m.label for m in shown) + " |"
    lines = [head, "|---|---|" + "---|" * len(shown)]
    labels = [n for n in poses.expressions if n in EMOTION_OF] + \
        [pooled_label(c) for c in facs.EMOTIONS if c in set(EMOTION_OF.values())]
    for label in labels:
        r0 = result.row(shown[0].name, label)
        cells = []
        for m in shown:
            r = result.row(m.name, label)
            bold = "**" if r.mean_mm < r0.no_change_mean_mm else ""
            cells.append(f"{bold}{r.mean_mm:.2f}{bold} / {r.p95_mm:.2f}")
        what = f"{label} ({facs.expression_name(r0.emotion)})" if label in EMOTION_OF else label
        lines.append(f"| {what} | {r0.no_change_mean_mm:.2f} / {r0.no_change_p95_mm:.2f} | " + " | ".join(cells) + " |")
    verdicts = []
    if "mean-displacement" in {m.name for m in result.methods}:
        for m in shown:
            if m.name == "mean-displacement":
                continue
            beats = [label for label in labels
                     if result.row(m.name, label).mean_mm < result.row("mean-displacement", label).mean_mm]
            poses_beaten = [b for b in beats if b in EMOTION_OF]
            n_poses = sum(1 for l in labels if l in EMOTION_OF)
            if not poses_beaten:
                verdicts.append(f"- {m.label} does **not** beat the mean displacement on any real pose.")
            else:
                verdicts.append(f"- {m.label} beats the mean displacement on {len(poses_beaten)} of {n_poses} "
                                f"poses ({', '.join(poses_beaten)}).")
    verdicts += [f"- {METHODS[name].label} could not predict the real face: {why}"
                 for name, why in result.failed.items()]
    return "\n".join(lines + [""] + verdicts)


# --- symmetry of controls ----------------------------------------------------------------

@dataclass(frozen=True)
class ControlSymmetry:
    control: str
    asymmetry_mm: float   # mean |d - mirror(d)| of the control's displacement at t = 1
    mean_mm: float        # its mean displacement


def control_symmetry(data, train_subjects, mirror, emotions=facs.EMOTIONS, units: str = "cm") -> list:
    """Each control's mirror asymmetry against its size at t = 1: the mean displacement at
    level 4, the two-class direction (neutral vs the emotion, all levels) and the tensor's
    neutral -> emotion direction, fitted plainly and with the mirror images
    (``fit_tensor(mirror=...)``)."""
    from facetensor.data.mirror import mirror_asymmetry
    from facetensor.model.tensor import fit_tensor
    from facetensor.model.two_class import fit_two_class

    f = LabelledFaces.of(data)
    keep = np.isin(f.subject, list(train_subjects)) & (np.isin(f.expression, [facs.NEUTRAL, *emotions]))
    V, S, E, L = f.vertices[keep], f.subject[keep], f.expression[keep], f.level[keep]
    mm = MM_PER[units]

    def sym(name, d):
        d = np.asarray(d, np.float64)
        return ControlSymmetry(name, float(mirror_asymmetry(d, mirror)) * mm,
                               float(np.linalg.norm(d, axis=1).mean()) * mm)

    fit = dict(class_names=facs.EXPRESSIONS, pairs=[(facs.NEUTRAL, e) for e in emotions], units=units)
    plain, mirrored = fit_tensor(V, S, E, L, **fit), fit_tensor(V, S, E, L, mirror=mirror, **fit)
    out = []
    ne = V[E == facs.NEUTRAL].astype(np.float64)
    for e in emotions:
        name = facs.expression_name(e)
        top = max(L[E == e])
        out.append(sym(f"{name}: mean displacement, level {top}",
                       (V[(E == e) & (L == top)].astype(np.float64) - ne).mean(0)))
        idx = np.flatnonzero((E == facs.NEUTRAL) | (E == e))
        tc = fit_two_class(V[idx], np.where(E[idx] == e, name, "neutral"), ("neutral", name), units=units)
        out.append(sym(f"{name}: two-class", tc.delta))
        out.append(sym(f"{name}: tensor", plain.pair("neutral", name).delta))
        out.append(sym(f"{name}: tensor with mirror images", mirrored.pair("neutral", name).delta))
    return out
