import numpy as np
import pytest

from zisvfm_lite import (attention_entropy, background_patch_index, background_similarity, entropy_weights,
                         mask_background_scores, remove_background_masks)
from zisvfm_lite.algorithms.background import assign_patches_to_masks, patch_coverage


def test_entropy_hand_values():
    att = np.array([[0.25, 0.25, 0.25, 0.25],   # uniform over 4: 2 bits
                    [1.0, 0.0, 0.0, 0.0],       # one-hot: 0 bits (zero entries contribute 0)
                    [2.0, 2.0, 0.0, 0.0]])      # unnormalised, uniform over 2: 1 bit
    np.testing.assert_allclose(attention_entropy(att), [2.0, 0.0, 1.0])


def test_entropy_weights_eq2_hand_values():
    # entropies 2 and 1 bit -> ratios 2/3, 1/3 -> w = -ln(2/3), -ln(1/3)
    att = np.array([[1, 1, 1, 1], [1, 1, 0, 0]], float)
    np.testing.assert_allclose(entropy_weights(att), [-np.log(2 / 3), -np.log(1 / 3)])
    w = entropy_weights(att)
    assert w[1] > w[0]  # the more focused head weighs more


def test_entropy_weights_edge_cases():
    assert entropy_weights(np.array([[0.2, 0.8]])).tolist() == [1.0]            # one head
    np.testing.assert_array_equal(entropy_weights(np.eye(3)), np.ones(3))       # all one-hot
    w = entropy_weights(np.array([[1, 0, 0], [1, 1, 1]], float))
    assert np.isfinite(w).all() and w[0] == pytest.approx(-np.log(1e-12))


def test_entropy_weights_invariant_to_row_scaling():
    rng = np.random.default_rng(1)
    att = rng.random((6, 50))
    np.testing.assert_allclose(entropy_weights(att), entropy_weights(att * rng.uniform(0.1, 10, (6, 1))))


def test_background_patch_index_eq3():
    att = np.array([[0.1, 0.5, 0.4], [0.6, 0.1, 0.3]])
    # unweighted sums: 0.7, 0.6, 0.7 -> patch 1; weight head 0 by 3: 0.9, 1.6, 1.5 -> patch 0
    assert background_patch_index(att, np.ones(2)) == 1
    assert background_patch_index(att, np.array([3.0, 1.0])) == 0
    with pytest.raises(ValueError, match="weights"):
        background_patch_index(att, np.ones(3))


def test_background_similarity_hand_example():
    # 2 heads, 3 patches, d = 2
    keys = np.array([[[1, 0], [0, 1], [1, 0]],
                     [[0, 1], [0, 1], [0, 0]]], float)
    # unweighted patch features: p0 = (1,0,0,1), p1 = (0,1,0,1), p2 = (1,0,0,0)
    sim = background_similarity(keys, np.ones(2), 0)
    np.testing.assert_allclose(sim, [1.0, 0.5, 1 / np.sqrt(2)])
    # weighting head 1 by 0 leaves only head 0: p0 = (1,0), p1 = (0,1), p2 = (1,0)
    np.testing.assert_allclose(background_similarity(keys, np.array([1.0, 0.0]), 0), [1.0, 0.0, 1.0])


def test_background_similarity_matches_explicit_eq4_eq5():
    rng = np.random.default_rng(2)
    keys, w = rng.normal(size=(4, 20, 8)), rng.uniform(0.5, 2, 4)
    f = np.concatenate([w[i] * keys[i] for i in range(4)], axis=1)
    f = f / np.linalg.norm(f, axis=1, keepdims=True)
    np.testing.assert_allclose(background_similarity(keys, w, 7), f @ f[7])


def test_zero_feature_patch_and_bad_index():
    keys = np.zeros((1, 2, 3))
    keys[0, 0] = 1
    np.testing.assert_allclose(background_similarity(keys, np.ones(1), 0), [1.0, 0.0])
    with pytest.raises(ValueError, match="index"):
        background_similarity(keys, np.ones(1), 5)


def _two_masks():
    masks = np.zeros((2, 4, 6), bool)
    masks[0, :, :2] = True           # left 2 columns
    masks[1, :2, 2:] = True          # top-right block
    return masks


def test_patch_coverage_with_padding():
    # 4x6 image, patch 3 -> padded 6x6, grid 2x2
    cov = patch_coverage(_two_masks(), (2, 2), 3)
    np.testing.assert_allclose(cov[0], [[6 / 9, 0], [2 / 9, 0]])
    np.testing.assert_allclose(cov[1], [[2 / 9, 6 / 9], [0, 0]])
    with pytest.raises(ValueError, match="grid_shape"):
        patch_coverage(_two_masks(), (3, 3), 3)


def test_mask_scores_pixel_and_majority():
    sim = np.array([0.9, 0.1, 0.5, 0.3])  # grid (2, 2)
    masks = _two_masks()
    pixel = mask_background_scores(masks, sim, (2, 2), 3, "pixel")
    np.testing.assert_allclose(pixel, [(6 * 0.9 + 2 * 0.5) / 8, (2 * 0.9 + 6 * 0.1) / 8])
    majority = mask_background_scores(masks, sim, (2, 2), 3, "majority", coverage_threshold=0.4)
    # patch 0 -> mask 0 (6/9), patch 1 -> mask 1 (6/9), patch 2: best 2/9 < 0.4 -> nobody
    np.testing.assert_allclose(majority, [0.9, 0.1])
    owner = assign_patches_to_masks(patch_coverage(masks, (2, 2), 3), 0.4)
    np.testing.assert_array_equal(owner, [[0, 1], [-1, -1]])


def test_mask_without_patch_is_nan_and_removed():
    masks = np.zeros((2, 6, 6), bool)
    masks[0] = True
    masks[1, 0, 0] = True          # one pixel: never owns a patch under majority
    scores = mask_background_scores(masks, np.zeros(4), (2, 2), 3, "majority")
    assert scores[0] == 0.0 and np.isnan(scores[1])
    kept, keep = remove_background_masks(masks, scores, 0.47)
    assert keep.tolist() == [True, False] and kept.shape == (1, 6, 6)
    # with pixel assignment the small mask is scored
    assert not np.isnan(mask_background_scores(masks, np.zeros(4), (2, 2), 3, "pixel")).any()


def test_remove_background_threshold_is_strict():
    masks = np.ones((3, 2, 2), bool)
    kept, keep = remove_background_masks(masks, np.array([0.47, 0.4700001, 0.1]), tau=0.47)
    assert keep.tolist() == [True, False, True]  # exceeding tau is background; equal is kept


def test_zero_masks_are_normal():
    scores = mask_background_scores(np.zeros((0, 6, 6), bool), np.zeros(4), (2, 2), 3)
    assert scores.shape == (0,)
    kept, keep = remove_background_masks(np.zeros((0, 6, 6), bool), scores)
    assert kept.shape == (0, 6, 6) and keep.shape == (0,)


def test_bad_inputs_name_the_argument():
    with pytest.raises(ValueError, match="cls_attention"):
        entropy_weights(np.ones(5))
    with pytest.raises(ValueError, match="cls_attention"):
        entropy_weights(-np.ones((2, 3)))
    with pytest.raises(ValueError, match="keys"):
        background_similarity(np.ones((2, 3)), np.ones(2), 0)
    with pytest.raises(ValueError, match="similarity"):
        mask_background_scores(_two_masks(), np.zeros(5), (2, 2), 3)
    with pytest.raises(ValueError, match="assignment"):
        mask_background_scores(_two_masks(), np.zeros(4), (2, 2), 3, "vote")
    with pytest.raises(ValueError, match="scores"):
        remove_background_masks(_two_masks(), np.zeros(3))
