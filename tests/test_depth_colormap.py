import matplotlib
import numpy as np
import pytest

from zisvfm_lite import RELEASED_COLORIZATION, colorize_depth
from zisvfm_lite.algorithms.depth_colormap import HOLE_COLOR

VIRIDIS = (matplotlib.colormaps["viridis"](np.linspace(0, 1, 256))[:, :3] * 255 + 0.5).astype(np.uint8)


def test_linear_ramp_maps_to_colormap_ends_and_holes_are_black():
    depth = np.array([[0, 1000, 1500, 2000]], np.uint16)
    out = colorize_depth(depth, percentiles=None)
    assert out.dtype == np.uint8 and out.shape == (1, 4, 3)
    assert tuple(out[0, 0]) == HOLE_COLOR
    np.testing.assert_array_equal(out[0, 1], VIRIDIS[0])       # nearest valid -> first colour
    np.testing.assert_array_equal(out[0, 3], VIRIDIS[255])     # farthest -> last colour
    np.testing.assert_array_equal(out[0, 2], VIRIDIS[128])     # midpoint: round(0.5 * 255) = 128


def test_holes_do_not_disturb_normalisation():
    rng = np.random.default_rng(0)
    depth = rng.uniform(600, 1200, (30, 40))
    with_holes = depth.copy()
    holes = rng.random(depth.shape) < 0.3
    with_holes[holes] = 0
    a = colorize_depth(depth, depth_range=(600, 1200))
    b = colorize_depth(with_holes, depth_range=(600, 1200))
    np.testing.assert_array_equal(a[~holes], b[~holes])
    assert (b[holes] == 0).all()


def test_percentile_range_is_robust_to_outliers():
    depth = np.full((100, 100), 800.0)
    depth[:, 50:] = 900.0
    depth[0, 0] = 60000.0  # one flying pixel in 10,000
    out = colorize_depth(depth, percentiles=(1, 99))
    # the two real surfaces still get the two ends of the colormap
    np.testing.assert_array_equal(out[5, 0], VIRIDIS[0])
    np.testing.assert_array_equal(out[5, 99], VIRIDIS[255])
    plain = colorize_depth(depth, percentiles=None)
    assert (plain[5, 99] != VIRIDIS[255]).any()  # min-max squeezes both surfaces together


def test_inverse_depth_reverses_order_and_released_preset():
    depth = np.array([[500.0, 1000.0, 2000.0]])
    direct = colorize_depth(depth, "gray", percentiles=None)[0, :, 0]
    inverse = colorize_depth(depth, "gray", inverse=True, percentiles=None)[0, :, 0]
    assert direct[0] < direct[1] < direct[2]
    assert inverse[0] > inverse[1] > inverse[2]
    released = colorize_depth(np.array([[0.0, 500.0, 1000.0]]), **RELEASED_COLORIZATION)
    inferno = (matplotlib.colormaps["inferno"](np.linspace(0, 1, 256))[:, :3] * 255 + 0.5).astype(np.uint8)
    # released code: holes are 0 inside the min-max range, nearest pixel brightest
    np.testing.assert_array_equal(released[0, 0], inferno[0])
    np.testing.assert_array_equal(released[0, 1], inferno[255])


def test_all_holes_and_constant_depth():
    assert (colorize_depth(np.zeros((4, 5))) == 0).all()
    out = colorize_depth(np.full((3, 3), 700.0))
    assert (out == VIRIDIS[0]).all()


def test_torch_input_accepted():
    torch = pytest.importorskip("torch")
    depth = torch.full((4, 4), 900.0)
    assert colorize_depth(depth).shape == (4, 4, 3)


@pytest.mark.parametrize("bad, match", [
    (np.zeros((2, 2, 3)), "depth: expected a 2-D"),
    (np.array([[np.nan, 1.0]]), "NaN"),
    (np.array([[-1.0, 1.0]]), ">= 0"),
    (np.zeros((0, 4)), "non-empty"),
    (np.array([["a"]]), "numeric"),
])
def test_bad_depth(bad, match):
    with pytest.raises(ValueError, match=match):
        colorize_depth(bad)


def test_bad_options():
    with pytest.raises(ValueError, match="colormap"):
        colorize_depth(np.ones((2, 2)), "not-a-map")
    with pytest.raises(ValueError, match="percentiles"):
        colorize_depth(np.ones((2, 2)), percentiles=(99, 1))
    with pytest.raises(ValueError, match="depth_range"):
        colorize_depth(np.ones((2, 2)), depth_range=(1000, 500))
