from pathlib import Path

import matplotlib
import numpy as np
import pytest

from zisvfm_lite import RELEASED_COLORIZATION, colorize_depth
from zisvfm_lite.algorithms.depth_colormap import HOLE_COLOR

#: matplotlib's own uint8 table: entry i of the colormap, times 255, truncated
VIRIDIS = matplotlib.colormaps["viridis"](np.arange(256), bytes=True)[:, :3]
INFERNO = matplotlib.colormaps["inferno"](np.arange(256), bytes=True)[:, :3]
SAMPLES = Path(__file__).resolve().parents[2].parent / "shared" / "samples"


def test_linear_ramp_maps_to_colormap_ends_and_holes_are_black():
    depth = np.array([[0, 1000, 1500, 2000]], np.uint16)
    out = colorize_depth(depth, percentiles=None)
    assert out.dtype == np.uint8 and out.shape == (1, 4, 3)
    assert tuple(out[0, 0]) == HOLE_COLOR
    np.testing.assert_array_equal(out[0, 1], VIRIDIS[0])       # nearest valid -> first colour
    np.testing.assert_array_equal(out[0, 3], VIRIDIS[255])     # farthest -> last colour
    np.testing.assert_array_equal(out[0, 2], VIRIDIS[128])     # midpoint: floor(0.5 * 256) = 128
    ramp = colorize_depth(np.array([[1000.0, 1100.0, 2000.0]]), percentiles=None)
    np.testing.assert_array_equal(ramp[0, 1], VIRIDIS[25])     # x = 0.1: floor(25.6) = 25, not round(25.5)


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
    # released code: holes are 0 inside the min-max range, nearest pixel brightest;
    # 1000 mm -> (1/1000) / (1/500) = 0.5 -> entry 128
    np.testing.assert_array_equal(released[0], INFERNO[[0, 255, 128]])


def released_colouring(depth: np.ndarray) -> np.ndarray:
    """The released code's ``_depth_to_colored_image`` (Yinmlmaoliang/zisvfm model/zisvfm.py),
    written here from its description: 1 / (d + 1e-6) on valid pixels, holes 0, min-max over
    every pixel, ``(plt.get_cmap('inferno')(x) * 255).astype(np.uint8)``."""
    valid = depth != 0
    x = np.zeros(depth.shape, dtype=float)
    x[valid] = (1 / (depth + 1e-6))[valid]
    x = (x - x.min()) / (x.max() - x.min())
    return (matplotlib.colormaps["inferno"](x) * 255).astype(np.uint8)[..., :3]


def _assert_within_one_level(ours, theirs):
    gap = np.abs(ours.astype(int) - theirs.astype(int))
    assert gap.max() <= 1
    assert (gap == 0).all(axis=-1).mean() > 0.999


@pytest.mark.parametrize("holes", [0.0, 0.2])
def test_released_preset_reproduces_the_released_code(holes):
    rng = np.random.default_rng(int(holes * 10))
    depth = rng.uniform(450, 2500, (120, 160)).astype(np.uint16)  # sensor frames are uint16 mm
    depth[rng.random(depth.shape) < holes] = 0
    ours = colorize_depth(depth, **RELEASED_COLORIZATION)
    _assert_within_one_level(ours, released_colouring(depth))
    # the kit's default (percentiles, holes black) is visibly another image
    kit = colorize_depth(depth, "inferno", inverse=True)
    assert np.abs(kit.astype(int) - released_colouring(depth).astype(int)).max() > 10


@pytest.mark.skipif(not SAMPLES.is_dir(), reason="shared sample frames not present")
def test_released_preset_on_the_real_sample_frames():
    from PIL import Image

    paths = sorted(SAMPLES.glob("*_depth.png"))
    assert paths
    for path in paths:
        depth = np.array(Image.open(path))
        assert (depth == 0).any()  # real frames have holes: the case where the range differs
        _assert_within_one_level(colorize_depth(depth, **RELEASED_COLORIZATION), released_colouring(depth))


def test_all_holes_and_constant_depth():
    assert (colorize_depth(np.zeros((4, 5))) == 0).all()
    assert (colorize_depth(np.zeros((4, 5)), **RELEASED_COLORIZATION) == INFERNO[0]).all()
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
    with pytest.raises(TypeError, match="percentiles"):
        colorize_depth(np.ones((2, 2)), percentiles=5)
    with pytest.raises(ValueError, match="depth_range"):
        colorize_depth(np.ones((2, 2)), depth_range=(1000, 500))


def test_pipeline_released_mode_colours_depth_as_the_released_code():
    from zisvfm_lite.models.interfaces import Backends
    from zisvfm_lite.pipeline import ZISVFM, PipelineConfig

    class NoProposals:
        name, is_standin = "none", True

        def generate(self, colorized_depth, depth_mm=None):
            return []

    rng = np.random.default_rng(3)
    depth = rng.uniform(500, 1500, (48, 64))
    depth[rng.random(depth.shape) < 0.1] = 0
    depth[0, 0] = 9000.0  # a far outlier: the kit's percentile range clips it, the released min-max does not
    released = ZISVFM(PipelineConfig.released(), backends=Backends(NoProposals(), None, None), verbose=False)
    _assert_within_one_level(released.propose(depth)[0], released_colouring(depth))
    kit = ZISVFM(PipelineConfig(), backends=Backends(NoProposals(), None, None), verbose=False)
    np.testing.assert_array_equal(kit.propose(depth)[0], colorize_depth(depth))
