"""neutral -> happiness on the simulated set: the direction generalises to unseen subjects.

With 30 training subjects one unseen smile in 40 fell short of the midpoint; 60 separate all
(measured over two seeds and 60-80 subjects)."""
import numpy as np
import pytest

from facetensor.data.ict import load_ict
from facetensor.model.two_class import fit_two_class
from facetensor_lab.evaluation import two_class_report
from facetensor_lab.simulate import simulate


@pytest.fixture(scope="module")
def faces(ict_path):
    return simulate(load_ict(ict_path), n_subjects=70, seed=7, expressions=["HA"], levels=(3, 4), crop="face")


def test_direction_separates_held_out_subjects(faces):
    subjects = list(dict.fromkeys(faces.subject))
    train, test = set(subjects[:60]), subjects[60:]
    def pick(expr, level, subj):
        return faces.select(expression=expr, level=level, subjects=subj)

    tr_ne, tr_ha = pick("NE", 0, train), pick("HA", 4, train)
    model = fit_two_class(faces.vertices[np.r_[tr_ne, tr_ha]],
                          ["neutral"] * len(tr_ne) + ["happiness"] * len(tr_ha), ("neutral", "happiness"))
    te_ne, te_ha, te_ha3 = pick("NE", 0, test), pick("HA", 4, test), pick("HA", 3, test)
    assert len(te_ne) == len(te_ha) == 10
    t_ne, t_ha = model.project(faces.vertices[te_ne]), model.project(faces.vertices[te_ha])
    assert t_ne.max() < 0.5 < t_ha.min()  # every unseen face on its side of the midpoint
    # a lower intensity lands in between, in order
    t_ha3 = model.project(faces.vertices[te_ha3])
    assert t_ne.mean() < t_ha3.mean() < t_ha.mean()
    rep = two_class_report(model, faces.vertices[tr_ne], faces.vertices[tr_ha],
                           faces.vertices[te_ne], faces.vertices[te_ha])
    assert rep.accuracy == 1.0
    # synthesising t = 1 on the unseen neutral gets closer to the true smile than doing nothing
    assert rep.model_error.mean_mm < 0.8 * rep.no_change_error.mean_mm
    assert rep.model_error.p95_mm < rep.no_change_error.p95_mm
