"""The held-out evaluation (facetensor_lab.evaluation, scripts/eval.py) on a tiny simulated set."""
import csv
import dataclasses
import os
import subprocess
import sys

import numpy as np
import pytest

from facetensor.data.ict import load_ict
from facetensor_lab import evaluation as ev
from facetensor_lab.simulate import simulate

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EMOTIONS = ("HA", "SU")
LEVELS = (2, 4)
N_SUBJECTS, N_TRAIN = 9, 6


@pytest.fixture(scope="module")
def data(ict_path):
    return simulate(load_ict(ict_path), n_subjects=N_SUBJECTS, seed=3, expressions=EMOTIONS, levels=LEVELS,
                    crop="face")


@pytest.fixture(scope="module")
def split(data):
    return ev.split_subjects(data.subject, N_TRAIN)


@pytest.fixture(scope="module")
def result(data, split):
    return ev.evaluate(data, *split)


def test_split_is_the_first_subjects_then_the_rest(data, split):
    train, test = split
    assert train == tuple(data.subjects[:N_TRAIN]) and test == tuple(data.subjects[N_TRAIN:])


def test_every_method_predicts_faces_of_the_right_shape(data, split):
    train, test = split
    training = ev.Training(ev.LabelledFaces.of(data), train, EMOTIONS, LEVELS)
    neutrals = data.vertices[data.select("NE", subjects=list(test))]
    implemented = [m for m in ev.METHODS.values() if m.implemented]
    assert {"mean-displacement", "two-class", "tensor-direction", "personalised", "landmarks-33",
            "landmarks-43", "landmarks-43-rim", "dense-transfer"} <= {m.name for m in implemented}
    for m in implemented:
        predict = m.fit(training)
        for code in EMOTIONS:
            for level in LEVELS:
                p = np.asarray(predict(neutrals, code, level))
                assert p.shape == neutrals.shape, m.name
                assert np.isfinite(p).all(), m.name


def test_table_has_a_finite_row_per_method_expression_and_level(result, split):
    names = [m.name for m in result.methods]
    assert "landmarks-43" in names and not result.not_implemented
    n_test = len(split[1])
    for m in names:
        for e in ("happiness", "surprise"):
            for level in LEVELS:
                r = result.row(m, e, level)
                assert np.isfinite([r.mean_mm, r.p95_mm]).all() and 0 < r.mean_mm <= r.p95_mm
                assert r.n_faces == n_test
        assert result.overall(m).n_faces == n_test * len(EMOTIONS) * len(LEVELS)
    assert len(result.rows) == len(names) * (len(EMOTIONS) * len(LEVELS) + 1)


def test_no_change_row_is_the_expression_itself_in_millimetres(data, split, result):
    _, test = split
    ne = data.vertices[data.select("NE", subjects=list(test))].astype(np.float64)
    ha = data.vertices[data.select("HA", level=4, subjects=list(test))].astype(np.float64)
    d = np.linalg.norm(ha - ne, axis=-1) * 10.0  # cm -> mm
    r = result.row("no-change", "happiness", 4)
    assert r.mean_mm == pytest.approx(d.mean(), rel=1e-6)
    assert r.p95_mm == pytest.approx(np.percentile(d, 95), rel=1e-6)


def test_mean_displacement_is_the_training_average(data, split):
    train, test = split
    training = ev.Training(ev.LabelledFaces.of(data), train, EMOTIONS, LEVELS)
    predict = ev.METHODS["mean-displacement"].fit(training)
    v = data.vertices.astype(np.float64)
    shift = np.mean(v[data.select("SU", level=2, subjects=list(train))]
                    - v[data.select("NE", subjects=list(train))], axis=0)
    neutral = data.vertices[data.select("NE", subjects=test[0])]
    np.testing.assert_allclose(predict(neutral, "SU", 2)[0], neutral[0] + shift, atol=1e-5)


def test_two_class_positions_grow_with_the_level(data, split):
    training = ev.Training(ev.LabelledFaces.of(data), split[0], EMOTIONS, LEVELS)
    ev.METHODS["two-class"].fit(training)
    _, positions = training.cache["two_class"]
    for e in EMOTIONS:
        assert 0 < positions[(e, 2)] < positions[(e, 4)]


def test_personalised_and_mean_displacement_beat_no_change(result):
    base = result.overall("no-change").mean_mm
    for m in ("mean-displacement", "personalised"):
        assert result.overall(m).mean_mm < 0.7 * base, m
        for e in ("happiness", "surprise"):
            assert result.row(m, e, 4).mean_mm < result.row("no-change", e, 4).mean_mm, (m, e)


def test_csv_is_long_format_and_reads_back(result, tmp_path):
    path = tmp_path / "table.csv"
    ev.write_csv(result, path)
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    assert tuple(rows[0]) == ("method", "expression", "level", "mean_mm", "p95_mm", "n_faces")
    assert len(rows) == 1 + len(result.rows)
    back = ev.read_csv(path)
    for a, b in zip(back, result.rows, strict=True):
        assert (a.method, a.expression, a.level, a.n_faces) == (b.method, b.expression, b.level, b.n_faces)
        assert a.mean_mm == pytest.approx(b.mean_mm, abs=1e-4) and a.p95_mm == pytest.approx(b.p95_mm, abs=1e-4)
    assert sum(1 for r in rows[1:] if r[1] == "all" and r[2] == "all") == len(result.methods)


def test_markdown_lists_every_method_and_the_missing_one(result, tmp_path):
    future = ev.Method("future", "(f) a method still to come", None, "not yet implemented")
    result = dataclasses.replace(result, not_implemented=[future])
    path = tmp_path / "table.md"
    ev.write_markdown(result, path)
    text = path.read_text()
    overall = ev.overall_markdown(result).splitlines()
    assert len(overall) == 2 + len(result.methods) + 1
    for m in result.methods:
        r = result.overall(m.name)
        assert f"| {m.label} | {r.mean_mm:.3f} | {r.p95_mm:.3f} | {r.n_faces} |" in text
    assert "(f) a method still to come | not yet implemented" in text
    level4 = ev.level_markdown(result, 4)
    assert "| happiness |" in level4 and "| surprise |" in level4
    # the full table: a line per row
    assert sum(1 for line in text.splitlines() if line.startswith("| (") or line.startswith("| neutral")) \
        >= len(result.rows)


def test_plot_writes_a_png(result, tmp_path):
    pytest.importorskip("matplotlib")
    path = tmp_path / "errors.png"
    ev.plot_errors(result, path)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_input_is_a_clear_error(data, split):
    train, test = split
    with pytest.raises(ValueError, match="leave none"):
        ev.split_subjects(data.subject, N_SUBJECTS)
    with pytest.raises(ValueError, match="at least 2"):
        ev.split_subjects(data.subject, 1)
    with pytest.raises(ValueError, match="unknown expression 'XX'"):
        ev.evaluate(data, train, test, emotions=["XX"])
    with pytest.raises(ValueError, match="no FE"):
        ev.evaluate(data, train, test, emotions=["fear"])
    with pytest.raises(ValueError, match="neutral"):
        ev.evaluate(data, train, test, emotions=["NE"])
    with pytest.raises(ValueError, match="levels \\[3\\]"):
        ev.evaluate(data, train, test, levels=[3])
    with pytest.raises(ValueError, match="unknown methods"):
        ev.evaluate(data, train, test, methods=["magic"])
    ev.register(ev.Method("future", "(f) a method still to come", None))
    try:
        with pytest.raises(ValueError, match="implemented"):
            ev.evaluate(data, train, test, methods=["future"])
    finally:
        del ev.METHODS["future"]
    with pytest.raises(ValueError, match="both training and test"):
        ev.evaluate(data, train, (train[0],) + test)
    with pytest.raises(ValueError, match="not in the data"):
        ev.evaluate(data, train, ("S9999",))
    with pytest.raises(ValueError, match="no test subjects"):
        ev.evaluate(data, train, ())
    no_neutral = data.subset(np.flatnonzero(~((data.subject == test[0]) & (data.expression == "NE"))))
    with pytest.raises(ValueError, match=f"{test[0]} has no neutral"):
        ev.evaluate(no_neutral, train, test)


def test_expression_codes_take_names_and_codes():
    assert ev.expression_codes(["happiness", "SU", "an"]) == ("HA", "SU", "AN")
    with pytest.raises(ValueError, match="unknown expression"):
        ev.expression_codes(["smirk"])


def test_mode_grouping_tells_subject_modes_from_expression_modes():
    from facetensor.model.asm import fit_asm
    rng = np.random.default_rng(0)
    n, S = 50, 12
    a, b = np.zeros((n, 3)), np.zeros((n, 3))
    a[:, 0], b[:, 1] = 1.0, 1.0
    subj, expr, level, faces = [], [], [], []
    for s in range(S):
        size = rng.normal(0, 3.0)            # identity: a large offset along a
        for e, k in (("NE", 0.0), ("HA", 1.0), ("SU", -1.0)):
            faces.append(size * a + k * b + rng.normal(0, 1e-3, (n, 3)))
            subj.append(f"S{s}"), expr.append(e), level.append(0 if e == "NE" else 4)
    faces = np.array(faces, np.float32)
    labelled = ev.LabelledFaces(faces, np.array(subj), np.array(expr), np.array(level))
    g = ev.mode_grouping(fit_asm(faces, energy=0.999), labelled, n_modes=2)
    assert g[0].by_subject > 0.99 and g[0].by_expression < 0.2
    assert g[1].by_expression > 0.99 and g[1].by_subject < 0.2
    assert g[0].explained > g[1].explained


def test_eval_script_help_and_argument_errors():
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.join(ROOT, "addon"), os.path.join(ROOT, "lab")]))
    script = os.path.join(ROOT, "scripts", "eval.py")
    out = subprocess.run([sys.executable, script, "--help"], capture_output=True, text=True, env=env)
    assert out.returncode == 0
    for option in ("--subjects", "--train", "--seed", "--out", "--no-render"):
        assert option in out.stdout
    bad = subprocess.run([sys.executable, script, "--subjects", "10", "--train", "10"], capture_output=True,
                         text=True, env=env)
    assert bad.returncode == 2 and "--train must be between 2 and" in bad.stderr
