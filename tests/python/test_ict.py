"""The ICT Face Model Light loader (facetensor.data.ict), on the real data.

The data are found through FACETENSOR_ICT or ../shared/data/ict-facekit
relative to the repository root (tests/data_paths.py); without them the
tests fail rather than skip.
"""
import json

import numpy as np
import pytest

from facetensor.data import ict as ictmod

from ..data_paths import ict_folder

DATA = ict_folder()


@pytest.fixture(scope="module")
def model():
    return ictmod.load_ict(DATA)


def _read(path):
    from facetensor.io import mesh as meshio
    return (getattr(meshio, "read_mesh", None) or meshio.read_obj)(path)


# --- missing data: no native core needed ------------------------------------------

def _assert_helpful(err):
    msg = str(err)
    assert "FACETENSOR_ICT" in msg
    assert "ICT-FaceKit" in msg
    assert "https://github.com/ICT-VGL/ICT-FaceKit" in msg


def test_missing_env_and_path(monkeypatch):
    monkeypatch.delenv("FACETENSOR_ICT", raising=False)
    with pytest.raises(FileNotFoundError) as e:
        ictmod.load_ict()
    _assert_helpful(e.value)
    assert "not set" in str(e.value)


def test_missing_folder(tmp_path, monkeypatch):
    monkeypatch.setenv("FACETENSOR_ICT", str(tmp_path / "nowhere"))
    with pytest.raises(FileNotFoundError) as e:
        ictmod.load_ict()
    _assert_helpful(e.value)
    assert str(tmp_path / "nowhere") in str(e.value)


def test_folder_without_data(tmp_path):
    (tmp_path / "FaceXModel").mkdir()
    with pytest.raises(FileNotFoundError) as e:
        ictmod.load_ict(tmp_path)
    _assert_helpful(e.value)
    assert "shapes.npz" in str(e.value) and "identity000.obj" in str(e.value)
    assert str(tmp_path) in str(e.value)


def test_packed_without_neutral_mesh(tmp_path):
    (tmp_path / "shapes.npz").write_bytes(b"")
    with pytest.raises(FileNotFoundError) as e:
        ictmod.find_ict(tmp_path)
    assert "generic_neutral_mesh.obj" in str(e.value)


def test_find_accepts_env_and_subfolders(monkeypatch):
    monkeypatch.setenv("FACETENSOR_ICT", str(DATA))
    assert ictmod.find_ict() == (DATA, "packed")
    assert ictmod.find_ict(DATA / "shapes.npz") == (DATA, "packed")
    assert ictmod.find_ict(DATA / "FaceXModel") == (DATA, "packed")


# --- the packed layout --------------------------------------------------------------

def test_shapes_and_dtypes(model):
    n = ictmod.N_VERTICES
    assert model.n_vertices == n == 26719
    assert model.neutral.vertices.dtype == np.float64
    assert model.neutral.uvs is not None and model.neutral.uvs.shape[1] == 2
    assert model.neutral.n_faces == 26384
    assert model.identity_deltas.dtype == np.float32
    assert model.identity_deltas.shape == (100, n, 3)
    assert model.identity_names[:2] == ["identity000", "identity001"]
    assert model.expression_deltas.dtype == np.float32
    assert model.expression_deltas.shape == (57, n, 3)
    assert len(model.expression_names) == 57
    assert {"jawOpen", "mouthSmile_L", "browInnerUp_R", "cheekSquint_L"} <= set(model.expression_names)
    assert model.landmarks68.shape == (68,)
    assert tuple(model.landmarks68) == ictmod.LANDMARKS68
    assert model.FACE_AREA == ictmod.FACE_AREA == 9409
    assert model.NARROW_FACE == ictmod.NARROW_FACE == 6706
    # identity modes shrink from ~0.39 cm rms to ~0.01 cm rms (data README)
    rms = np.sqrt((model.identity_deltas[[0, 99]].astype(np.float64) ** 2).sum(2).mean(1))
    assert 0.2 < rms[0] < 0.6 and rms[1] < 0.05


def test_compose_zero_is_neutral(model):
    assert np.array_equal(model.compose(), model.neutral.vertices)
    z = model.compose(np.zeros(100), np.zeros(model.n_expression))
    assert z.shape == (model.n_vertices, 3) and z.dtype == np.float64
    assert np.array_equal(z, model.neutral.vertices)


@pytest.mark.parametrize("name", ["jawOpen", "mouthSmile_L"])
def test_one_hot_expression_reproduces_obj(model, name):
    obj = _read(DATA / "FaceXModel" / f"{name}.obj")
    e = np.zeros(model.n_expression)
    e[model.expression_index(name)] = 1.0
    np.testing.assert_allclose(model.compose(None, e), obj.vertices, atol=1e-5, rtol=0)
    np.testing.assert_allclose(model.neutral.vertices + model.expression_delta(name),
                               obj.vertices, atol=1e-5, rtol=0)


def test_one_hot_identity_reproduces_obj(model):
    obj = _read(DATA / "FaceXModel" / "identity000.obj")
    w = np.zeros(100)
    w[0] = 1.0
    np.testing.assert_allclose(model.compose(w), obj.vertices, atol=1e-5, rtol=0)


def test_compose_batch_matches_singles(model):
    rng = np.random.default_rng(7)
    W = rng.standard_normal((3, 100))
    E = rng.uniform(0, 1, (3, model.n_expression))
    batch = model.compose(W, E)
    assert batch.shape == (3, model.n_vertices, 3)
    for b in range(3):
        np.testing.assert_allclose(batch[b], model.compose(W[b], E[b]), atol=1e-5, rtol=0)
    # the linear formula, done independently in float64
    ref = (model.neutral.vertices + np.tensordot(W[1], model.identity_deltas.astype(np.float64), 1)
           + np.tensordot(E[1], model.expression_deltas.astype(np.float64), 1))
    np.testing.assert_allclose(batch[1], ref, atol=1e-4, rtol=0)
    # one identity for several expressions broadcasts
    np.testing.assert_allclose(model.compose(W[0], E)[2], batch[2] - model.compose(W[2]) + model.compose(W[0]),
                               atol=1e-4, rtol=0)


def test_compose_crop_float32_and_out(model):
    rng = np.random.default_rng(1)
    W = rng.standard_normal((2, 100))
    E = rng.uniform(0, 1, (2, model.n_expression))
    full = model.compose(W, E)
    face = model.compose(W, E, n_vertices=model.FACE_AREA, dtype=np.float32)
    assert face.shape == (2, 9409, 3) and face.dtype == np.float32
    np.testing.assert_allclose(face, full[:, :9409], atol=1e-5, rtol=0)
    out = np.empty((2, 6706, 3), np.float32)
    assert model.compose(W, E, n_vertices=model.NARROW_FACE, out=out) is out
    np.testing.assert_allclose(out, full[:, :6706], atol=1e-5, rtol=0)
    with pytest.raises(ValueError):
        model.compose(np.zeros(101))
    with pytest.raises(ValueError):
        model.compose(np.zeros((2, 100)), np.zeros((3, 57)))


def test_crop_model(model):
    face = model.crop("face")
    assert face.n_vertices == 9409 and face.identity_deltas.shape == (100, 9409, 3)
    assert face.neutral.uvs is not None
    assert int(face.neutral.face_indices.max()) < 9409
    assert np.array_equal(face.landmarks68, model.landmarks68)  # all 68 lie in the face area
    w = np.linspace(-1, 1, 100)
    np.testing.assert_array_equal(face.compose(w), model.compose(w, n_vertices=9409))


def test_expression_lookup(model):
    with pytest.raises(KeyError, match="noSuchShape"):
        model.expression_index("noSuchShape")
    v = model.expression_vector({"jawOpen": 0.5})
    assert v[model.expression_index("jawOpen")] == 0.5 and v.sum() == 0.5


# --- the original ICT-FaceKit layout --------------------------------------------------

ORIGINAL_OBJS = ("generic_neutral_mesh.obj", "identity000.obj", "jawOpen.obj", "mouthSmile_L.obj")


def _original_layout(tmp_path, expressions=("jawOpen", "mouthSmile_L")):
    root = tmp_path / "ICT-FaceKit"
    fx = root / "FaceXModel"
    fx.mkdir(parents=True)
    for name in ORIGINAL_OBJS:
        (fx / name).symlink_to(DATA / "FaceXModel" / name)
    with open(DATA / "FaceXModel" / "vertex_indices.json") as f:
        index = json.load(f)
    index["expressions"] = list(expressions)
    (fx / "vertex_indices.json").write_text(json.dumps(index))
    return root


def test_original_layout_matches_packed(tmp_path, model):
    root = _original_layout(tmp_path)
    assert ictmod.find_ict(root) == (root, "original")
    orig = ictmod.load_ict(root)
    assert "original layout" in orig.source
    assert orig.identity_names == ["identity000"]
    assert orig.expression_names == ["jawOpen", "mouthSmile_L"]
    assert orig.identity_deltas.dtype == np.float32 and orig.expression_deltas.dtype == np.float32
    np.testing.assert_array_equal(orig.neutral.vertices, model.neutral.vertices)
    np.testing.assert_array_equal(orig.neutral.face_indices, model.neutral.face_indices)
    np.testing.assert_array_equal(orig.identity_deltas[0], model.identity_deltas[0])
    for name in orig.expression_names:
        np.testing.assert_array_equal(orig.expression_delta(name), model.expression_delta(name))
    np.testing.assert_array_equal(orig.landmarks68, model.landmarks68)


def test_original_layout_missing_expression_obj(tmp_path):
    root = _original_layout(tmp_path, expressions=("jawOpen", "browDown_L"))
    with pytest.raises(FileNotFoundError, match="browDown_L.obj"):
        ictmod.load_ict(root)


def test_original_layout_wrong_vertex_count(tmp_path, model):
    from facetensor.io.mesh import write_mesh
    root = _original_layout(tmp_path, expressions=("jawOpen", "mouthSmile_L", "browDown_L"))
    write_mesh(root / "FaceXModel" / "browDown_L.obj", model.neutral.crop_prefix(500))
    with pytest.raises(ValueError) as e:
        ictmod.load_ict(root)
    assert "browDown_L.obj" in str(e.value) and "500" in str(e.value)


def test_original_layout_identity_gap(tmp_path):
    root = _original_layout(tmp_path)
    (root / "FaceXModel" / "identity002.obj").symlink_to(DATA / "FaceXModel" / "identity000.obj")
    with pytest.raises(FileNotFoundError, match="identity001.obj"):
        ictmod.load_ict(root)
