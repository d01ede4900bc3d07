"""The tensor expression model: HOSVD of subjects x expressions x levels x
points, pairwise discriminant directions between expression classes, and
personalised (multilinear) synthesis from a new subject's neutral face.

The numerics run in the native core (``_native.model.pca``,
``_native.model.tensor_expression_model``); this module arranges the faces into the
tensor, names everything, and stores the model.

Arrangement. Mode 0 is the subject, mode 1 the expression class (neutral
first), mode 2 the intensity level. Neutral has no intensity (BU-3DFE gives
it level 0), so its one face is placed at every level: the neutral "at
intensity l" is the neutral. The points mode is the PCA basis of the faces
(the points-mode SVD of the centred data), truncated to ``points_energy``.

Pairwise directions. For each pair of classes, two-class PCA + mLDA on
identity-normalised features: the low-rank reconstruction of each face minus
its subject's mean over all cells. At full rank that is the face minus the
subject's mean face. A direction is stored in the PCA basis and taken back to
vertex space on use; ``pair(a, b)`` returns it as a ``TwoClassModel``, so
everything that takes a two-class model (synthesis, Blender controls) takes it.

Personalised synthesis (after Vlasic et al. 2005). With the core Z and the
class and level factors, the neutral of a subject with coefficients w is
B_NE^T w, and its expression e at level l is B_{e,l}^T w. From a new
neutral face w is the (ridge-regularised) least-squares fit, and the
prediction adds B_{e,l}^T w - B_NE^T w to the actual neutral. Intensity t
is piecewise linear over 0 (neutral), 1, ..., 4 and linear beyond.

Speed. Taking a PCA-basis vector to vertex space reads all the (r, 3n)
components (tens of milliseconds at BU-3DFE size), so what synthesis needs
is taken there once and kept: ``pair()`` keeps each direction's vertex
form, a personalised subject each expression's displacement at every level
knot, and synthesis is then a weighted sum of two stored faces.
"""
from __future__ import annotations

import dataclasses
import functools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from itertools import combinations
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from .. import _native
from ..data.facs import NEUTRAL
from ..errors import InputError
from . import model_file
from .asm import PCA, _pca
from .inputs import faces_array, labels_array, sample_matrix
from .two_class import TwoClassModel

if TYPE_CHECKING:
    from ..data.mirror import MirrorMap

KIND = "tensor_expression"
_ROWS = 128  # components rows per block when they are used in double precision (128 x 3n doubles)


def _basis_product(w: np.ndarray, components: np.ndarray) -> np.ndarray:
    """w (k, r) @ components (r, d) in double precision, a block of float32 rows at a time
    (no double copy of all the components)."""
    out = np.zeros((w.shape[0], components.shape[1]))
    for i in range(0, components.shape[0], _ROWS):
        out += w[:, i:i + _ROWS] @ components[i:i + _ROWS].astype(np.float64)
    return out


def _basis_coordinates(components: np.ndarray, x: np.ndarray) -> np.ndarray:
    """components (r, d) @ x (d,) in double precision, a block of rows at a time."""
    return np.concatenate([components[i:i + _ROWS].astype(np.float64) @ x
                           for i in range(0, components.shape[0], _ROWS)]) if len(components) else np.zeros(0)


@dataclass(frozen=True)
class PairStats:
    """One pair of classes: the direction between them in the PCA basis and each class's spread along it."""
    w: np.ndarray          # (r,) unit direction in the PCA basis, from class a towards b
    means: tuple           # class a, class b: mean identity-normalised feature along w
    sds: tuple
    sizes: tuple
    n_modes: int
    n_raised: int


@dataclass(frozen=True)
class TensorModel:
    """The HOSVD tensor model: subject, expression and level factors on a PCA basis, with pairwise directions."""
    kind: ClassVar[str] = KIND  # the model file's kind (model/__init__.py: load_model)
    classes: tuple         # expression class names, mode 1; classes[0] is the neutral
    levels: tuple          # intensity levels, mode 2
    subjects: tuple        # training subjects, mode 0
    mean: np.ndarray       # (n, 3) float32
    components: np.ndarray  # (r, 3n) float32, orthonormal rows: the points-mode basis
    variances: np.ndarray  # (r,) PCA variances of those modes
    subject_factor: np.ndarray  # (S, r_s)
    class_factor: np.ndarray    # (E, r_e)
    level_factor: np.ndarray    # (L, r_l)
    core: np.ndarray            # (r_s, r_e, r_l, r)
    feature_cell_means: np.ndarray  # (E, L, r) mean identity-normalised feature per cell
    pairs: dict = field(repr=False)  # (a, b) -> PairStats
    relative_error: float = 0.0   # ||T - T^|| / ||T||, T the (replicated-neutral) data tensor
    neutral_noise: float = 1.0    # variance of the neutral fit in personalise (chosen at fit time)
    points_energy: float = 1.0    # fraction of the variance the points basis keeps
    units: str = "cm"
    source: str = ""

    @property
    def vertex_count(self) -> int:
        return int(self.mean.shape[0])

    @property
    def neutral(self) -> str:
        return self.classes[0]

    def class_index(self, name: str) -> int:
        try:
            return self.classes.index(name)
        except ValueError:
            raise InputError(f"class {name!r} is not in the model ({', '.join(self.classes)})") from None

    def to_vertices(self, w: np.ndarray) -> np.ndarray:
        """A PCA-basis vector (or (k, r) rows) as (…, n, 3) vertex displacements."""
        w = np.asarray(w, np.float64)
        out = _basis_product(w.reshape(-1, w.shape[-1]), self.components)
        return out.reshape(*w.shape[:-1], self.vertex_count, 3)

    def _oriented(self, a: str, b: str):
        """The stored pair of ``a`` and ``b`` and the sign that orients it from a to b."""
        ia, ib = self.class_index(a), self.class_index(b)
        if (ia, ib) in self.pairs:
            return self.pairs[(ia, ib)], 1.0
        if (ib, ia) in self.pairs:
            return self.pairs[(ib, ia)], -1.0
        raise InputError(f"the model has no direction between {a!r} and {b!r}")

    @functools.cached_property
    def unit_directions(self) -> dict[tuple[int, int], np.ndarray]:
        """Stored pair key -> its unit vertex-space direction (n, 3) float32: derived from the
        fields (which never change) on first use, not part of the model."""
        out = {}
        for key, p in self.pairs.items():
            v = self.to_vertices(p.w).astype(np.float32)
            v /= np.linalg.norm(v)
            out[key] = v
        return out

    def pair(self, a: str, b: str) -> TwoClassModel:
        """The discriminant direction from class ``a`` to ``b`` as a two-class model.

        Its class means and sds are those of the identity-normalised features
        along the direction; its ``delta`` and ``control_range`` are what a
        control needs.
        """
        p, sign = self._oriented(a, b)
        ia, ib = self.class_index(a), self.class_index(b)
        key = (ia, ib) if sign > 0 else (ib, ia)  # as stored; the other way round negates it (exactly)
        v = self.unit_directions[key] * np.float32(sign)  # a new array: the caller's to change
        flip = (lambda t: t) if sign > 0 else (lambda t: tuple(reversed(t)))
        means = p.means if sign > 0 else tuple(-m for m in reversed(p.means))
        return TwoClassModel(classes=(a, b), mean=self.mean, direction=v, class_means=tuple(means),
                             class_sds=flip(p.sds), class_sizes=tuple(int(s) for s in flip(p.sizes)),
                             n_modes=p.n_modes, n_raised=p.n_raised, units=self.units,
                             source=f"tensor model: {self.source}").checked()

    def level_position(self, a: str, b: str, level: int) -> float:
        """Where class ``b``'s training faces at ``level`` sit on the a -> b control (0 = a's mean, 1 = b's)."""
        p, sign = self._oriented(a, b)
        m = self.pair(a, b)
        z = float(self.feature_cell_means[self.class_index(b), list(self.levels).index(level)] @ (sign * p.w))
        return (z - m.class_means[0]) / m.separation

    # --- personalised synthesis -------------------------------------------------

    def _cell_basis(self, e: int, level_row: np.ndarray) -> np.ndarray:
        """B (r_s, r): the score-space face of subject coefficients w is w @ B."""
        return np.einsum("j,k,sjkr->sr", self.class_factor[e], level_row, self.core)

    def personalise(self, neutral: np.ndarray) -> Personalised:
        """Estimate a new subject's coefficients from its neutral face ((n, 3), the model's topology).

        A maximum a posteriori fit: the training subjects' coefficients give the
        prior (their mean and covariance), ``neutral_noise`` the likelihood's
        variance, chosen at fit time by leave-one-subject-out prediction of the
        training subjects' expressions. A large noise falls back to the average
        subject (the mean displacement), a small one to plain least squares.
        """
        neutral = np.asarray(neutral, np.float64)
        if neutral.shape != self.mean.shape:
            raise InputError(f"neutral face has shape {neutral.shape}, the model needs {self.mean.shape}")
        if not np.isfinite(neutral).all():
            raise InputError("the neutral face has NaN or infinite coordinates")
        y = _basis_coordinates(self.components, (neutral - self.mean).ravel())
        B = self._cell_basis(0, self.level_factor.mean(0))
        w = map_coefficients(B, y, self.subject_factor, self.neutral_noise)
        return Personalised(self, neutral, w, B)

    # --- files -----------------------------------------------------------------

    def save(self, path) -> None:
        keys = sorted(self.pairs)
        model_file.save(path, KIND, {
            "classes": np.array(self.classes), "levels": np.array(self.levels, np.int64),
            "subjects": np.array(self.subjects), "mean": self.mean, "components": self.components,
            "variances": self.variances, "subject_factor": self.subject_factor,
            "class_factor": self.class_factor, "level_factor": self.level_factor, "core": self.core,
            "feature_cell_means": self.feature_cell_means,
            "pair_classes": np.array(keys, np.int64).reshape(-1, 2),
            "pair_directions": np.array([self.pairs[k].w for k in keys]).reshape(len(keys), -1),
            "pair_stats": np.array([[*self.pairs[k].means, *self.pairs[k].sds] for k in keys]).reshape(-1, 4),
            "pair_counts": np.array([[*self.pairs[k].sizes, self.pairs[k].n_modes, self.pairs[k].n_raised]
                                     for k in keys], np.int64).reshape(-1, 4),
            "relative_error": np.array(self.relative_error), "points_energy": np.array(self.points_energy),
            "neutral_noise": np.array(self.neutral_noise),
            "units": np.array(self.units), "source": np.array(self.source),
        })

    @classmethod
    def load(cls, path) -> TensorModel:
        f = model_file.load(path, KIND)
        classes = tuple(str(c) for c in f.array("classes", str, ndim=1))
        levels = tuple(int(v) for v in f.array("levels", np.int64, ndim=1))
        subjects = tuple(str(s) for s in f.array("subjects", str, ndim=1))
        mean = f.array("mean", np.float32, ndim=2)
        n = mean.shape[0]
        f.array("mean", np.float32, shape=(n, 3))
        components = f.array("components", np.float32, ndim=2)
        r = components.shape[0]
        f.array("components", np.float32, shape=(r, 3 * n))
        core = f.array("core", np.float64, ndim=4)
        rs, re, rl, _ = core.shape
        f.array("core", np.float64, shape=(rs, re, rl, r))
        pc = f.array("pair_classes", np.int64, ndim=2)
        P = pc.shape[0]
        pw = f.array("pair_directions", np.float64, shape=(P, r))
        ps = f.array("pair_stats", np.float64, shape=(P, 4))
        pn = f.array("pair_counts", np.int64, shape=(P, 4))
        if P and (pc.min() < 0 or pc.max() >= len(classes)):
            raise InputError(f"{path}: field 'pair_classes' refers to classes the model does not have", path=path)
        return cls(
            classes=classes, levels=levels, subjects=subjects, mean=mean, components=components,
            variances=f.array("variances", np.float64, shape=(r,)),
            subject_factor=f.array("subject_factor", np.float64, shape=(len(subjects), rs)),
            class_factor=f.array("class_factor", np.float64, shape=(len(classes), re)),
            level_factor=f.array("level_factor", np.float64, shape=(len(levels), rl)),
            core=core,
            feature_cell_means=f.array("feature_cell_means", np.float64, shape=(len(classes), len(levels), r)),
            pairs={(int(a), int(b)): PairStats(pw[i], (ps[i, 0], ps[i, 1]), (ps[i, 2], ps[i, 3]),
                                               (int(pn[i, 0]), int(pn[i, 1])), int(pn[i, 2]), int(pn[i, 3]))
                   for i, (a, b) in enumerate(pc)},
            relative_error=float(f.array("relative_error", np.float64, shape=())),
            points_energy=float(f.array("points_energy", np.float64, shape=())),
            neutral_noise=float(f.array("neutral_noise", np.float64, shape=())),
            units=str(f.array("units", str, shape=())), source=str(f.array("source", str, shape=())),
        )


@dataclass(frozen=True)
class Personalised:
    """A new subject in the tensor model, known from its neutral face."""
    model: TensorModel
    neutral: np.ndarray     # (n, 3) the subject's own neutral
    coefficients: np.ndarray  # (r_s,)
    neutral_basis: np.ndarray  # (r_s, r)

    def _level_row(self, t: float):
        """The level factor at intensity t, piecewise linear over 0 (neutral), levels, linear beyond."""
        m = self.model
        knots = np.array((0,) + tuple(m.levels), float)
        rows = np.vstack([m.level_factor.mean(0), m.level_factor])
        if t <= knots[-1]:
            i = int(np.clip(np.searchsorted(knots, t) - 1, 0, len(knots) - 2))
        else:
            i = len(knots) - 2
        f = (t - knots[i]) / (knots[i + 1] - knots[i])
        return i, f, rows

    @functools.cached_property
    def knots(self) -> dict[int, np.ndarray]:
        """Class index e >= 1 -> (L + 1, n, 3): the displacement from the neutral at each knot of t
        (knot 0 is the neutral itself, the others class e at a level); derived from the fields
        (which never change) on first use."""
        m = self.model
        rows = np.vstack([m.level_factor.mean(0), m.level_factor])
        y0 = self.coefficients @ self.neutral_basis
        out = {}
        for e in range(1, len(m.classes)):
            ys = np.array([self.coefficients @ m._cell_basis(e, rows[k]) - y0 for k in range(1, len(rows))])
            out[e] = np.concatenate([np.zeros((1, m.vertex_count, 3)), m.to_vertices(ys)])
        return out

    def expression(self, name: str, t: float) -> np.ndarray:
        """(n, 3) this subject's ``name`` at intensity t (0 neutral, 1-4 the levels, beyond extrapolates)."""
        m = self.model
        e = m.class_index(name)
        if e == 0:
            return self.neutral.copy()
        i, f, _ = self._level_row(float(t))
        knots = self.knots[e]
        # linear in the scores, so linear in the vertex-space displacements
        return self.neutral + (1 - f) * knots[i] + f * knots[i + 1]


def map_coefficients(B: np.ndarray, y: np.ndarray, prior_rows: np.ndarray, noise: float) -> np.ndarray:
    """argmax of N(w; mean, cov of prior_rows) N(y; B^T w, noise I): (r_s,)."""
    mu, C_inv = _prior(prior_rows)
    # w = mu + C B (B^T C B + noise I)^-1 (y - B^T mu), in the small r_s x r_s form
    A = C_inv + B @ B.T / noise
    return mu + np.linalg.solve(A, B @ (y - B.T @ mu) / noise)


def _prior_covariance(prior_rows: np.ndarray):
    """The prior's mean and covariance (slightly regularised) from subject coefficient rows."""
    mu = prior_rows.mean(0)
    C = np.cov(prior_rows, rowvar=False).reshape(len(mu), len(mu))
    C += 1e-9 * max(np.trace(C), 1e-300) / len(mu) * np.eye(len(mu))
    return mu, C


def _prior(prior_rows: np.ndarray):
    """The prior's mean and inverse covariance."""
    mu, C = _prior_covariance(prior_rows)
    return mu, np.linalg.inv(C)


def _choose_neutral_noise(model: TensorModel, scores: np.ndarray) -> float:
    """Leave-one-subject-out: the noise that best predicts each training subject's
    expressions (all cells, in the PCA basis) from its neutral, with the prior of the others."""
    S, E, L = len(model.subjects), len(model.classes), len(model.levels)
    T = scores.reshape(S, E, L, -1)
    B0 = model._cell_basis(0, model.level_factor.mean(0))
    # D[:, e, l]: change of basis from the neutral to class e + 1 at level l, as (r_s, (E-1) L r)
    r_s, r_e, r_l, r = model.core.shape
    weights = np.einsum("ej,lk->eljk", model.class_factor[1:], model.level_factor).reshape(-1, r_e * r_l)
    D = (np.matmul(weights, model.core.reshape(r_s, r_e * r_l, r)) - B0[:, None, :]).reshape(r_s, -1)
    truth = (T[:, 1:] - T[:, :1]).reshape(S, -1)  # each subject's displacements in the PCA basis
    # sum_i |w_i D - truth_i|^2 = sum_i w_i (D D^T) w_i - 2 w_i (D truth_i) + |truth_i|^2: the large
    # products once, then each noise costs O(S r_s^2) (the error stays a sizeable part of |truth|^2)
    DDt, Dtruth, truth2 = D @ D.T, D @ truth.T, float(np.vdot(truth, truth))
    scale = np.trace(B0.T @ B0) / B0.shape[1]
    # map_coefficients for every held-out subject at every noise, from one decomposition per subject:
    # with C = K K^T and K^T B B^T K = Q diag(lam) Q^T, (C^-1 + B B^T / noise)^-1 b / noise
    # = K Q diag(1 / (noise + lam)) Q^T K^T b.
    priors = [_prior_covariance(np.delete(model.subject_factor, i, axis=0)) for i in range(S)]
    mus, K = np.array([p[0] for p in priors]), np.linalg.cholesky(np.array([p[1] for p in priors]))
    lam, Q = np.linalg.eigh(np.swapaxes(K, 1, 2) @ (B0 @ B0.T) @ K)
    P = K @ Q
    c = np.einsum("sji,sj->si", P, np.einsum("sr,ir->si", T[:, 0, 0] - mus @ B0, B0))  # (KQ)^T B (y - B^T mu)
    best, best_err = scale, np.inf
    for noise in scale * np.logspace(-6, 2, 9):
        W = mus + np.einsum("sij,sj->si", P, c / (noise + lam))
        err = float(np.sum((W @ DDt) * W) - 2 * np.trace(W @ Dtruth) + truth2)
        if err < best_err:
            best, best_err = noise, err
    return float(best)


@dataclass(frozen=True)
class TensorFitOptions:
    """How ``fit_tensor`` chooses the cells of the tensor and fits it.

    ``classes`` (codes, the neutral first; None: all present) and ``use_levels``
    (None: all non-zero present) choose the cells; ``neutral`` is the neutral's
    code. Every subject needs every cell; with ``drop_incomplete`` subjects that
    lack one are left out, otherwise it is an error naming them. ``ranks`` for the
    subject, class and level modes (-1 full), ``energy`` likewise as a fraction;
    ``points_energy`` truncates the PCA basis. ``pairs``: "all", or the (a, b)
    class codes to find directions between. ``class_names`` maps codes to the
    names the model uses (e.g. facs.EXPRESSIONS); ``units`` and ``source`` are
    stored on the model. ``mirror``: a ``facetensor.data.mirror.MirrorMap`` of the faces'
    template: every subject's mirror image joins the training set as another subject, so each
    pairwise direction is left-right symmetric (a discriminant direction otherwise turns the
    sample's small average lean to one side into a one-sided control; docs/evaluation.md,
    "Symmetry of controls").
    """
    classes: Sequence[str] | None = None
    use_levels: Sequence[int] | None = None
    neutral: str = NEUTRAL
    ranks: Sequence[int] = (-1, -1, -1)
    energy: float = 1.0
    points_energy: float = 0.99999
    pairs: str | Iterable = "all"
    drop_incomplete: bool = False
    class_names: dict | None = None
    units: str = "cm"
    source: str = ""
    mirror: MirrorMap | None = None


@dataclass(frozen=True)
class _TensorCells:
    """The data tensor's cells: per cell (subject, class, level, in that nesting) the face that fills it."""
    subjects: list        # the complete subjects, mode 0
    classes: list         # mode 1, the neutral first
    levels: list          # mode 2
    faces: list           # (S E L,) face index per cell; the neutral's one face at every level
    cells: list           # [subject, class, level] index lists, one entry per cell


def fit_tensor(faces: np.ndarray, subjects: Sequence, expressions: Sequence, levels: Sequence,
               options: TensorFitOptions | None = None, *, pca: PCA | None = None,
               **overrides) -> TensorModel:
    """Fit the tensor model to faces in correspondence.

    faces (N, n, 3); per face its subject, expression code and level (0 for
    neutral). ``options`` (default ``TensorFitOptions()``) may be adjusted by
    keyword, e.g. ``fit_tensor(faces, s, e, l, classes=["NE", "HA"], drop_incomplete=True)``;
    see ``TensorFitOptions`` for what they choose. ``pca``:
    ``asm.fit_pca(faces, component_energy=points_energy)`` of these same faces, to
    reuse (e.g. with ``fit_discriminant``); every face must then be a cell of the tensor.
    """
    o = _fit_options(options, overrides)
    faces = faces_array(faces)
    N = faces.shape[0]
    subjects, expressions = labels_array(subjects, N, "subjects"), labels_array(expressions, N, "expressions")
    levels = labels_array(levels, N, "levels").astype(np.int64)
    if o.mirror is not None:
        if pca is not None:
            raise InputError("fit_tensor: a shared pca cannot be used with mirror (the mirror images join the faces)")
        from ..data.mirror import with_mirror_images
        faces, subjects, expressions, levels = with_mirror_images(faces, subjects, o.mirror, expressions, levels)
    classes, use_levels = _chosen_classes_and_levels(expressions, levels, o)
    t = _tensor_cells(subjects, expressions, levels, classes, use_levels, o)
    rows = sorted(set(t.faces))  # the faces in the tensor, each once (the neutral fills L cells)
    mean, components, variances, row_scores = _points_basis(faces, rows, o.points_energy, pca)
    k = components.shape[0]
    row_of_face = {i: j for j, i in enumerate(rows)}
    scores_full = row_scores[[row_of_face[i] for i in t.faces]]
    scores = np.ascontiguousarray(scores_full[:, :k])
    r = _native_tensor_fit(scores, t, o)
    n = faces.shape[1]
    names = o.class_names or {}
    factors = r.hosvd.factors
    model = TensorModel(
        classes=tuple(names.get(c, c) for c in classes), levels=tuple(use_levels), subjects=tuple(t.subjects),
        mean=mean.reshape(n, 3).astype(np.float32), components=components,
        variances=variances[:k], subject_factor=factors[0], class_factor=factors[1],
        level_factor=factors[2], core=r.hosvd.core,
        feature_cell_means=r.feature_cell_means.reshape(len(classes), len(use_levels), k),
        pairs=_pair_stats(r.pairs), relative_error=_whole_tensor_error(r.relative_error, scores, scores_full),
        points_energy=float(variances[:k].sum() / max(variances.sum(), 1e-300)),
        units=o.units, source=o.source)
    if len(t.subjects) > 2:  # leave-one-subject-out needs two subjects besides the one left out
        model = dataclasses.replace(model, neutral_noise=_choose_neutral_noise(model, scores))
    return model


def _fit_options(options: TensorFitOptions | None, overrides: dict) -> TensorFitOptions:
    """``options`` (or the defaults) with the keyword arguments of ``fit_tensor`` applied."""
    if options is not None and not isinstance(options, TensorFitOptions):
        raise TypeError(f"fit_tensor: options must be a TensorFitOptions, not {type(options).__name__}")
    known = {f.name for f in dataclasses.fields(TensorFitOptions)}
    unknown = sorted(set(overrides) - known)
    if unknown:
        raise TypeError(f"fit_tensor() got unexpected keyword argument(s) {', '.join(unknown)}; "
                        f"TensorFitOptions has {', '.join(sorted(known))}")
    return dataclasses.replace(options or TensorFitOptions(), **overrides)


def _chosen_classes_and_levels(expressions: np.ndarray, levels: np.ndarray, o: TensorFitOptions):
    """The classes (the neutral first) and the levels of the tensor, checked against the faces there are."""
    neutral = o.neutral
    present = list(dict.fromkeys(expressions))
    if neutral not in present:
        raise InputError(f"no {neutral!r} (neutral) faces: the tensor model needs each subject's neutral")
    classes = [neutral] + [c for c in present if c != neutral] if o.classes is None else list(o.classes)
    if classes[0] != neutral:
        raise InputError(f"the first class must be the neutral {neutral!r}, got {classes[0]!r}")
    unknown = [c for c in classes if c not in present]
    if unknown:
        raise InputError(f"classes {unknown} have no faces")
    if len(classes) < 2:
        raise InputError("the tensor model needs the neutral and at least one expression")
    use_levels = sorted({int(l) for l in levels[expressions != neutral]}) if o.use_levels is None else \
        [int(l) for l in o.use_levels]
    if not use_levels or min(use_levels) < 1:
        raise InputError(f"levels must be 1 or more (neutral is level 0), got {use_levels}")
    return classes, use_levels


def _tensor_cells(subjects, expressions, levels, classes, use_levels, o: TensorFitOptions) -> _TensorCells:
    """Which face fills each cell of the tensor: a cell with two faces is an error, and so is a
    subject missing a cell, unless ``drop_incomplete`` leaves such subjects out."""
    neutral = o.neutral
    index = _cell_faces(subjects, expressions, levels, classes, use_levels, neutral)
    keep = _complete_subjects(index, list(dict.fromkeys(subjects)), classes, use_levels, o)
    faces, cells = [], [[], [], []]
    for si, s in enumerate(keep):
        for ei, e in enumerate(classes):
            for li, l in enumerate(use_levels):
                faces.append(index[(s, e, 0 if e == neutral else l)])
                cells[0].append(si), cells[1].append(ei), cells[2].append(li)
    return _TensorCells(keep, classes, use_levels, faces, cells)


def _cell_faces(subjects, expressions, levels, classes, use_levels, neutral: str) -> dict:
    """(subject, class, level; 0 for the neutral) -> face index, for the faces the tensor uses;
    InputError when a cell has more than one face."""
    index = {}
    duplicates = []
    for i, (s, e, l) in enumerate(zip(subjects, expressions, levels, strict=True)):
        if e not in classes or (e != neutral and l not in use_levels):
            continue
        key = (s, e, 0 if e == neutral else int(l))
        if key in index:
            duplicates.append(key)
        index[key] = i
    if duplicates:
        s, e, l = duplicates[0]
        raise InputError(f"{len(duplicates)} cells have more than one face, e.g. subject {s} {e} level {l}")
    return index


def _complete_subjects(index: dict, all_subjects: list, classes, use_levels, o: TensorFitOptions) -> list:
    """The subjects with every cell (the others an error unless ``drop_incomplete``); at least 2."""
    neutral = o.neutral
    needed = [(e, 0) if e == neutral else (e, l) for e in classes for l in ([0] if e == neutral else use_levels)]
    missing = {s: [f"{e}{l}" for e, l in needed if (s, e, l) not in index] for s in all_subjects}
    incomplete = {s: m for s, m in missing.items() if m}
    if incomplete and not o.drop_incomplete:
        examples = "; ".join(f"{s} lacks {', '.join(m[:4])}{'…' if len(m) > 4 else ''}"
                             for s, m in list(incomplete.items())[:3])
        raise InputError(f"{len(incomplete)} subject(s) lack cells of the tensor ({examples}); pass "
                         "drop_incomplete=True to leave them out, or choose classes/levels they all have")
    keep = [s for s in all_subjects if s not in incomplete]
    if len(keep) < 2:
        raise InputError(f"the tensor model needs at least 2 complete subjects, got {len(keep)}")
    return keep


def _points_basis(faces: np.ndarray, rows: list, points_energy: float, pca: PCA | None):
    """The points mode: the PCA of the faces in the tensor (``rows``, sorted), or the given
    ``pca`` of all the faces (which must then be those). Returns (mean, components (k, 3n)
    float32, variances, scores (one row per entry of ``rows``))."""
    N = faces.shape[0]
    every_face = rows == list(range(N))
    X = sample_matrix(faces if every_face else faces[rows])  # no copy when every face is a cell
    if pca is None:
        pca = _pca(X, -1, points_energy, float_components=True)
        components = pca.components
    else:
        pca.require_fits(faces, "fit_tensor")
        if not every_face:
            raise InputError(f"fit_tensor: the tensor uses {len(rows)} of the {N} faces, so a PCA of "
                             "all of them cannot be shared; leave pca out")
        if pca.component_energy != points_energy:
            raise InputError(f"fit_tensor: the given PCA formed components for energy {pca.component_energy}, "
                             f"the tensor's points_energy is {points_energy}")
        components = pca.components.astype(np.float32, copy=False)
    if components.shape[0] < 1:
        raise InputError("the faces do not vary: no PCA mode to build the tensor on")
    return pca.mean, components, pca.variances, pca.scores


def _pair_indices(pairs, classes: list) -> list:
    """The class index pairs to find directions between: every pair for "all", else the named ones."""
    if pairs == "all":
        return list(combinations(range(len(classes)), 2))
    return [(classes.index(a), classes.index(b)) for a, b in pairs]


def _native_tensor_fit(scores: np.ndarray, t: _TensorCells, o: TensorFitOptions):
    """HOSVD of the tensor of PCA scores and the pairwise directions (``_native.model``)."""
    options = _native.model.TensorExpressionOptions()
    options.ranks = [int(x) for x in o.ranks]
    options.energy = float(o.energy)
    options.pairs = _pair_indices(o.pairs, t.classes)
    shape = [len(t.subjects), len(t.classes), len(t.levels)]
    return _native.model.tensor_expression_model(scores, np.array(t.cells, np.int32), shape, options)


def _whole_tensor_error(relative_error: float, scores: np.ndarray, scores_full: np.ndarray) -> float:
    """The fit's relative error over the whole tensor, the truncated PCA modes included:
    ``scores`` are the modes the tensor was fitted on, ``scores_full`` every mode."""
    k = scores.shape[1]
    resid2 = (relative_error * np.linalg.norm(scores)) ** 2 + np.sum(scores_full[:, k:] ** 2)
    return float(np.sqrt(resid2) / max(np.linalg.norm(scores_full), 1e-300))


def _pair_stats(native_pairs) -> dict:
    """The native fit's pairwise directions, keyed by their (a, b) class indices."""
    return {(int(p.a), int(p.b)): PairStats(p.w, (p.mean_a, p.mean_b), (p.sd_a, p.sd_b),
                                            (int(p.n_a), int(p.n_b)), int(p.n_modes), int(p.n_raised))
            for p in native_pairs}
