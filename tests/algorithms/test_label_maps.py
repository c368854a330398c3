import numpy as np
import pytest

from zisvfm_lite import masks_to_labels
from zisvfm_lite.algorithms.label_maps import depth_noise_filter, largest_component


def test_smaller_mask_wins_overlap_and_ids_follow_order():
    masks = np.zeros((2, 6, 6), bool)
    masks[0, :, :] = True
    masks[1, 2:4, 2:4] = True
    labels = masks_to_labels(masks)
    assert (labels[2:4, 2:4] == 2).all() and (labels == 1).sum() == 32


def test_baseline_area_rules():
    masks = np.zeros((3, 10, 10), bool)
    masks[0, :9, :] = True      # 90 % of the image: background under the 80 % rule
    masks[1, 0, :4] = True      # 4 px: under min_area 5
    masks[2, 5:8, 5:8] = True
    labels = masks_to_labels(masks, min_area=5, max_fraction=0.8)
    assert set(np.unique(labels)) == {0, 3}
    assert masks_to_labels(np.zeros((0, 3, 3), bool)).shape == (3, 3)


def test_largest_component_and_noise_filter():
    masks = np.zeros((2, 8, 8), bool)
    masks[0, 0:2, 0:2] = True
    masks[0, 4:8, 4:8] = True
    out = largest_component(masks)
    assert out[0].sum() == 16 and not out[1].any()
    depth = np.full((8, 8), 800.0)
    depth[0, 0] = 0  # one hole: the nearest quarter of each mask is still far enough
    keep = depth_noise_filter(np.stack([masks[0], np.ones((8, 8), bool)]), depth, 200)
    assert keep.tolist() == [True, True]
    masks_holes = np.zeros((1, 8, 8), bool)
    masks_holes[0, :4, :4] = True
    depth[:4, :4] = 0  # a mask made of holes only
    assert depth_noise_filter(masks_holes, depth).tolist() == [False]
    with pytest.raises(ValueError, match="depth_mm"):
        depth_noise_filter(masks_holes, np.zeros((3, 3)))
