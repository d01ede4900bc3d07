"""Issue 13, F5 and F8: a batch records any failing scan and keeps what finished; a registered set
is read checked, every inconsistency an InputError naming the file, and train-* refuses it."""
import json
import shutil
from types import SimpleNamespace

import numpy as np
import pytest

from facetensor.cli import main
from facetensor.data import ict as ictmod
from facetensor.errors import InputError
from facetensor.io.dataset import read_dataset
from facetensor.io.mesh import write_mesh
from facetensor.registration import batch, ict_template
from facetensor.registration.batch import BatchInterrupted, RegisteredSet, merge_sets, register_dataset
from facetensor_lab.scan_simulator import corruption_presets, simulate_scan


@pytest.fixture(scope="module")
def template(ict_path):
    return ict_template(ictmod.load_ict(ict_path))


@pytest.fixture(scope="module")
def one_scan(tmp_path_factory, template):
    """A SIMULATED scan (the template's own face, re-tessellated, with holes and noise)."""
    path = tmp_path_factory.mktemp("scan") / "scan.ply"
    write_mesh(path, simulate_scan(template.mesh, corruption_presets(6000)["holes_noise"], seed=1).mesh)
    return path


def test_inf_landmark_file_beside_a_scan_fails_that_scan_only(one_scan, template, tmp_path):
    """F5's reproducer: S0002_NE00.csv = 'inf' killed the whole batch (OverflowError)."""
    shutil.copy(one_scan, tmp_path / "S0001_NE00.ply")
    shutil.copy(one_scan, tmp_path / "S0002_NE00.ply")
    (tmp_path / "S0002_NE00.csv").write_text("inf\n")
    result = register_dataset(read_dataset(tmp_path), template, workers=1, progress=None)
    assert result.files == [str(tmp_path / "S0001_NE00.ply")]
    assert len(result.failed) == 1 and result.failed[0][0] == str(tmp_path / "S0002_NE00.ply")
    assert "S0002_NE00.csv" in result.failed[0][1]


def test_unexpected_exception_is_that_scan_failure_naming_it(monkeypatch):
    """An exception outside the error contract (a bug) is still recorded, with the scan and its type."""
    import facetensor.io.mesh

    def broken(path, *args, **kwargs):
        raise OverflowError("cannot convert float infinity to integer")
    monkeypatch.setattr(facetensor.io.mesh, "read_mesh", broken)
    record = SimpleNamespace(path="/data/S0007_HA04.obj", landmarks_path=None, units=None)
    out = batch.register_record(record, template=object())
    assert out == {"error": "/data/S0007_HA04.obj: unexpected OverflowError: cannot convert float infinity "
                            "to integer"}


def test_a_dead_worker_is_a_failed_scan():
    class Died:
        def result(self):
            from concurrent.futures.process import BrokenProcessPool
            raise BrokenProcessPool("a child process terminated abruptly")
    records = [SimpleNamespace(path="/data/a.ply"), SimpleNamespace(path="/data/b.ply")]
    out = batch._outcome(Died(), records, [0, 1])  # a task: one subject's scans, each failed
    assert [o["error"].split(":")[0] for o in out] == ["/data/a.ply", "/data/b.ply"]
    assert all("unexpected BrokenProcessPool" in o["error"] for o in out)


def test_ctrl_c_keeps_the_finished_scans(one_scan, template, tmp_path, monkeypatch):
    for name in ("S0001_NE00", "S0002_NE00", "S0003_NE00"):
        shutil.copy(one_scan, tmp_path / f"{name}.ply")
    real = batch.register_record

    def interrupt_at_the_third(record, *args, **kwargs):
        if "S0003" in record.path:
            raise KeyboardInterrupt
        return real(record, *args, **kwargs)
    monkeypatch.setattr(batch, "register_record", interrupt_at_the_third)
    records = read_dataset(tmp_path)
    with pytest.raises(BatchInterrupted) as stop:
        register_dataset(records, template, workers=1, progress=None)
    partial = stop.value.partial
    assert stop.value.total == 3 and [p.rsplit("/", 1)[1] for p in partial.files] == ["S0001_NE00.ply",
                                                                                      "S0002_NE00.ply"]
    # resumed: the third alone is registered, and the merged set is in the data set's order
    monkeypatch.setattr(batch, "register_record", real)
    rest = register_dataset([records[2]], template, workers=1, progress=None)
    whole = merge_sets(partial, rest, records)
    assert whole.files == [r.path for r in records] and whole.faces.shape == (3, template.n_vertices, 3)
    np.testing.assert_array_equal(whole.faces[:2], partial.faces)


# --- F8: registered sets -------------------------------------------------------------------------

def good_set(n_faces=4, n_vertices=5, subjects=("S1", "S1", "S2", "S2")):
    from facetensor.io.mesh import Mesh
    rng = np.random.default_rng(0)
    mesh = Mesh(rng.normal(size=(n_vertices, 3)), np.array([0, 1, 2, 2, 3, 4], np.int32),
                np.array([0, 3, 6], np.int32))
    return RegisteredSet(faces=rng.normal(size=(n_faces, n_vertices, 3)).astype(np.float32),
                         files=[f"f{i}.obj" for i in range(n_faces)], subjects=list(subjects),
                         expressions=["NE", "HA"] * (n_faces // 2), levels=[0, 4] * (n_faces // 2),
                         residual_mm=np.zeros((n_faces, n_vertices), np.float32), template="test",
                         template_mesh=mesh, reports=[{}] * n_faces)


def fields(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def changed(tmp_path, **change):
    good = tmp_path / "good.npz"
    good_set().save(good)
    data = fields(good)
    for key, value in change.items():
        if value is None:
            del data[key]
        else:
            data[key] = value
    path = tmp_path / "bad.npz"
    np.savez(path, **data)
    return path


CASES = {
    "1-D faces": (dict(faces=np.zeros(12, np.float32)), "field 'faces' should be numbers of 3 dimensions"),
    "faces of 2 coordinates": (dict(faces=np.zeros((4, 5, 2), np.float32)), "faces should be (faces, vertices, 3)"),
    "levels shorter than faces": (dict(levels=np.zeros(3, np.int64)), "3 levels for 4 faces"),
    "3 subjects for 4 faces": (dict(subjects=np.array(["S1", "S1", "S2"])), "3 subjects for 4 faces"),
    "faces against another template": (dict(faces=np.zeros((4, 3, 3), np.float32),
                                            residual_mm=np.zeros((4, 3), np.float32)),
                                       "the faces have 3 vertices, the template 5"),
    "failed a string": (dict(failed=np.array("5")), "failed should be a JSON list of [file, message] pairs"),
    "failed not JSON": (dict(failed=np.array("[(")), "field 'failed' is not valid JSON"),
    "0-d files": (dict(files=np.array("a.obj")), "field 'files' should be text of 1 dimension"),
    "numeric subjects": (dict(subjects=np.arange(4)), "field 'subjects' should be text"),
    "no residuals": (dict(residual_mm=None), "field 'residual_mm' is missing"),
    "NaN faces": (dict(faces=np.full((4, 5, 3), np.nan, np.float32)), "NaN or infinite"),
    "negative level": (dict(levels=np.array([0, -1, 0, 4])), "levels should be 0 or more"),
    "template index out of range": (dict(template_face_indices=np.array([0, 1, 2, 2, 3, 9], np.int32)),
                                    "template's faces are not valid"),
    "format of 2 dimensions": (dict(format=np.array([["x"]])), "not a facetensor registered set"),
}


@pytest.mark.parametrize("case", CASES, ids=list(CASES))
def test_inconsistent_registered_set_is_input_error_naming_it(tmp_path, case):
    change, message = CASES[case]
    path = changed(tmp_path, **change)
    with pytest.raises(InputError, match="bad.npz: ") as e:
        RegisteredSet.load(path)
    assert message in str(e.value) and e.value.path == str(path)


@pytest.mark.parametrize("content", [b"", b"PK\x03\x04" + b"\0" * 20, b"\x93NUMPY garbage"],
                         ids=["empty", "truncated zip", "not a zip"])
def test_unreadable_registered_set_is_input_error(tmp_path, content):
    path = tmp_path / "set.npz"
    path.write_bytes(content)
    with pytest.raises(InputError, match="set.npz: not a readable registered set file"):
        RegisteredSet.load(path)


def test_good_set_round_trips(tmp_path):
    s = good_set()
    s.save(tmp_path / "s.npz")
    back = RegisteredSet.load(tmp_path / "s.npz")
    np.testing.assert_array_equal(back.faces, s.faces)
    assert back.subjects == s.subjects and back.levels == s.levels and back.template_mesh.n_faces == 2


def test_train_refuses_an_inconsistent_set_with_one_line(tmp_path, capsys):
    path = changed(tmp_path, levels=np.zeros(3, np.int64))
    for command in ("train-asm", "train-tensor", "train-two-class"):
        assert main([command, "--data", str(path), "--out", str(tmp_path / "m.npz")]) == 1
        err = capsys.readouterr().err
        assert err.strip() == f"error: {path}: 3 levels for 4 faces (one per face)"
    assert not (tmp_path / "m.npz").exists()


def test_a_one_subject_set_says_too_few_subjects(tmp_path, capsys):
    good_set(subjects=["S1"] * 4).save(tmp_path / "one.npz")
    assert main(["train-asm", "--data", str(tmp_path / "one.npz"), "--out", str(tmp_path / "m.npz")]) == 1
    assert "one.npz: the data has 1 subject (4 faces); training needs at least 2" in capsys.readouterr().err


def test_reports_survive_json(tmp_path):
    s = good_set()
    s.reports = [{"units": "mm"}] * 4
    s.save(tmp_path / "s.npz")
    assert RegisteredSet.load(tmp_path / "s.npz").reports == s.reports
    assert json.loads(str(fields(tmp_path / "s.npz")["failed"])) == []


def test_ctrl_c_over_processes_keeps_the_scans_in_progress(one_scan, template, tmp_path):
    """Ctrl-C arriving in the parent (here: from the progress callback) while two workers register:
    the scan that finished and the one still in progress are both kept."""
    for name in ("S0001_NE00", "S0002_NE00", "S0003_NE00", "S0004_NE00"):
        shutil.copy(one_scan, tmp_path / f"{name}.ply")

    def interrupt(done, total, path, error):
        raise KeyboardInterrupt
    with pytest.raises(BatchInterrupted) as stop:
        register_dataset(read_dataset(tmp_path), template, workers=2, progress=interrupt)
    partial = stop.value.partial
    assert 2 <= len(partial.files) <= 4 and not partial.failed
    assert np.isfinite(partial.faces).all()
