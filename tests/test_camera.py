"""The one home of the camera (zisvfm_lite.camera): every accepted form of intrinsics, one error style,
and back-projection that agrees between the organised point map and the robot's point lists."""
import numpy as np
import pytest

from zisvfm_lite.camera import Intrinsics, as_intrinsics, backproject, point_map

K = np.array([[600.0, 0.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])


def test_every_form_of_intrinsics_gives_the_same_camera():
    expected = Intrinsics(600.0, 610.0, 320.0, 240.0)
    for given in (expected, K, K.tolist(), (600, 610, 320, 240), {"fx": 600, "fy": 610, "cx": 320, "cy": 240}):
        assert as_intrinsics(given) == expected, given
    assert as_intrinsics(None) == Intrinsics.default() and as_intrinsics(None).defaulted
    half = as_intrinsics(None, (240, 320))
    assert (half.fx, half.cx, half.cy, half.defaulted) == (285.0, 159.5, 119.5, True)


def test_a_wrong_type_is_a_type_error_and_a_wrong_value_a_value_error_naming_intrinsics():
    for wrong_type in ("570", b"570", object()):
        with pytest.raises(TypeError, match="intrinsics: expected"):
            as_intrinsics(wrong_type)
    with pytest.raises(ValueError, match=r"intrinsics: expected .* got shape \(2,\)"):
        as_intrinsics((570.0, 570.0))
    with pytest.raises(ValueError, match="skew"):
        as_intrinsics([[600.0, 5.0, 320.0], [0.0, 610.0, 240.0], [0.0, 0.0, 1.0]])
    with pytest.raises(ValueError, match="keys fx, fy, cx, cy"):
        as_intrinsics({"fx": 600, "fy": 610})
    with pytest.raises(ValueError, match="focal length"):
        as_intrinsics((0.0, 610.0, 320.0, 240.0))


def test_point_map_and_backproject_are_one_pinhole_model():
    depth = np.zeros((6, 8))
    depth[2, 5], depth[4, 1] = 1000.0, 2500.0
    grid = point_map(depth, K)
    assert grid.shape == (6, 8, 3) and not grid[0, 0].any()            # holes are 0
    assert np.allclose(grid[2, 5], [(5 - 320.0) / 600.0 * 1000.0, (2 - 240.0) / 610.0 * 1000.0, 1000.0])
    points, pixels = backproject(depth, K)
    assert pixels.tolist() == [[2, 5], [4, 1]]
    assert np.allclose(points * 1000.0, grid[pixels[:, 0], pixels[:, 1]], rtol=1e-12)
