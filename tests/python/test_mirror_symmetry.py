"""Left-right mirror map of the ICT template and the symmetry of learned controls."""
import numpy as np
import pytest

from facetensor.data import facs
from facetensor.data.mirror import (
    FLIP_X,
    ict_mirror_map,
    mirror_asymmetry,
    mirror_field,
    mirror_map,
    with_mirror_images,
)
from facetensor.model.tensor import fit_tensor


@pytest.fixture(scope="module")
def ict(ict_path):
    from facetensor.data.ict import load_ict
    return load_ict(ict_path)


@pytest.fixture(scope="module")
def mirror(ict):
    return ict_mirror_map(ict)


def test_ict_face_area_is_mirror_symmetric(ict, mirror):
    V = ict.neutral.vertices[:mirror.n_vertices]
    assert mirror.n_vertices == 9409
    assert np.array_equal(mirror.partner[mirror.partner], np.arange(mirror.n_vertices))  # an involution
    assert np.percentile(mirror.gap, 99) < 1e-3  # cm: the partners are exact mirror images
    assert np.allclose(V[mirror.partner] * FLIP_X, V, atol=1e-2)


def test_asymmetry_of_one_sided_and_symmetric_fields():
    rng = np.random.default_rng(0)
    half = rng.normal(size=(50, 3)) + [2.0, 0, 0]
    V = np.concatenate([half, half * FLIP_X])  # vertex i and i + 50 are mirror images
    m = mirror_map(V)
    assert np.array_equal(m.partner, np.r_[np.arange(50, 100), np.arange(50)])
    d = rng.normal(size=(100, 3))
    symmetric = 0.5 * (d + mirror_field(d, m))
    assert mirror_asymmetry(symmetric, m) == pytest.approx(0.0, abs=1e-12)
    one_sided = np.where(V[:, :1] > 0, d, 0.0)
    assert mirror_asymmetry(one_sided, m) == pytest.approx(2 * np.linalg.norm(one_sided, axis=1).mean())
    with pytest.raises(ValueError, match="does not fit"):
        mirror_asymmetry(d[:10], m)


def test_mirror_images_double_the_subjects(mirror):
    faces = np.zeros((2, mirror.n_vertices, 3), np.float32)
    faces[:, :, 0] = 1.0
    V, S, E = with_mirror_images(faces, ["a", "b"], mirror, ["NE", "HA"])
    assert V.shape == (4, mirror.n_vertices, 3) and V.dtype == np.float32
    assert S.tolist() == ["a", "b", "a~mirror", "b~mirror"] and E.tolist() == ["NE", "HA", "NE", "HA"]
    assert np.all(V[2:, :, 0] == -1.0)


def test_tensor_happiness_is_symmetric_with_mirror_images(ict, mirror):
    """Issue 11: the tensor's neutral -> happiness direction smiled on one side. The
    discriminant divides by the within-class spread, which is large along the smile (its
    four levels) and small across left and right, so the sample's slight average lean to
    one side dominates. Fitted with the mirror images, the control is symmetric."""
    from facetensor_lab.simulate import simulate
    ss = simulate(ict, 10, 0, expressions=["AN", "HA", "SU"], crop="face")
    fit = dict(class_names=facs.EXPRESSIONS, pairs=[("NE", "HA")])
    plain = fit_tensor(ss.vertices, ss.subject, ss.expression, ss.level, **fit).pair("neutral", "happiness")
    fixed = fit_tensor(ss.vertices, ss.subject, ss.expression, ss.level, mirror=mirror, **fit) \
        .pair("neutral", "happiness")
    for model, lopsided in ((plain, True), (fixed, False)):
        d = model.delta.astype(np.float64)
        asymmetry, size = mirror_asymmetry(d, mirror), np.linalg.norm(d, axis=1).mean()
        if lopsided:
            assert asymmetry > 0.2 * size  # the cause, reproduced: a visibly one-sided smile
        else:
            assert asymmetry < 0.05 * size
            assert size > 0.05  # cm: still a smile (about 1.5 mm mean)
