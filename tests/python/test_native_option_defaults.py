"""The Python options handed to C++ take their defaults from the C++ structs (one home per number),
and ``.native()`` hands the fields over unchanged."""
import dataclasses

import pytest

from facetensor import _native
from facetensor.reconstruct.fit import PhotoFitOptions
from facetensor.registration.scan_registration import RegistrationOptions
from facetensor.synthesise.binding import BindingOptions

R, S, F = _native.register, _native.synthesise, _native.reconstruct


def defaults(cls):
    return {f.name: f.default for f in dataclasses.fields(cls)}


def test_binding_defaults_are_the_cpp_ones_in_cm():
    d, cpp = defaults(BindingOptions), S.SurfaceBindingOptions()
    assert d["max_normal_angle_degrees"] == cpp.max_normal_angle_degrees
    assert d["neighbours"] == cpp.neighbours and isinstance(d["neighbours"], int)
    assert d["region_rings"] == cpp.region_rings
    assert (d["trust_cm"], d["contact_cm"], d["side_reach_cm"]) == (cpp.trust_distance, cpp.contact_distance,
                                                                      cpp.side_reach)
    assert d["still_piece_fraction"] == cpp.still_piece_fraction
    assert (d["near_cm"], d["far_cm"]) == (0.5, 1.5)  # the binding's own falloff, not C++'s generic 1 to 2
    o = BindingOptions().native(0.1)  # a mesh in mm: distances x 10
    assert o.near_distance == pytest.approx(5.0) and o.side_reach == pytest.approx(10.0)
    assert o.neighbours == cpp.neighbours


def test_registration_defaults_are_the_cpp_ones():
    d = defaults(RegistrationOptions)
    model_fit, rules = R.MorphableModelFitOptions(), R.CorrespondenceRules()
    assert d["reject_angle_degrees"] == rules.reject_angle_degrees == 60
    assert d["reject_factor"] == model_fit.rules.reject_factor == 3
    assert d["morphable_model_iterations"] == model_fit.iterations
    assert d["landmark_weight"] == model_fit.landmark_weight
    o = RegistrationOptions(reject_angle_degrees=45.0, threads=2, tangential_weight=0.3)
    rigid = o.rigid_icp_native(7)
    assert (rigid.max_iterations, rigid.reject_angle_degrees, rigid.reject_factor, rigid.threads) == (7, 45, 3, 2)
    fit = o.morphable_model_fit_native()
    assert (fit.iterations, fit.rules.reject_angle_degrees, fit.rules.threads) == (12, 45, 2)
    nonrigid = o.nonrigid_icp_native(((5.0, 0.5, 3),))
    assert len(nonrigid.stages) == 1 and nonrigid.tangential_weight == 0.3 and nonrigid.rules.threads == 2
    assert len(o.nonrigid_icp_native(None).stages) == len(R.NonrigidIcpOptions().stages)


def test_photo_fit_defaults_are_the_cpp_ones():
    d, cpp = defaults(PhotoFitOptions), F.FaceFitOptions()
    for name in ("identity_regularisation", "expression_regularisation", "iterations", "contour_weight"):
        assert d[name] == getattr(cpp, name), name
