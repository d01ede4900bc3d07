"""The C++/Python boundary itself: poses and rotations from the core, options with the headers'
defaults, errors carrying .path, and misaligned arrays copied (not read misaligned)."""
import numpy as np
import pytest

from facetensor import _native, errors

core, reg = _native.core, _native.register


def misaligned(a):
    """A C-contiguous float64 copy of a whose data starts one byte off an 8-byte boundary."""
    a = np.ascontiguousarray(a, np.float64)
    buf = np.zeros(a.nbytes + 8, np.uint8)
    start = 1 if buf.ctypes.data % 8 == 0 else 0
    out = buf[start:start + a.nbytes].view(np.float64).reshape(a.shape)
    out[...] = a
    assert out.flags.c_contiguous and not out.flags.aligned
    return out


def test_similarity_apply_inverse_compose():
    R = core.axis_angle_rotation([0.2, 1.0, -0.3], 37.0)
    T = core.Similarity(R, [1.0, -2.0, 0.5], 1.7)
    X = np.random.default_rng(0).normal(size=(20, 3))
    np.testing.assert_allclose(T.apply(X), 1.7 * X @ R.T + [1.0, -2.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(T.inverse().apply(T.apply(X)), X, atol=1e-12)
    U = core.Similarity(core.euler_rotation([10.0, 20.0, 30.0]), [0.0, 1.0, 0.0], 0.5)
    np.testing.assert_allclose(T.compose(U).apply(X), T.apply(U.apply(X)), atol=1e-12)
    assert T.s == 1.7 and T.R.shape == (3, 3) and not T.R.flags.writeable
    with pytest.raises(errors.InputError, match="not a rotation"):
        core.Similarity(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(ValueError, match="Similarity: t"):
        core.Similarity(t=[1.0, 2.0])
    with pytest.raises(ValueError, match="scale"):
        core.Similarity(s=0.0)


def test_rotation_builders():
    Rz = core.axis_angle_rotation([0, 0, 2.0], 90.0)
    np.testing.assert_allclose(Rz @ [1.0, 0, 0], [0, 1.0, 0], atol=1e-15)
    # Euler "xyz": x first, then y, then z, about the fixed axes
    E = core.euler_rotation([30.0, -20.0, 10.0], "xyz")
    want = core.axis_angle_rotation([0, 0, 1.0], 10.0) @ core.axis_angle_rotation([0, 1.0, 0], -20.0) \
        @ core.axis_angle_rotation([1.0, 0, 0], 30.0)
    np.testing.assert_allclose(E, want, atol=1e-15)
    q = core.quaternion_rotation([np.cos(np.pi / 8), 0, 0, np.sin(np.pi / 8)])  # 45 degrees about z
    np.testing.assert_allclose(q, core.axis_angle_rotation([0, 0, 1.0], 45.0), atol=1e-15)
    axes = core.axis_aligned_rotations()
    assert len(axes) == 24 and np.array_equal(axes[0], np.eye(3))
    assert len({R.tobytes() for R in axes}) == 24
    assert all(np.isclose(np.linalg.det(R), 1) and set(np.abs(R).ravel()) <= {0.0, 1.0} for R in axes)
    with pytest.raises(ValueError, match="order"):
        core.euler_rotation([0.0, 0, 0], "xxz")
    with pytest.raises(ValueError, match="axis"):
        core.axis_angle_rotation([0.0, 0, 0], 10.0)


def test_options_carry_the_header_defaults():
    n = reg.NonrigidIcpOptions()
    assert n.stages == [] and n.solver == reg.NonrigidSolver.iterative and n.rules.reject_angle_degrees == 60
    n.rules.reject_angle_degrees = 45.0  # the nested rules are the options' own, not a copy
    assert n.rules.reject_angle_degrees == 45.0
    m = reg.MorphableModelFitOptions()
    assert m.rules.reject_factor == 3.0 and m.iterations == 12 and m.rules.threads == 1
    assert reg.RigidIcpOptions().threads == 0 and reg.RigidIcpOptions().reject_angle_degrees == 180
    assert core.available_threads() >= 1


def test_errors_carry_the_path(tmp_path):
    missing = str(tmp_path / "nope.obj")
    with pytest.raises(errors.MissingFileError) as caught:
        _native.io.read_mesh(missing)
    assert caught.value.path == missing and isinstance(caught.value, FileNotFoundError)
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    with pytest.raises(errors.InputError) as caught:
        _native.io.read_mesh(str(bad))
    assert caught.value.path == str(bad) and isinstance(caught.value, ValueError)
    with pytest.raises(errors.InputError) as caught:  # not about a file: no path
        reg.NearestNeighbours(np.zeros((0, 3)))
    assert caught.value.path is None


def test_misaligned_arrays_are_copied_not_misread():
    rng = np.random.default_rng(3)
    V = rng.normal(size=(50, 3))
    T = np.array([[i, i + 1, i + 2] for i in range(48)], np.int32)
    odd = misaligned(V)
    np.testing.assert_array_equal(reg.vertex_normals(odd, T), reg.vertex_normals(V, T))
    np.testing.assert_array_equal(core.Similarity(s=2.0).apply(odd), 2.0 * V)
    idx, _ = reg.NearestNeighbours(odd).query(misaligned(V[:5]))
    np.testing.assert_array_equal(idx[:, 0], np.arange(5))


def test_results_are_views_of_the_result_object():
    V = np.random.default_rng(4).normal(size=(40, 3))
    T = np.array([[i, i + 1, i + 2] for i in range(38)], np.int32)
    cleaned = _native.preprocess.remove_degenerate_faces(V, T)
    a = cleaned.vertices
    assert not a.flags.writeable and np.shares_memory(a, cleaned.vertices)
    del cleaned
    np.testing.assert_array_equal(a, V)  # the view keeps its result alive
