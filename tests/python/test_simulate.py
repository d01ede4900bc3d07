"""The FACS table (facetensor.data.facs) and the simulated BU-3DFE twin
(facetensor_lab.simulate), on the real ICT data, with few subjects."""
import csv
import json

import numpy as np
import pytest

from facetensor.data import facs
from facetensor.data import ict as ictmod
from facetensor.data.face_set import read_face_set
from facetensor.io.dataset import read_dataset
from facetensor_lab import simulate as sim

from ..data_paths import ict_folder

DATA = ict_folder()


@pytest.fixture(scope="module")
def model():
    return ictmod.load_ict(DATA)


@pytest.fixture(scope="module")
def small(model):
    """4 subjects, every emotion and level, face area: 100 faces."""
    return sim.simulate(model, n_subjects=4, seed=3, crop="face")


def displacement(ss, idx):
    """(len(idx), n, 3) float64 displacement of faces idx from their subject's neutral."""
    neutral = {ss.subject[i]: i for i in ss.select(expression="NE")}
    return np.stack([ss.vertices[i].astype(np.float64) - ss.vertices[neutral[ss.subject[i]]]
                     for i in idx])


# --- facs: no model files or native core needed ---------------------------------------

def test_expression_codes_in_bu3dfe_order():
    assert list(facs.EXPRESSIONS) == ["NE", "AN", "DI", "FE", "HA", "SA", "SU"]
    assert facs.EXPRESSIONS["HA"] == "happiness" and facs.EXPRESSIONS["NE"] == "neutral"
    assert facs.EMOTIONS == tuple(list(facs.EXPRESSIONS)[1:])


def test_prototypes_follow_facs():
    aus = {e: {a for a, _ in p} for e, p in facs.EMOTION_PROTOTYPES.items()}
    assert aus["HA"] == {"AU6", "AU12"}
    assert aus["SA"] == {"AU1", "AU4", "AU15"}
    assert aus["SU"] == {"AU1", "AU2", "AU5", "AU26"}
    assert aus["FE"] == {"AU1", "AU2", "AU4", "AU5", "AU7", "AU20", "AU26"}
    assert {"AU4", "AU5", "AU7"} <= aus["AN"] and aus["AN"] & {"AU23", "AU24"}
    assert {"AU9", "AU15", "AU16"} <= aus["DI"]
    for proto in facs.EMOTION_PROTOTYPES.values():
        for au, w in proto:
            assert au in facs.ACTION_UNITS and 0 < w <= 1
    assert facs.ACTION_UNITS["AU12"].shapes == (("mouthSmile_L", 1.0), ("mouthSmile_R", 1.0))
    assert facs.ACTION_UNITS["AU26"].shapes == (("jawOpen", facs.AU26_JAW_GAIN),)
    assert 0 < facs.AU26_JAW_GAIN < 1


def test_every_au_shape_exists_in_ict():
    with np.load(DATA / "shapes.npz", allow_pickle=False) as z:
        names = [str(s) for s in z["expression_names"]]
    ML, MR = facs.side_matrices(list(facs.ACTION_UNITS), names)  # raises on a missing shape
    assert (ML.sum(1) + MR.sum(1) > 0).all()
    w = facs.shape_weights({"AU12": (0.8, 0.4), "AU10": 0.6, "AU26": 1.0}, names)
    assert w[names.index("mouthSmile_L")] == pytest.approx(0.8)
    assert w[names.index("mouthSmile_R")] == pytest.approx(0.4)
    assert w[names.index("mouthShrugUpper")] == pytest.approx(0.6)
    assert w[names.index("jawOpen")] == pytest.approx(facs.AU26_JAW_GAIN)
    assert np.count_nonzero(w) == 4
    ha = facs.prototype_shape_weights("HA", names)
    assert set(np.array(names)[ha > 0]) == {"mouthSmile_L", "mouthSmile_R",
                                             "cheekSquint_L", "cheekSquint_R"}
    assert not facs.prototype_shape_weights("NE", names).any()


# --- the simulated set ------------------------------------------------------------------

def test_layout_labels_and_names(small, model):
    ss = small
    assert len(ss) == 4 * 25
    assert ss.vertices.dtype == np.float32 and ss.vertices.shape == (100, 9409, 3)
    assert ss.mesh.n_vertices == 9409 and int(ss.mesh.face_indices.max()) < 9409
    assert ss.subjects == ["S0001", "S0002", "S0003", "S0004"]
    assert ss.identity_weights.shape == (4, 100)
    assert ss.au_weights.shape == (100, len(ss.au_names), 2)
    assert ss.shape_weights.shape == (100, model.n_expression)
    names = ss.names()
    assert names[:6] == ["S0001_NE00", "S0001_AN01", "S0001_AN02", "S0001_AN03", "S0001_AN04",
                         "S0001_DI01"]
    assert names[24] == "S0001_SU04" and names[-1] == "S0004_SU04"
    assert len(set(names)) == len(names)
    assert (ss.level[ss.expression == "NE"] == 0).all()
    assert set(ss.level[ss.expression != "NE"]) == {1, 2, 3, 4}
    assert ss.params["simulated"] is True and ss.params["seed"] == 3
    assert "SIMULATED" in ss.params["note"]


def test_weights_ranges_and_neutral(small, model):
    ss = small
    assert ss.shape_weights.min() >= 0 and ss.shape_weights.max() <= 1
    assert ss.au_weights.min() >= 0 and ss.au_weights.max() <= 1
    ne = ss.select(expression="NE")
    assert not ss.shape_weights[ne].any() and not ss.au_weights[ne].any()
    assert ss.shape_weights[ss.select(expression="HA", level=4)].any(axis=1).all()
    # every face is exactly the ICT composition of its recorded weights
    for i in (0, 37, 99):
        ref = model.compose(ss.identity_weights[ss.subject_index[i]], ss.shape_weights[i],
                            n_vertices=9409)
        np.testing.assert_allclose(ss.vertices[i], ref, atol=1e-5, rtol=0)
    # identity weights look like N(0, 1)
    w = sim.simulate(model, n_subjects=30, seed=0, expressions=("HA",), levels=(4,),
                     crop="narrow").identity_weights
    assert abs(w.mean()) < 0.1 and 0.9 < w.std() < 1.1


def test_select_and_subset(small):
    ss = small
    idx = ss.select(expression="HA", level=4)
    assert len(idx) == 4 and all(n.endswith("_HA04") for n in np.array(ss.names())[idx])
    idx2 = ss.select(expression=["HA", "SU"], level=(3, 4), subjects=["S0002", 2])
    assert sorted(np.array(ss.names())[idx2]) == sorted(
        f"{s}_{e}0{l}" for s in ("S0002", "S0003") for e in ("HA", "SU") for l in (3, 4))
    sub = ss.subset(ss.select(subjects="S0003"))
    assert len(sub) == 25 and sub.subjects == ["S0003"]
    np.testing.assert_array_equal(sub.identity_weights[0], ss.identity_weights[2])
    np.testing.assert_array_equal(sub.vertices, ss.vertices[ss.subject == "S0003"])
    with pytest.raises(KeyError):
        ss.select(expression="XX")
    with pytest.raises(KeyError):
        ss.select(subjects="S0999")


def test_reproducible_by_seed(model):
    a = sim.simulate(model, n_subjects=2, seed=11, expressions=("HA", "AN"), crop="narrow")
    b = sim.simulate(model, n_subjects=2, seed=11, expressions=("HA", "AN"), crop="narrow")
    c = sim.simulate(model, n_subjects=2, seed=12, expressions=("HA", "AN"), crop="narrow")
    assert np.array_equal(a.vertices, b.vertices)
    assert np.array_equal(a.au_weights, b.au_weights)
    assert not np.allclose(a.vertices, c.vertices)
    assert not np.allclose(a.identity_weights, c.identity_weights)


# Faces composed in sets of another size or design are float32 BLAS products of another shape
# (ICTModel.compose), and BLAS picks its kernel and blocking by the shape and the CPU: the same face
# can differ in its last bits (1.9e-6 cm on 7% of the coordinates, seen on another CPU). Within this
# (0.1 micrometre, a few float32 ulps at a head's coordinates) it is the same face; another subject,
# expression or level differs by millimetres. Repeating one call with the same shapes stays bit-equal.
SAME_FACE_CM = 1e-5


def test_subject_invariant_to_set_size_and_design(model):
    three = sim.simulate(model, n_subjects=3, seed=5, crop="face")
    five = sim.simulate(model, n_subjects=5, seed=5, crop="face")
    np.testing.assert_allclose(five.vertices[:75], three.vertices, atol=SAME_FACE_CM, rtol=0)
    np.testing.assert_array_equal(five.identity_weights[:3], three.identity_weights)
    # a subject's happy faces do not depend on which other emotions or levels are simulated
    only = sim.simulate(model, n_subjects=3, seed=5, expressions=("HA",), levels=(2, 4), crop="face")
    for s in three.subjects:
        for lv in (2, 4):
            i = three.select(expression="HA", level=lv, subjects=s)
            j = only.select(expression="HA", level=lv, subjects=s)
            np.testing.assert_allclose(three.vertices[i], only.vertices[j], atol=SAME_FACE_CM, rtol=0)
    # the full head agrees with the crop on the face area
    head = sim.simulate(model, n_subjects=1, seed=5, expressions=("SU",), levels=(4,))
    assert head.vertices.shape[1] == 26719 and head.mesh.uvs is not None
    np.testing.assert_allclose(head.vertices[:, :9409],
                               three.vertices[three.select(expression=["NE", "SU"], level=[0, 4],
                                                           subjects="S0001")], atol=1e-5)


def test_intensity_monotone(small):
    ss = small
    for e in facs.EMOTIONS:
        mags = [np.linalg.norm(displacement(ss, ss.select(expression=e, level=lv)), axis=2).mean()
                for lv in facs.LEVELS]
        assert all(b > a * 1.1 for a, b in zip(mags, mags[1:], strict=False)), (e, mags)
        assert mags[0] > 1e-3, (e, mags)  # level 1 is visible
        # and per subject: each subject's AU weights grow with the level
        for s in ss.subjects:
            w = [ss.au_weights[ss.select(expression=e, level=lv, subjects=s)].sum()
                 for lv in facs.LEVELS]
            assert np.all(np.diff(w) > 0), (e, s, w)


def test_emotions_use_their_shapes(small, model):
    ss = small
    names = np.array(ss.shape_names)
    ha = ss.shape_weights[ss.select(expression="HA", level=4)]
    assert (ha[:, names == "mouthSmile_L"] > 0.2).all()
    # happiness opens the jaw a little (the simulator's AU26 co-activation, as grins and laughs do),
    # far less than surprise does, and never stretches the lips
    assert (ha[:, names == "jawOpen"] > 0).all()
    assert not ha[:, names == "mouthStretch_L"].any()
    su = ss.shape_weights[ss.select(expression="SU", level=4)]
    assert (su[:, names == "jawOpen"] > 0).all() and (su[:, names == "browInnerUp_R"] > 0.2).all()
    assert su[:, names == "jawOpen"].mean() > 2 * ha[:, names == "jawOpen"].mean()


def test_asymmetry_present(small):
    ss = small
    emo = ss.select(expression=list(facs.EMOTIONS))
    left, right = ss.au_weights[emo, :, 0], ss.au_weights[emo, :, 1]
    used = (left + right) > 0
    rel = np.abs(left - right)[used] / ((left + right)[used] / 2)
    assert (rel > 1e-3).mean() > 0.95  # nearly every active AU differs between sides
    assert rel.mean() > 0.05
    # and the ICT shapes follow: smile left != smile right
    names = ss.shape_names
    ha = ss.shape_weights[ss.select(expression="HA", level=3)]
    assert np.all(ha[:, names.index("mouthSmile_L")] != ha[:, names.index("mouthSmile_R")])
    # the sign of the asymmetry is a property of the subject, not the same for all
    sign = np.sign(ss.style["asymmetry"])
    assert (sign > 0).any() and (sign < 0).any()


def test_style_depends_on_identity(model):
    """A linear regression from the neutral face predicts the happy-4 displacement
    of held-out subjects much better than the training-mean displacement."""
    n_train, n_test = 40, 20
    ss = sim.simulate(model, n_subjects=n_train + n_test, seed=0, expressions=("HA",),
                      levels=(4,), crop="face")
    ne = ss.vertices[ss.select(expression="NE")].reshape(len(ss.subjects), -1).astype(np.float64)
    D = (ss.vertices[ss.select(expression="HA", level=4)].reshape(len(ss.subjects), -1)
         .astype(np.float64) - ne)
    tr, te = slice(0, n_train), slice(n_train, None)

    def err(pred):
        return np.mean(np.sum((D[te] - pred) ** 2, axis=1))

    baseline = err(D[tr].mean(0))
    mu = ne[tr].mean(0)
    _, _, Vt = np.linalg.svd(ne[tr] - mu, full_matrices=False)
    Z = (ne - mu) @ Vt[:10].T  # the neutral face's first 10 principal components
    X = np.c_[np.ones(len(Z)), Z]
    B, *_ = np.linalg.lstsq(X[tr], D[tr], rcond=None)
    ratio = err(X[te] @ B) / baseline
    assert ratio < 0.7, ratio

    # the same regression on shuffled neutral faces must not help
    perm = np.random.default_rng(1).permutation(len(Z))
    Bs, *_ = np.linalg.lstsq(X[perm][tr], D[tr], rcond=None)
    assert err(X[perm][te] @ Bs) / baseline > ratio + 0.2


# --- writing and reading back -----------------------------------------------------------

def _tiny(model, crop="narrow"):
    return sim.simulate(model, n_subjects=2, seed=9, expressions=("HA", "SA"), levels=(1, 4),
                        crop=crop)


@pytest.mark.parametrize("fmt", ["ply", "obj"])
def test_write_and_load_round_trip(tmp_path, model, fmt):
    ss = _tiny(model)
    manifest = ss.write(tmp_path / "set", format=fmt)
    assert manifest == tmp_path / "set" / "manifest.csv"
    with open(manifest, newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["file", "subject", "expression", "level", "units"]  # read_dataset's schema
    assert rows[1] == [f"S0001/S0001_NE00.{fmt}", "S0001", "NE", "0", "cm"]
    assert len(rows) == 1 + len(ss)
    params = json.loads((tmp_path / "set" / "simulation.json").read_text())
    assert params["simulated"] is True and params["seed"] == 9 and params["n_subjects"] == 2
    assert params["crop"] == "narrow" and params["mesh_format"] == fmt
    assert params["format_version"] == sim.FORMAT_VERSION and "SIMULATED" in params["note"]

    back = read_face_set(tmp_path / "set")
    assert back.names() == ss.names()
    assert back.vertices.shape == ss.vertices.shape and back.vertices.dtype == np.float32
    np.testing.assert_array_equal(back.vertices, ss.vertices)  # float32 round trip is exact
    np.testing.assert_array_equal(back.level, ss.level)
    np.testing.assert_array_equal(back.identity_weights, ss.identity_weights)
    np.testing.assert_array_equal(back.shape_weights, ss.shape_weights)
    np.testing.assert_array_equal(back.au_weights, ss.au_weights)
    assert back.shape_names == ss.shape_names and back.au_names == ss.au_names
    assert back.mesh.n_faces == ss.mesh.n_faces
    np.testing.assert_array_equal(back.mesh.face_indices, ss.mesh.face_indices)
    assert back.params["seed"] == 9
    np.testing.assert_array_equal(back.select(expression="HA", level=4),
                                  ss.select(expression="HA", level=4))
    with pytest.raises(FileExistsError):
        ss.write(tmp_path / "set", format=fmt)
    ss.write(tmp_path / "set", format=fmt, overwrite=True)


def test_chunked_writer_matches_in_memory(tmp_path, model):
    ss = _tiny(model)
    ss.write(tmp_path / "a")
    sim.write_simulated(model, tmp_path / "b", n_subjects=2, seed=9, expressions=("HA", "SA"),
                        levels=(1, 4), crop="narrow", subjects_per_chunk=1)
    assert (tmp_path / "a/manifest.csv").read_text() == (tmp_path / "b/manifest.csv").read_text()
    assert (json.loads((tmp_path / "a/simulation.json").read_text())
            == json.loads((tmp_path / "b/simulation.json").read_text()))
    a, b = read_face_set(tmp_path / "a"), read_face_set(tmp_path / "b")
    np.testing.assert_allclose(a.vertices, b.vertices, atol=SAME_FACE_CM, rtol=0)  # chunks: other shapes
    np.testing.assert_array_equal(a.au_weights, b.au_weights)
    np.testing.assert_array_equal(a.style["log_gain"], b.style["log_gain"])


@pytest.fixture
def written(tmp_path, model):
    folder = tmp_path / "set"
    _tiny(model).write(folder)
    return folder


def _edit_manifest(folder, line, new):
    p = folder / "manifest.csv"
    lines = p.read_text().splitlines()
    lines[line - 1] = new
    p.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("bad, message", [
    ("S0001/S0001_HA01.ply,S0001,HA,high,cm", "bad level 'high'"),
    ("S0001/S0001_HA01.ply,S0001,XX,1,cm", "unknown expression code 'XX'"),
    ("S0001/S0001_HA01.ply,S0001,HA,1,cm,7", "more cells than the header has columns"),
    ("S0001/S0001_NE00.ply,S0001,NE,2,cm", "bad level 2"),
    ("S0001/S0001_HA01.ply,S0001,HA,1,inch", "unknown units 'inch'"),
])
def test_corrupted_manifest_row(written, bad, message):
    _edit_manifest(written, 3, bad)
    with pytest.raises(ValueError) as e:
        read_face_set(written)
    assert "manifest.csv: line 3" in str(e.value) and message in str(e.value)


def test_read_dataset_reads_a_written_set(written):
    """One manifest schema: the data-set reader takes the simulated set's folder as it is."""
    records = read_dataset(written)
    back = read_face_set(written)
    assert [(r.subject, r.expression, r.level) for r in records] == list(zip(back.subject, back.expression,
                                                                           back.level.tolist(), strict=True))
    assert records[0].path == str(written / "S0001" / "S0001_NE00.ply")
    assert {r.units for r in records} == {"cm"} and all(r.landmarks_path is None for r in records)


def test_old_manifest_is_refused_with_the_column_named(written):
    """Version 1 sets (subject, expression, level, path) are refused, not misread."""
    _edit_manifest(written, 1, "subject,expression,level,path")
    with pytest.raises(ValueError, match="line 1: the header needs a 'file' column"):
        read_face_set(written)


def test_missing_mesh_file(written):
    (written / "S0002" / "S0002_SA04.ply").unlink()
    with pytest.raises(FileNotFoundError) as e:
        read_face_set(written)
    assert "S0002_SA04.ply" in str(e.value) and "manifest.csv" in str(e.value)


def test_wrong_vertex_count(written, model):
    from facetensor.io.mesh import write_mesh
    write_mesh(written / "S0001" / "S0001_SA01.ply", model.neutral.crop_prefix(1000))
    with pytest.raises(ValueError) as e:
        read_face_set(written)
    assert "S0001_SA01.ply" in str(e.value) and "1000" in str(e.value)


def test_missing_manifest(tmp_path):
    with pytest.raises(FileNotFoundError, match="manifest.csv"):
        read_face_set(tmp_path)


def test_command_line(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = sim.main(["--out", str(out), "--subjects", "1", "--seed", "4", "--crop", "narrow",
                   "--ict", str(DATA)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "wrote 25 SIMULATED faces" in text and str(out) in text and " s " in text
    back = read_face_set(out)
    assert len(back) == 25 and back.vertices.shape[1] == 6706
    assert sim.main(["--out", str(out), "--subjects", "1", "--ict", str(DATA)]) == 1  # exists
    assert "exists" in capsys.readouterr().err


def test_bad_arguments(model):
    with pytest.raises(ValueError, match="XX"):
        sim.simulate(model, n_subjects=1, expressions=("XX",))
    with pytest.raises(ValueError, match="levels"):
        sim.simulate(model, n_subjects=1, levels=(0,))
    with pytest.raises(ValueError, match="crop"):
        sim.simulate(model, n_subjects=1, crop="ears")
