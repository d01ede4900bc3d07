"""The command lines (the add-on's ``python -m facetensor``, the lab's ``python -m facetensor_lab``)
on a small written simulated set."""
import numpy as np
import pytest

from facetensor import cli
from facetensor.cli import main
from facetensor.model import load_model
from facetensor.model.asm import ShapeModel
from facetensor.model.tensor import TensorModel
from facetensor.model.two_class import TwoClassModel
from facetensor_lab.cli import main as lab_main


@pytest.fixture(scope="module")
def written(ict_path, tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "set"
    assert lab_main(["simulate", "--out", str(out), "--subjects", "6", "--crop", "narrow",
                 "--expressions", "HA", "SU", "--ict", ict_path]) == 0
    return out


def test_train_and_describe_every_kind(written, tmp_path, capsys):
    cases = [(["train-two-class", "--classes", "NE", "happiness", "--train-subjects", "4"], TwoClassModel),
             (["train-tensor", "--ranks", "-1", "2", "-1"], TensorModel),
             (["train-asm", "--energy", "0.9"], ShapeModel)]
    for i, (args, cls) in enumerate(cases):
        path = tmp_path / f"m{i}.npz"
        assert lab_main([args[0], "--data", str(written), "--out", str(path), *args[1:]]) == 0
        model = load_model(path)
        assert isinstance(model, cls)
        assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "held-out separation" in out and "tensor model, 6 subjects x 3 expressions x 4 levels" in out
    assert "active shape model" in out
    assert isinstance(load_model(tmp_path / "m1.npz"), TensorModel)
    assert load_model(tmp_path / "m1.npz").class_factor.shape == (3, 2)


def test_errors_are_one_line_and_exit_1(written, tmp_path, capsys):
    assert main(["train-two-class", "--data", str(written), "--classes", "NE", "XX", "--out",
                 str(tmp_path / "x.npz")]) == 1
    assert "unknown expression 'XX'" in capsys.readouterr().err
    assert main(["train-tensor", "--data", str(written), "--train-subjects", "99", "--out",
                 str(tmp_path / "x.npz")]) == 1
    assert "--train-subjects 99: the data has 6 subjects, so it must be between 2 and 6" in capsys.readouterr().err
    assert main(["info", str(tmp_path / "none.npz")]) == 1
    assert "no such model file" in capsys.readouterr().err
    np.savez(tmp_path / "other.npz", format=np.array("facetensor-model"), format_version=np.array(1),
             kind=np.array("mystery"))
    assert main(["info", str(tmp_path / "other.npz")]) == 1
    assert "unknown model kind 'mystery'" in capsys.readouterr().err
    assert main(["frobnicate"]) == 2


def test_the_addon_trains_without_the_lab_and_the_lab_offers_every_command(written, tmp_path, capsys):
    assert main(["train-two-class", "--data", str(written), "--train-subjects", "4",
                 "--out", str(tmp_path / "ha.npz")]) == 0
    out = capsys.readouterr().out
    assert "wrote" in out and "held-out" not in out  # the held-out report is the lab's
    assert main(["simulate", "--out", str(tmp_path / "x")]) == 2
    assert "unknown command 'simulate'" in capsys.readouterr().err
    assert lab_main(["--help"]) == 0
    usage = capsys.readouterr().out
    assert all(command in usage for command in [*cli.COMMANDS, "simulate"])


def test_ranks_larger_than_the_data_warn(written, tmp_path, capsys):
    assert main(["train-tensor", "--data", str(written), "--ranks", "50", "-1", "-1",
                 "--out", str(tmp_path / "t.npz")]) == 0
    err = capsys.readouterr().err
    assert "warning: --ranks SUBJ 50 is more than the data's 6; used 6" in err and "EXPR" not in err
