"""N-mode SVD against numpy: unfoldings' SVDs, exact reconstruction at full rank."""
import numpy as np
import pytest

from facetensor import _native


def unfold(A, k):
    return np.moveaxis(A, k, 0).reshape(A.shape[k], -1)


def rebuild(core, factors):
    T = core
    for k, U in enumerate(factors):
        T = np.moveaxis(np.tensordot(U, T, axes=(1, k)), 0, k)
    return T


@pytest.fixture
def tensor():
    return np.random.default_rng(0).normal(size=(6, 5, 4, 7))


def test_factors_are_the_unfoldings_singular_vectors(tensor):
    h = _native.model.hosvd(tensor, [-1, -1, -1, -1])
    for k, U in enumerate(h.factors):
        Uref, s, _ = np.linalg.svd(unfold(tensor, k), full_matrices=False)
        r = U.shape[1]
        assert np.abs(np.abs(np.sum(U * Uref[:, :r], axis=0)) - 1).max() < 1e-10
        np.testing.assert_allclose(h.mode_energies[k][: s.size], s**2, rtol=1e-10)
        np.testing.assert_allclose(U.T @ U, np.eye(r), atol=1e-12)


def test_full_rank_reconstructs_exactly(tensor):
    h = _native.model.hosvd(tensor, [-1, -1, -1, -1])
    np.testing.assert_allclose(rebuild(h.core, h.factors), tensor, atol=1e-12)
    # the core's all-orthogonality: its mode-k unfoldings have orthogonal rows
    for k in range(4):
        G = unfold(h.core, k) @ unfold(h.core, k).T
        np.testing.assert_allclose(G - np.diag(np.diag(G)), 0, atol=1e-9)


def test_truncation_error_is_bounded_by_discarded_energy(tensor):
    ranks = [3, 2, 2, 4]
    h = _native.model.hosvd(tensor, ranks)
    assert [U.shape[1] for U in h.factors] == ranks
    err2 = np.sum((rebuild(h.core, h.factors) - tensor) ** 2)
    discarded = sum(h.mode_energies[k][ranks[k]:].sum() for k in range(4))
    assert err2 <= discarded + 1e-9  # De Lathauwer et al., property 10
    assert err2 > 0


def test_energy_rank_choice_and_bad_arguments(tensor):
    h = _native.model.hosvd(tensor, [-1, -1, -1, -1], 0.5)
    for k, U in enumerate(h.factors):
        e = h.mode_energies[k]
        assert e[: U.shape[1]].sum() >= 0.5 * e.sum() > e[: U.shape[1] - 1].sum()
    with pytest.raises(ValueError, match="ranks"):
        _native.model.hosvd(tensor, [-1, -1])
    with pytest.raises(ValueError, match="energy"):
        _native.model.hosvd(tensor, [-1] * 4, 1.5)
