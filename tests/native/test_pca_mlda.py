"""PCA, mLDA and the two-class direction against the numpy reference."""
import numpy as np
import pytest

from facetensor import _native

from .reference import mlda as ref_mlda
from .reference import pca as ref_pca
from .reference import two_class as ref_two_class


def two_groups(rng, n_per, d, shift=0.5):
    X = rng.normal(size=(2 * n_per, d))
    X[n_per:] += shift * rng.normal(size=d)
    return X, np.r_[np.zeros(n_per, int), np.ones(n_per, int)]


@pytest.mark.parametrize("N,d", [(40, 300), (300, 20)])  # Gram route and covariance route
def test_pca_matches_svd(N, d):
    X = np.random.default_rng(1).normal(size=(N, d)) * np.linspace(3, 0.1, d)
    r = _native.model.pca(X)
    mu, P, var = ref_pca(X)
    np.testing.assert_allclose(r.mean, mu, atol=1e-12)
    np.testing.assert_allclose(r.variances, var, rtol=1e-9)
    cos = np.abs(np.sum(r.components * P, axis=1))
    assert cos.min() > 1 - 1e-6
    np.testing.assert_allclose(r.components @ r.components.T, np.eye(len(var)), atol=1e-9)
    np.testing.assert_allclose(r.scores, (X - mu) @ r.components.T, atol=1e-8)
    assert r.total_variance == pytest.approx(np.var(X, axis=0, ddof=1).sum())


def test_pca_float32_input_is_used_in_place_and_agrees():
    X = np.random.default_rng(2).normal(size=(30, 200)).astype(np.float32)
    a, b = _native.model.pca(X), _native.model.pca(X.astype(np.float64))
    np.testing.assert_allclose(a.variances, b.variances, rtol=1e-10)


def test_mlda_multiclass_matches_reference():
    rng = np.random.default_rng(3)
    g, per, p = 4, 15, 12
    labels = np.repeat(np.arange(g), per)
    Y = rng.normal(size=(g * per, p)) + 2 * rng.normal(size=(g, p))[labels]
    r = _native.model.mlda(Y, labels, g)
    W, ev, raised = ref_mlda(Y, labels, g)
    assert r.directions.shape == (g - 1, p)
    np.testing.assert_allclose(r.eigenvalues, ev, rtol=1e-8)
    assert np.abs(np.sum(r.directions * W.T, axis=1)).min() > 1 - 1e-6
    assert r.n_raised == raised > 0


@pytest.mark.parametrize("seed", range(3))
def test_two_class_direction_matches_reference_on_random_data(seed):
    X, labels = two_groups(np.random.default_rng(seed), 25, 400)
    r = _native.model.two_class_direction(X, labels)
    ref = ref_two_class(X, labels)
    assert float(r.direction @ ref["direction"]) > 1 - 1e-6  # same sign: class 0 -> 1
    np.testing.assert_allclose(r.class_means, ref["class_means"], rtol=1e-6)
    np.testing.assert_allclose(r.class_sds, ref["class_sds"], rtol=1e-6)
    assert r.class_means[1] > r.class_means[0]


def test_two_class_direction_matches_reference_on_ict_faces(ict_path):
    shapes = np.load(f"{ict_path}/shapes.npz", allow_pickle=False)
    names = list(shapes["expression_names"])
    ident = shapes["identity"][:, :9409].astype(np.float64)
    neutral = ident.mean(0)
    smile = (shapes["expression"][names.index("mouthSmile_L")][:9409] +
             shapes["expression"][names.index("mouthSmile_R")][:9409]) / 2 - neutral
    rng = np.random.default_rng(4)
    faces = np.concatenate([ident[:30], ident[30:60] + smile * rng.uniform(0.5, 1, (30, 1, 1))])
    X = faces.reshape(60, -1)
    labels = np.r_[np.zeros(30, int), np.ones(30, int)]
    r = _native.model.two_class_direction(X.astype(np.float32), labels)
    ref = ref_two_class(X, labels)
    assert float(r.direction @ ref["direction"]) > 1 - 1e-6
    np.testing.assert_allclose(r.class_means, ref["class_means"], rtol=1e-5)


def test_degenerate_inputs_give_errors_or_finite_results():
    labels = np.r_[np.zeros(5, int), np.ones(5, int)]
    with pytest.raises(ValueError, match="do not vary"):
        _native.model.two_class_direction(np.ones((10, 6)), labels)
    # classes collapsed to two points: the direction is simply the difference
    X = np.r_[np.zeros((5, 6)), np.ones((5, 6))]
    r = _native.model.two_class_direction(X, labels)
    np.testing.assert_allclose(r.direction, np.full(6, 1 / np.sqrt(6)), atol=1e-12)
    assert np.isfinite(r.class_sds).all()
    with pytest.raises(ValueError, match="class 1 has 1 sample"):
        _native.model.two_class_direction(np.random.default_rng(0).normal(size=(6, 4)), [0, 0, 0, 0, 0, 1])
    X = np.random.default_rng(0).normal(size=(10, 4))
    X[2, 3] = np.inf
    with pytest.raises(ValueError, match="row 2, column 3"):
        _native.model.two_class_direction(X, labels)
    with pytest.raises(ValueError, match="labels"):
        _native.model.two_class_direction(X, labels[:4])


def test_walk():
    base = np.arange(6, dtype=np.float32)
    d = np.ones(6, np.float32)
    out = _native.synthesise.walk(base, d, np.array([0.0, 2.0]))
    np.testing.assert_array_equal(out, [base, base + 2])
