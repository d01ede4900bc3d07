"""The ICT Face Model Light (ICT-FaceKit, USC ICT, MIT licence).

A linear morphable head model: one topology (26,719 vertices, mostly quads,
with UVs), 100 PCA identity shapes and 53 (+4) expression blend shapes named
after ARKit.  A face is composed as

    V = N + sum_i w_i (I_i - N) + sum_j e_j (E_j - N)

with identity weights w_i ~ N(0, 1) and expression weights e_j in [0, 1].
Units are centimetres.

The data are not part of this project.  Get them by cloning the public
repository https://github.com/ICT-VGL/ICT-FaceKit and point the project at
it, either with ``load_ict(path)`` or the environment variable
``FACETENSOR_ICT=/path/to/ICT-FaceKit``.  Two layouts are read:

- the original repository: ``FaceXModel/generic_neutral_mesh.obj``,
  ``FaceXModel/identity000.obj`` ... ``identity099.obj``, one OBJ per
  expression named as in ``FaceXModel/vertex_indices.json`` (``browDown_L.obj``
  ...), and ``vertex_indices.json`` itself;
- a packed folder: ``shapes.npz`` (arrays ``identity``, ``identity_names``,
  ``expression``, ``expression_names``: vertex positions, float32) next to
  ``FaceXModel/generic_neutral_mesh.obj`` (for topology and UVs) and,
  optionally, ``FaceXModel/vertex_indices.json``.
"""
from __future__ import annotations

import json
import os
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError

ENV_VAR = "FACETENSOR_ICT"
REPO_URL = "https://github.com/ICT-VGL/ICT-FaceKit"

N_VERTICES = 26719  # full head
FACE_AREA = 9409  # vertices 0-9408: the face area
NARROW_FACE = 6706  # vertices 0-6705: the narrow face area
REGIONS = {"face": FACE_AREA, "narrow": NARROW_FACE}
HEAD_SKIN = 11248  # vertices 0-11247: face, head and neck skin (no eyes, mouth interior)
TOPOLOGY_SIZES = (NARROW_FACE, FACE_AREA, HEAD_SKIN, N_VERTICES)  # a mesh on the ICT topology has one of these

NEUTRAL_OBJ = "FaceXModel/generic_neutral_mesh.obj"
INDEX_JSON = "FaceXModel/vertex_indices.json"
PACKED = "shapes.npz"

# Expression OBJs of the public repository that vertex_indices.json does not
# list; the original-layout reader takes them when present.
EXTRA_EXPRESSIONS = ("cheekRaiser_L", "cheekRaiser_R", "PupilDilate_L", "PupilDilate_R")

# The Multi-PIE 68 landmark vertices, as printed in the ICT-FaceKit README and
# stored in vertex_indices.json ("idx_to_landmark_verts"); used only when a
# packed folder has no vertex_indices.json.
LANDMARKS68 = (
    1225, 1888, 1052, 367, 1719, 1722, 2199, 1447, 966, 3661, 4390, 3927, 3924,
    2608, 3272, 4088, 3443, 268, 493, 1914, 2044, 1401, 3615, 4240, 4114, 2734,
    2509, 978, 4527, 4942, 4857, 1140, 2075, 1147, 4269, 3360, 1507, 1542, 1537,
    1528, 1518, 1511, 3742, 3751, 3756, 3721, 3725, 3732, 5708, 5695, 2081, 0,
    4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841, 5702, 5711, 5533, 6216, 6207,
    6470, 5517, 5966,
)

PathLike = str | os.PathLike


class ICTModel:
    """The ICT Face Model Light in memory.

    Attributes
    ----------
    neutral : Mesh
        ``generic_neutral_mesh.obj``: the mean neutral head with UVs
        (vertices float64, centimetres).
    identity_deltas : float32 (n_identity, n_vertices, 3)
        ``identity_i - neutral``; 100 for the real model.
    identity_names : list of str
    expression_deltas : float32 (n_expression, n_vertices, 3)
        ``expression_j - neutral``.
    expression_names : list of str
    landmarks68 : int64 (68,)
        Multi-PIE 68-point landmark vertex indices.
    source : str
        Folder (and layout) the model was read from.
    """

    FACE_AREA = FACE_AREA
    NARROW_FACE = NARROW_FACE

    def __init__(self, neutral, identity_deltas: np.ndarray, identity_names: Sequence[str],
                 expression_deltas: np.ndarray, expression_names: Sequence[str],
                 landmarks68: Sequence[int] = LANDMARKS68, source: str = ""):
        n = neutral.n_vertices
        identity_deltas = np.asarray(identity_deltas, dtype=np.float32)
        expression_deltas = np.asarray(expression_deltas, dtype=np.float32)
        for what, arr, names in (("identity", identity_deltas, identity_names),
                                 ("expression", expression_deltas, expression_names)):
            if arr.ndim != 3 or arr.shape[1:] != (n, 3):
                raise InputError(f"{what} deltas have shape {arr.shape}, the neutral mesh "
                                 f"needs (k, {n}, 3)")
            if len(names) != arr.shape[0]:
                raise InputError(f"{len(names)} {what} names for {arr.shape[0]} shapes")
        self.neutral = neutral
        self.identity_deltas = identity_deltas
        self.identity_names = [str(s) for s in identity_names]
        self.expression_deltas = expression_deltas
        self.expression_names = [str(s) for s in expression_names]
        self.landmarks68 = np.asarray(landmarks68, dtype=np.int64)
        self.source = source
        self._index = {name: j for j, name in enumerate(self.expression_names)}

    # -- sizes ---------------------------------------------------------------
    @property
    def n_vertices(self) -> int:
        return self.neutral.n_vertices

    @property
    def n_identity(self) -> int:
        return int(self.identity_deltas.shape[0])

    @property
    def n_expression(self) -> int:
        return int(self.expression_deltas.shape[0])

    def __repr__(self) -> str:
        return (f"ICTModel({self.n_vertices} vertices, {self.n_identity} identity shapes, "
                f"{self.n_expression} expression shapes, from {self.source or '(memory)'})")

    # -- shapes by name -----------------------------------------------------
    def expression_index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"the ICT model has no expression shape {name!r}; it has "
                           f"{', '.join(self.expression_names)}") from None

    def expression_delta(self, name: str) -> np.ndarray:
        """(n_vertices, 3) float32 delta of one expression shape."""
        return self.expression_deltas[self.expression_index(name)]

    def expression_vector(self, weights: dict) -> np.ndarray:
        """(n_expression,) weight vector from ``{"jawOpen": 0.5, ...}``."""
        e = np.zeros(self.n_expression)
        for name, w in weights.items():
            e[self.expression_index(name)] = w
        return e

    # -- composition ----------------------------------------------------------
    def compose(self, identity_weights=None, expression_weights=None, *,
                n_vertices: int | None = None, dtype=np.float64,
                out: np.ndarray | None = None) -> np.ndarray:
        """Vertex positions ``N + sum w_i (I_i - N) + sum e_j (E_j - N)``.

        ``identity_weights`` (n_identity,) or (B, n_identity), ``expression_weights``
        (n_expression,) or (B, n_expression); either may be None (all zero) or
        have fewer columns than the model (the first shapes).  A single face
        gives (n, 3), a batch (B, n, 3).  ``n_vertices`` keeps only the first
        vertices (``FACE_AREA``, ``NARROW_FACE``: the ICT regions are index
        prefixes).

        The weighted sums are float32 matrix products (one per basis); the
        neutral is added in ``dtype`` (float64 by default, so that zero
        weights give the neutral exactly; float32 halves the memory).  With
        ``out`` (float32 or float64, the result's shape) only the (B, 3n)
        float32 products are allocated besides it.  Memory is the caller's:
        B x n x 3 x itemsize bytes, so compose large sets in chunks.
        """
        n = self.n_vertices if n_vertices is None else int(n_vertices)
        if not 0 < n <= self.n_vertices:
            raise InputError(f"n_vertices={n_vertices} outside 1..{self.n_vertices}")
        wi = None if identity_weights is None else np.asarray(identity_weights, dtype=np.float32)
        we = None if expression_weights is None else np.asarray(expression_weights, dtype=np.float32)
        batch = self._weights_batch(wi, we)
        B = 1 if batch is None else batch
        shape = (n, 3) if batch is None else (B, n, 3)
        dtype = _result_dtype(out, shape, dtype)

        sums = None  # (B, 3n) float32
        for w, deltas in ((wi, self.identity_deltas), (we, self.expression_deltas)):
            if w is None or w.shape[-1] == 0:
                continue
            w = np.broadcast_to(w.reshape(-1, w.shape[-1]), (B, w.shape[-1]))
            basis = deltas[: w.shape[1], :n, :].reshape(w.shape[1], 3 * n)
            if sums is None:
                sums = w @ basis
            else:
                sums += w @ basis
        if out is None:
            out = np.empty(shape, dtype)
        flat = out.reshape(B, 3 * n)  # a view: out is C-contiguous
        flat[...] = self.neutral.vertices[:n].reshape(1, 3 * n)
        if sums is not None:
            flat += sums
        return out

    def _weights_batch(self, wi: np.ndarray | None, we: np.ndarray | None) -> int | None:
        """The batch size B of (B, k) weights (None: single faces), or InputError for bad shapes."""
        batch = None
        for what, w, k in (("identity", wi, self.n_identity), ("expression", we, self.n_expression)):
            if w is None:
                continue
            if w.ndim not in (1, 2) or w.shape[-1] > k:
                raise InputError(f"{what} weights have shape {w.shape}; expected (<= {k},) "
                                 f"or (B, <= {k})")
            if w.ndim == 2:
                if batch is not None and w.shape[0] != batch:
                    raise InputError(f"identity and expression batches differ: "
                                     f"{batch} vs {w.shape[0]}")
                batch = w.shape[0]
        return batch

    def crop(self, region: str | int) -> ICTModel:
        """The model restricted to ``"face"`` (0-9408), ``"narrow"`` (0-6705)
        or the first ``n`` vertices (views of this model's arrays)."""
        n = _region_size(region)
        bad = [int(i) for i in self.landmarks68 if i >= n]
        lm = self.landmarks68 if not bad else np.array([], np.int64)
        return ICTModel(self.neutral.crop_prefix(n), self.identity_deltas[:, :n],
                        self.identity_names, self.expression_deltas[:, :n],
                        self.expression_names, lm, f"{self.source} [vertices 0-{n - 1}]")


def _result_dtype(out: np.ndarray | None, shape: tuple, dtype) -> np.dtype:
    """compose's result dtype: ``out``'s (checked against ``shape``), else ``dtype``; float32 or float64."""
    if out is not None:
        if out.shape != shape or out.dtype not in (np.float32, np.float64) \
                or not out.flags.c_contiguous:
            raise InputError(f"out is {out.dtype} {out.shape}; need a C-contiguous "
                             f"float32/float64 array of shape {shape}")
        dtype = out.dtype
    dtype = np.dtype(dtype)
    if dtype not in (np.float32, np.float64):
        raise InputError(f"dtype must be float32 or float64, not {dtype}")
    return dtype


def _region_size(region: str | int | None) -> int | None:
    if region is None:
        return None
    if isinstance(region, str):
        try:
            return REGIONS[region]
        except KeyError:
            raise InputError(f"unknown region {region!r}; use one of {', '.join(REGIONS)} "
                             f"or a vertex count") from None
    return int(region)


# -- finding the data ---------------------------------------------------------

def _how_to_get() -> str:
    return (f"Get the ICT Face Model Light (public, MIT licence) by cloning {REPO_URL} "
            f"(git clone {REPO_URL}), then set {ENV_VAR}=/path/to/ICT-FaceKit "
            f"or pass that folder as the path argument (in Blender: Preferences > Add-ons > "
            f"facetensor > ICT Data).")


def _normalise_root(p: Path) -> Path:
    """Accept the repository folder, its FaceXModel folder or shapes.npz itself."""
    if p.is_file() and p.name == PACKED:
        return p.parent
    if p.name == "FaceXModel" and (p / "generic_neutral_mesh.obj").exists() \
            and not (p / "FaceXModel").exists():
        return p.parent
    return p


fallback_path: str | None = None  # the Blender add-on's preference (blender/preferences.py) sets it


def find_ict(path: PathLike | None = None) -> tuple[Path, str]:
    """``(folder, layout)`` of the ICT data, layout ``"packed"`` or ``"original"``.

    Looks at ``path`` if given, else at ``$FACETENSOR_ICT``, else at ``fallback_path``
    (the Blender add-on's preference "ICT Data", when set); raises
    FileNotFoundError saying what was looked for, where, and how to get it.
    """
    if path is not None:
        origin = f"the path argument {os.fspath(path)!r}"
        root = Path(os.fspath(path)).expanduser()
    elif os.environ.get(ENV_VAR):
        origin = f"{ENV_VAR}={os.environ[ENV_VAR]!r}"
        root = Path(os.environ[ENV_VAR]).expanduser()
    elif fallback_path:
        origin = f"the add-on preference 'ICT Data' ({fallback_path!r})"
        root = Path(fallback_path).expanduser()
    else:
        raise FileNotFoundError(
            f"ICT Face Model data not found: no path was given and {ENV_VAR} is not set. "
            + _how_to_get())
    looked_for = (f"{PACKED} + {NEUTRAL_OBJ} (packed layout) or {NEUTRAL_OBJ} + "
                  f"FaceXModel/identity000.obj + {INDEX_JSON} (ICT-FaceKit layout)")
    if not root.exists():
        raise FileNotFoundError(
            f"ICT Face Model data not found: {root} (from {origin}) does not exist; "
            f"looked for {looked_for}. " + _how_to_get())
    root = _normalise_root(root)
    if (root / PACKED).is_file():
        layout = "packed"
    elif (root / "FaceXModel" / "identity000.obj").is_file():
        layout = "original"
    else:
        raise FileNotFoundError(
            f"ICT Face Model data not found in {root} (from {origin}): looked for "
            f"{looked_for}. " + _how_to_get())
    if not (root / NEUTRAL_OBJ).is_file():
        raise FileNotFoundError(
            f"{root / NEUTRAL_OBJ} not found (from {origin}); the {layout} layout needs it for "
            f"the topology and UVs. " + _how_to_get())
    if layout == "original" and not (root / INDEX_JSON).is_file():
        raise FileNotFoundError(
            f"{root / INDEX_JSON} not found (from {origin}); it lists the expression shapes. "
            + _how_to_get())
    return root, layout


# -- loading ------------------------------------------------------------------

def _read_index(root: Path) -> dict | None:
    p = root / INDEX_JSON
    if not p.is_file():
        return None
    with open(p, encoding="utf-8") as f:
        try:
            return json.load(f)
        except json.JSONDecodeError as e:
            raise InputError(f"{p}: not valid JSON ({e})", path=p) from None


def _landmarks(index: dict | None, root: Path) -> np.ndarray:
    if index is None or "idx_to_landmark_verts" not in index:
        return np.array(LANDMARKS68, np.int64)
    lm = np.asarray(index["idx_to_landmark_verts"], dtype=np.int64)
    if lm.shape != (68,):
        raise InputError(f"{root / INDEX_JSON}: idx_to_landmark_verts has {lm.size} entries, "
                         f"expected 68", path=root / INDEX_JSON)
    return lm


def _deltas(positions: np.ndarray, neutral: np.ndarray) -> np.ndarray:
    """float32 ``positions - neutral``, the positions taken at float32 precision
    (as stored in shapes.npz) so that both layouts give identical arrays."""
    out = np.empty(positions.shape, np.float32)
    for k in range(positions.shape[0]):  # one shape at a time: no (k, n, 3) float64 temporary
        out[k] = positions[k].astype(np.float32).astype(np.float64) - neutral
    return out


def _load_packed(root: Path, neutral) -> tuple[np.ndarray, list[str], np.ndarray, list[str]]:
    p = root / PACKED
    try:
        z = np.load(p, allow_pickle=False)
    except Exception as e:  # zipfile / ValueError: name the file
        raise InputError(f"{p}: cannot read ({e})", path=p) from None
    with z:
        missing = [k for k in ("identity", "identity_names", "expression", "expression_names")
                   if k not in z.files]
        if missing:
            raise InputError(f"{p}: missing arrays {missing}; has {z.files}", path=p)
        arrays = {k: z[k] for k in ("identity", "identity_names", "expression", "expression_names")}
    n = neutral.n_vertices
    for k in ("identity", "expression"):
        a = arrays[k]
        if a.ndim != 3 or a.shape[1:] != (n, 3):
            raise InputError(f"{p}: {k!r} has shape {a.shape}, but {root / NEUTRAL_OBJ} has "
                             f"{n} vertices (expected (k, {n}, 3))", path=p)
    nv = neutral.vertices
    return (_deltas(arrays["identity"], nv), [str(s) for s in arrays["identity_names"]],
            _deltas(arrays["expression"], nv), [str(s) for s in arrays["expression_names"]])


def _load_original(root: Path, neutral, index: dict, read_obj):
    fx = root / "FaceXModel"
    n = neutral.n_vertices

    def read_positions(name: str) -> np.ndarray:
        p = fx / f"{name}.obj"
        if not p.is_file():
            raise FileNotFoundError(f"{p} not found: the ICT-FaceKit layout in {root} needs it "
                                    f"(listed in {INDEX_JSON} or as an identity shape). "
                                    + _how_to_get())
        V = read_obj(p).vertices
        if V.shape[0] != n:
            raise InputError(f"{p} has {V.shape[0]} vertices, {root / NEUTRAL_OBJ} has {n}; "
                             f"the shapes must share the neutral mesh's topology", path=p)
        return V

    # identity000.obj, identity001.obj, ... without gaps
    found = sorted(int(m.group(1)) for f in fx.iterdir()
                   if (m := re.fullmatch(r"identity(\d{3})\.obj", f.name)))
    gaps = [i for i in range(max(found) + 1) if i not in set(found)]
    if gaps:
        raise FileNotFoundError(f"{fx / f'identity{gaps[0]:03d}.obj'} not found, but "
                                f"identity{max(found):03d}.obj exists: the identity shapes "
                                f"must be numbered without gaps")
    identity_names = [f"identity{i:03d}" for i in found]

    listed = index.get("expressions")
    if not isinstance(listed, list) or not all(isinstance(s, str) for s in listed):
        raise InputError(f"{root / INDEX_JSON}: 'expressions' must be a list of shape names", path=root / INDEX_JSON)
    expression_names = sorted(set(listed) | {e for e in EXTRA_EXPRESSIONS
                                             if (fx / f"{e}.obj").is_file()})
    nv = neutral.vertices
    identity = np.empty((len(identity_names), n, 3), np.float32)
    for k, name in enumerate(identity_names):
        identity[k] = _deltas(read_positions(name)[None], nv)[0]
    expression = np.empty((len(expression_names), n, 3), np.float32)
    for k, name in enumerate(expression_names):
        expression[k] = _deltas(read_positions(name)[None], nv)[0]
    return identity, identity_names, expression, expression_names


def load_ict(path: PathLike | None = None) -> ICTModel:
    """Read the ICT Face Model Light from ``path`` or ``$FACETENSOR_ICT``.

    Either layout (see the module docstring).  Raises FileNotFoundError when
    the data are missing (saying where it looked and how to get them) and
    ValueError when a file does not match the neutral mesh (naming it).
    """
    root, layout = find_ict(path)  # before the native import: missing data is the usual error
    from ..io import mesh as meshio  # needs the native core

    read_obj = getattr(meshio, "read_mesh", None) or meshio.read_obj
    neutral = read_obj(root / NEUTRAL_OBJ)
    index = _read_index(root)
    if layout == "packed":
        identity, identity_names, expression, expression_names = _load_packed(root, neutral)
    else:
        identity, identity_names, expression, expression_names = _load_original(
            root, neutral, index, read_obj)
    return ICTModel(neutral, identity, identity_names, expression, expression_names,
                    _landmarks(index, root), source=f"{root} ({layout} layout)")
