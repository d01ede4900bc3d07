"""The real face-poses person on the ICT face area, and the evaluation's real-face section.

The data are not in the repository (../shared/data/expressions/face-poses, or
$FACETENSOR_DATA); without them these tests skip."""
import numpy as np
import pytest

from facetensor_lab import evaluation as ev
from facetensor_lab import face_poses as fp


def test_absent_data_is_none(tmp_path):
    assert fp.find_face_poses(tmp_path) is None


@pytest.fixture(scope="module")
def ict(ict_path):
    from facetensor.data.ict import load_ict
    return load_ict(ict_path)


@pytest.fixture(scope="module")
def poses(ict, tmp_path_factory):
    folder = fp.find_face_poses()
    if folder is None:
        pytest.skip(f"face-poses not found under {fp.data_root()} (set FACETENSOR_DATA)")
    cache = tmp_path_factory.mktemp("face-poses") / "registered.npz"
    first = fp.register_face_poses(ict, folder, cache=cache)
    again = fp.register_face_poses(ict, folder, cache=cache)  # from the cache
    assert np.array_equal(first.faces, again.faces) and np.array_equal(first.covered, again.covered)
    return first


def test_real_expressions_on_the_template(poses):
    assert poses.names[0] == "reference" and len(poses.expressions) == 9
    assert poses.faces.shape == (10, 9409, 3)
    assert 3000 < poses.covered.sum() < 9409  # the mask covers about half the face area
    assert 0.9 < poses.scale < 1.1  # the set is in about cm, the ICT's unit
    c = poses.covered
    size = {n: np.linalg.norm(poses.expression(n) - poses.neutral, axis=1)[c].mean() * 10 for n in poses.expressions}
    # real expressions move the face millimetres, not a rigid head motion of centimetres
    assert all(2.0 < mm < 10.0 for mm in size.values()), size
    assert size["laugh"] > size["smile"] and size["fury"] > size["anger"]


def test_evaluate_real_reports_every_pose(ict, poses):
    from facetensor_lab.simulate import simulate
    data = simulate(ict, 6, 0, crop="face")
    result = ev.evaluate_real(data, data.subjects[:5], poses, methods=["no-change", "mean-displacement"])
    mapped = [n for n in poses.expressions if n in fp.EMOTION_OF]
    assert len(mapped) == 9
    for n in mapped:
        ref, mean = result.row("no-change", n), result.row("mean-displacement", n)
        assert ref.mean_mm == pytest.approx(ref.no_change_mean_mm)
        assert mean.no_change_mean_mm == ref.no_change_mean_mm and mean.mean_mm > 0
    # the simulated mean smile brings the real grin closer than leaving the face alone
    assert result.row("mean-displacement", "grin").mean_mm < result.row("no-change", "grin").mean_mm
    text = ev.real_markdown(result, poses)
    assert "all happiness poses" in text and "grin (happiness)" in text
