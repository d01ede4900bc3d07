"""colour_space: the one sRGB <-> linear conversion (clipped to [0, 1], dtype kept)."""
import numpy as np

from facetensor import colour_space as cs
from facetensor.reconstruct import lighting
from facetensor.registration import colour


def test_round_trip_and_the_standard_s_points():
    x = np.linspace(0, 1, 1001)
    np.testing.assert_allclose(cs.linear_to_srgb(cs.srgb_to_linear(x)), x, atol=1e-12)
    np.testing.assert_allclose(cs.srgb_to_linear([0.0, 0.5, 1.0]), [0.0, 0.21404114, 1.0], atol=1e-8)


def test_dtype_is_kept_and_values_are_clipped_to_0_1_both_ways():
    x32 = np.array([-0.5, 0.2, 1.5], np.float32)
    assert cs.srgb_to_linear(x32).dtype == np.float32 and cs.linear_to_srgb(x32).dtype == np.float32
    assert cs.srgb_to_linear([0, 1]).dtype == np.float64 and cs.linear_to_srgb(np.array([0, 1])).dtype == np.float64
    for f in (cs.srgb_to_linear, cs.linear_to_srgb):  # 1 encodes to 1 - 1 ulp in float32 (1.055 - 0.055)
        np.testing.assert_allclose(f(x32)[[0, 2]], [0, 1], atol=1e-7)
        np.testing.assert_allclose(f(x32.astype(np.float64))[[0, 2]], [0, 1], atol=1e-12)


def test_the_stages_use_the_one_conversion():
    assert colour.srgb_to_linear is lighting.srgb_to_linear is cs.srgb_to_linear
    assert colour.linear_to_srgb is lighting.linear_to_srgb is cs.linear_to_srgb
