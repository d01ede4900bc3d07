"""The tensor expression model against an independent numpy implementation of
its formulas, its degenerate inputs, its file, and personalised synthesis."""
import numpy as np
import pytest

from facetensor.data import facs
from facetensor.data.ict import load_ict
from facetensor.model.tensor import TensorModel, fit_tensor
from facetensor_lab.simulate import simulate

from ..native.reference import pca as ref_pca
from ..native.reference import two_class as ref_two_class

CLASSES = ["NE", "AN", "HA"]


def toy_set(rng, S=6, n=40, levels=(1, 2), noise=0.05):
    """Faces = base + identity + level * expression offset (+ a subject-dependent style) + noise."""
    base = rng.normal(size=(n, 3))
    ident = rng.normal(size=(S, n, 3))
    expr = {c: rng.normal(size=(n, 3)) for c in CLASSES[1:]}
    faces, subj, ex, lv = [], [], [], []
    for s in range(S):
        faces.append(base + ident[s] + noise * rng.normal(size=(n, 3)))
        subj.append(f"S{s}"), ex.append("NE"), lv.append(0)
        for c in CLASSES[1:]:
            for l in levels:
                style = 1 + 0.2 * ident[s, 0, 0]
                faces.append(base + ident[s] + 0.5 * l * style * expr[c] + noise * rng.normal(size=(n, 3)))
                subj.append(f"S{s}"), ex.append(c), lv.append(l)
    return np.array(faces, np.float32), np.array(subj), np.array(ex), np.array(lv)


@pytest.fixture(scope="module")
def toy():
    return toy_set(np.random.default_rng(0))


def reference_tensor_pairs(faces, subj, ex, lv, levels):
    """Pairwise directions from the formulas: PCA scores -> tensor with the neutral at
    every level -> (full rank) minus each subject's mean -> two-class PCA + mLDA."""
    X = faces.reshape(len(faces), -1).astype(np.float64)
    mu, P, _ = ref_pca(X)
    Y = (X - mu) @ P.T
    subjects = list(dict.fromkeys(subj))
    T = np.zeros((len(subjects), len(CLASSES), len(levels), Y.shape[1]))
    for i in range(len(X)):
        s, e = subjects.index(subj[i]), CLASSES.index(ex[i])
        for li, l in enumerate(levels):
            if ex[i] == "NE" or lv[i] == l:
                T[s, e, li] = Y[i]
    R = T - T.mean(axis=(1, 2), keepdims=True)
    out = {}
    for a in range(len(CLASSES)):
        for b in range(a + 1, len(CLASSES)):
            Xab = np.concatenate([R[:, a].reshape(-1, Y.shape[1]), R[:, b].reshape(-1, Y.shape[1])])
            lab = np.r_[np.zeros(len(subjects) * len(levels), int), np.ones(len(subjects) * len(levels), int)]
            out[(a, b)] = (ref_two_class(Xab, lab), P)
    return out


def test_pair_directions_match_the_formulas(toy):
    faces, subj, ex, lv = toy
    m = fit_tensor(faces, subj, ex, lv, points_energy=1.0)
    assert m.classes == tuple(CLASSES) and m.levels == (1, 2)
    assert len(m.pairs) == 3
    assert m.relative_error < 1e-10  # full rank everywhere: exact
    ref = reference_tensor_pairs(faces, subj, ex, lv, (1, 2))
    for (a, b), (r, P) in ref.items():
        ours = m.pair(m.classes[a], m.classes[b])
        v_ref = r["direction"] @ P  # back to coordinates
        v_ref /= np.linalg.norm(v_ref)
        assert float(np.sum(ours.direction.ravel() * v_ref)) > 1 - 1e-5
        np.testing.assert_allclose(ours.class_sds, r["class_sds"], rtol=1e-4)
        np.testing.assert_allclose(ours.separation, r["class_means"][1] - r["class_means"][0], rtol=1e-4)


def test_pair_orientation_and_level_positions(toy):
    faces, subj, ex, lv = toy
    m = fit_tensor(faces, subj, ex, lv)
    ab, ba = m.pair("AN", "HA"), m.pair("HA", "AN")
    np.testing.assert_allclose(ab.direction, -ba.direction, atol=1e-6)
    assert ab.separation == pytest.approx(ba.separation)
    pos = [m.level_position("NE", "HA", l) for l in m.levels]
    assert pos[0] < pos[1]  # level 2 further along than level 1
    assert np.mean(pos) == pytest.approx(1.0, abs=1e-6)  # class mean = 1 by construction
    with pytest.raises(ValueError, match="not in the model"):
        m.pair("NE", "XX")


def test_missing_cells_are_named_or_dropped(toy):
    faces, subj, ex, lv = toy
    drop = np.flatnonzero((subj == "S2") & (ex == "HA") & (lv == 2))
    keep = np.setdiff1d(np.arange(len(faces)), drop)
    with pytest.raises(ValueError, match="S2 lacks HA2"):
        fit_tensor(faces[keep], subj[keep], ex[keep], lv[keep])
    m = fit_tensor(faces[keep], subj[keep], ex[keep], lv[keep], drop_incomplete=True)
    assert "S2" not in m.subjects and len(m.subjects) == 5
    # choosing classes and levels every subject has works without dropping anyone
    m = fit_tensor(faces[keep], subj[keep], ex[keep], lv[keep], classes=["NE", "AN"], use_levels=[1, 2])
    assert len(m.subjects) == 6 and m.classes == ("NE", "AN")
    dup = np.r_[np.arange(len(faces)), 1]
    with pytest.raises(ValueError, match="more than one face"):
        fit_tensor(faces[dup], subj[dup], ex[dup], lv[dup])
    with pytest.raises(ValueError, match="neutral"):
        fit_tensor(faces[ex != "NE"], subj[ex != "NE"], ex[ex != "NE"], lv[ex != "NE"])


def test_degenerate_inputs(toy):
    faces, subj, ex, lv = toy
    one = subj == "S0"
    with pytest.raises(ValueError, match="at least 2 complete subjects"):
        fit_tensor(faces[one], subj[one], ex[one], lv[one])
    with pytest.raises(ValueError, match="do not vary"):
        fit_tensor(np.ones_like(faces), subj, ex, lv)
    bad = faces.copy()
    bad[5, 3, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        fit_tensor(bad, subj, ex, lv)
    # two subjects (N < dimensions, rank-deficient scatter everywhere): finite results
    two = np.isin(subj, ["S0", "S1"])
    m = fit_tensor(faces[two], subj[two], ex[two], lv[two])
    for p in m.pairs.values():
        assert np.isfinite(p.w).all() and np.isfinite(p.means).all() and np.isfinite(p.sds).all()
    assert np.isfinite(m.personalise(faces[0]).expression("HA", 1.5)).all()


def test_truncated_ranks_report_their_error(toy):
    faces, subj, ex, lv = toy
    full = fit_tensor(faces, subj, ex, lv, points_energy=1.0)
    low = fit_tensor(faces, subj, ex, lv, ranks=(2, 2, 1), points_energy=1.0)
    assert low.subject_factor.shape[1] == 2 and low.level_factor.shape[1] == 1
    assert 0.01 < low.relative_error < 1 and full.relative_error < 1e-10
    energy = fit_tensor(faces, subj, ex, lv, points_energy=0.9)
    assert energy.components.shape[0] < full.components.shape[0]
    assert energy.points_energy >= 0.9 and energy.relative_error > 0


def test_model_file_round_trip_and_corruption(toy, tmp_path):
    faces, subj, ex, lv = toy
    m = fit_tensor(faces, subj, ex, lv)
    path = tmp_path / "tensor.npz"
    m.save(path)
    back = TensorModel.load(path)
    assert back.classes == m.classes and back.subjects == m.subjects and back.pairs.keys() == m.pairs.keys()
    np.testing.assert_array_equal(back.pair("NE", "HA").direction, m.pair("NE", "HA").direction)
    np.testing.assert_allclose(back.personalise(faces[0]).expression("AN", 2),
                               m.personalise(faces[0]).expression("AN", 2), atol=1e-5)
    fields = dict(np.load(path, allow_pickle=False))
    for name, value, message in [("core", fields["core"][:1], "shape"),
                                 ("pair_classes", fields["pair_classes"] + 10, "does not have"),
                                 ("kind", np.array("asm"), "expected 'tensor_expression'")]:
        np.savez(tmp_path / "broken.npz", **dict(fields, **{name: value}))
        with pytest.raises(ValueError, match=message):
            TensorModel.load(tmp_path / "broken.npz")


@pytest.fixture(scope="module")
def simulated(ict_path):
    return simulate(load_ict(ict_path), n_subjects=60, seed=3, expressions=["HA", "SU"], crop="face")


def test_personalised_synthesis_beats_the_mean_displacement_on_unseen_subjects(simulated):
    f = simulated
    subjects = list(dict.fromkeys(f.subject))
    # with 32 training subjects surprise was no better than the mean displacement
    # (0.49 vs 0.48 mm); the identity -> style relation needs more subjects to learn
    train, test = subjects[:50], subjects[50:]
    tr = f.select(subjects=train)
    m = fit_tensor(f.vertices[tr], f.subject[tr], f.expression[tr], f.level[tr], class_names=facs.EXPRESSIONS)
    def face(e, l, s):
        return f.vertices[f.select(expression=e, level=l, subjects=[s])][0].astype(np.float64)

    for code, name in [("HA", "happiness"), ("SU", "surprise")]:
        mean_disp = np.mean([face(code, 4, s) - face("NE", 0, s) for s in train], axis=0)
        ours, baseline = [], []
        for s in test:
            per = m.personalise(face("NE", 0, s))
            ours.append(np.linalg.norm(per.expression(name, 4) - face(code, 4, s), axis=1).mean())
            baseline.append(np.linalg.norm(face("NE", 0, s) + mean_disp - face(code, 4, s), axis=1).mean())
        assert np.mean(ours) < 0.9 * np.mean(baseline), (name, np.mean(ours), np.mean(baseline))
    per = m.personalise(face("NE", 0, test[0]))
    np.testing.assert_allclose(per.expression("happiness", 0), face("NE", 0, test[0]))
    # in between levels: between the two neighbours; beyond 4: further along the same way
    x2, x25, x3 = (per.expression("happiness", t) for t in (2, 2.5, 3))
    np.testing.assert_allclose(x25, (x2 + x3) / 2, atol=1e-5)
    x4, x5 = per.expression("happiness", 4), per.expression("happiness", 5)
    assert np.linalg.norm(x5 - x4) > 0 and np.sum((x5 - x4) * (x4 - x3)) > 0
    with pytest.raises(ValueError, match="shape"):
        m.personalise(face("NE", 0, test[0])[:100])


def test_one_shared_pca_gives_the_same_models(toy):
    from facetensor.model.asm import fit_pca
    from facetensor.model.discriminant import fit_discriminant

    faces, subj, ex, lv = toy
    pca = fit_pca(faces, component_energy=0.99999)
    shared = fit_tensor(faces, subj, ex, lv, pca=pca)
    alone = fit_tensor(faces, subj, ex, lv)
    np.testing.assert_allclose(shared.pair("NE", "HA").direction, alone.pair("NE", "HA").direction, atol=1e-5)
    np.testing.assert_allclose(shared.core, alone.core, atol=1e-6 * np.abs(alone.core).max())
    d_shared, d_alone = fit_discriminant(faces, ex, pca=pca), fit_discriminant(faces, ex)
    np.testing.assert_allclose(d_shared.directions, d_alone.directions, atol=1e-5)
    with pytest.raises(ValueError, match="energy 0.5"):
        fit_tensor(faces, subj, ex, lv, pca=fit_pca(faces, component_energy=0.5))
    with pytest.raises(ValueError, match="exactly these faces"):
        fit_tensor(faces[:-1], subj[:-1], ex[:-1], lv[:-1], pca=pca, drop_incomplete=True)
    with pytest.raises(ValueError, match="exactly these faces"):
        fit_discriminant(faces[:10], ex[:10], pca=pca)
