"""Command line of the lab: ``python -m facetensor_lab <command>`` (PYTHONPATH=addon:lab).

    simulate         write the simulated BU-3DFE twin (see facetensor_lab.simulate)
    train-two-class  learn a PCA + mLDA direction between two classes of a written set,
                     and report its error on the held-out subjects
    train-tensor     learn the tensor model (HOSVD, pairwise directions, personalisation)
    train-asm        learn the active shape model (PCA modes within ±3 sqrt(lambda))
    register         register the template to every scan of a data set (-> a registered set .npz,
                     which the train-* commands take as --data)
    info             describe a model file (any kind)
    reconstruct      a textured face on the ICT topology from a photo and its 68 landmarks
                     (-> OBJ + MTL + albedo PNG + alpha PNG + JSON report)

Every command but ``simulate`` is the add-on's (``python -m facetensor``), with its exit codes
(docs/reliability.md).
"""
from __future__ import annotations

from collections.abc import Sequence

from facetensor import cli
from facetensor.data import facs
from facetensor.data.face_set import FaceSet

from .evaluation import two_class_report


def print_held_out_report(model, data: FaceSet, train, test, faces) -> None:
    """The two-class model on the held-out subjects' (from, to) pairs, against the training
    mean displacement and the unchanged face."""
    codes = [facs.expression_code(c) for c in model.classes]
    pairs = [(i, j) for s in test for i in faces(codes[0], {s}) for j in faces(codes[1], {s})]
    pairs_train = [(i, j) for s in train for i in faces(codes[0], {s}) for j in faces(codes[1], {s})]
    if pairs and pairs_train:
        rep = two_class_report(model, data.vertices[[i for i, _ in pairs_train]],
                               data.vertices[[j for _, j in pairs_train]],
                               data.vertices[[i for i, _ in pairs]], data.vertices[[j for _, j in pairs]],
                               model.units)
        print(f"on {len(test)} held-out subjects:")
        for line in rep.lines():
            print("  " + line)


def train_two_class(argv: Sequence[str]) -> int:
    return cli.train_two_class(argv, held_out_report=print_held_out_report)


def simulate(argv: Sequence[str]) -> int:
    from .simulate import main as simulate_main
    return simulate_main(argv)


COMMANDS = {**cli.COMMANDS, "simulate": simulate, "train-two-class": train_two_class}


def main(argv: Sequence[str] | None = None) -> int:
    return cli.main(argv, COMMANDS, __doc__)
