import numpy as np
import pytest

from zisvfm_lite import (attention_entropy, background_patch_index, background_similarity, entropy_weights,
                         mask_background_scores, remove_background_masks)
from zisvfm_lite.algorithms.background import (ENTROPY_EPSILON, PATCH_ASSIGNMENTS, assign_patches_to_masks,
                                               cls_softmax_attention, patch_coverage)
from zisvfm_lite.models.interfaces import Backends, PatchFeatures
from zisvfm_lite.pipeline import ZISVFM, PipelineConfig

EPS = 1e-10


def released_entropy_weights(att):
    """compute_attention_entropy_weights of the released code (model/descriptor_model.py),
    written here from its description: per head p = a / sum(a),
    E = -sum (p + 1e-10) log2(p + 1e-10), w = log(sum_j E_j / E_i)."""
    p = att / att.sum(axis=1, keepdims=True)
    entropy = -((p + EPS) * np.log2(p + EPS)).sum(axis=1)
    return np.log(entropy.sum() / entropy), entropy


def test_entropy_hand_values():
    att = np.array([[0.25, 0.25, 0.25, 0.25],   # uniform over 4: 2 bits
                    [1.0, 0.0, 0.0, 0.0],       # one-hot: 0 bits (zero entries contribute 0)
                    [2.0, 2.0, 0.0, 0.0]])      # unnormalised, uniform over 2: 1 bit
    np.testing.assert_allclose(attention_entropy(att, epsilon=0), [2.0, 0.0, 1.0])
    # the released code's epsilon: the one-hot row gets 3 eps log2(1/eps) - (1 + eps) log2(1 + eps)
    one_hot = 3 * EPS * np.log2(1 / EPS) - (1 + EPS) * np.log2(1 + EPS)
    np.testing.assert_allclose(attention_entropy(att), [2.0, one_hot, 1.0], rtol=1e-6)
    assert ENTROPY_EPSILON == EPS
    with pytest.raises(ValueError, match="epsilon"):
        attention_entropy(att, epsilon=-1)


def test_entropy_and_weights_equal_the_released_code():
    rng = np.random.default_rng(7)
    for _ in range(20):
        att = rng.dirichlet(np.full(300, rng.uniform(0.05, 3)), size=12) * rng.uniform(0.2, 1, (12, 1))
        weights, entropy = released_entropy_weights(att)
        np.testing.assert_allclose(attention_entropy(att), entropy, rtol=1e-12)
        np.testing.assert_allclose(entropy_weights(att), weights, rtol=1e-10)


def test_entropy_weights_eq2_hand_values():
    # entropies 2 and 1 bit -> ratios 2/3, 1/3 -> w = -ln(2/3), -ln(1/3)
    att = np.array([[1, 1, 1, 1], [1, 1, 0, 0]], float)
    np.testing.assert_allclose(entropy_weights(att), [-np.log(2 / 3), -np.log(1 / 3)])
    w = entropy_weights(att)
    assert w[1] > w[0]  # the more focused head weighs more


def test_entropy_weights_edge_cases():
    assert entropy_weights(np.array([[0.2, 0.8]])).tolist() == [1.0]            # one head
    np.testing.assert_allclose(entropy_weights(np.eye(3)), np.log(3))           # all one-hot: equal
    np.testing.assert_array_equal(entropy_weights(np.zeros((2, 3))), np.ones(2))  # no entropy at all
    att = np.array([[1, 0, 0], [1, 1, 1]], float)
    w = entropy_weights(att)
    assert np.isfinite(w).all() and w[0] > 15 > w[1]
    np.testing.assert_allclose(w, released_entropy_weights(att)[0], rtol=1e-9, atol=1e-12)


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


def _frames_with_register_share(rng, n_heads=6, n_patches=200, n_registers=4):
    """Softmax CLS rows over [CLS, registers, patches] whose register share differs per head."""
    logits = rng.normal(0, 1.0, (n_heads, 1 + n_registers + n_patches))
    logits[:, 1:1 + n_registers] += rng.uniform(0, 6, (n_heads, 1))  # per-head pull of the registers
    full = np.exp(logits - logits.max(axis=1, keepdims=True))
    full /= full.sum(axis=1, keepdims=True)
    raw = full[:, 1 + n_registers:]
    mass = raw.sum(axis=1)
    return raw, raw / mass[:, None], mass


def test_eq3_uses_the_raw_softmax_values_with_head_dependent_register_share():
    rng = np.random.default_rng(11)
    differs = 0
    for _ in range(300):
        raw, renormalised, mass = _frames_with_register_share(rng)
        assert mass.max() - mass.min() > 0.05
        np.testing.assert_allclose(cls_softmax_attention(renormalised, mass), raw, rtol=1e-12)
        weights, _ = released_entropy_weights(raw)  # the released code: entropy on p = a / sum(a)
        expected = int(np.argmin(weights @ raw))    # ... and Eq. (3) on the raw values
        assert background_patch_index(cls_softmax_attention(renormalised, mass), entropy_weights(raw)) == expected
        differs += background_patch_index(renormalised, entropy_weights(renormalised)) != expected
    assert differs > 30  # renormalising the rows would choose another patch in many frames


def test_cls_softmax_attention_checks_the_mass():
    att = np.full((2, 3), 1 / 3)
    np.testing.assert_array_equal(cls_softmax_attention(att), att)
    with pytest.raises(ValueError, match="attention_mass"):
        cls_softmax_attention(att, np.ones(3))
    with pytest.raises(ValueError, match="attention_mass"):
        cls_softmax_attention(att, np.array([0.5, np.nan]))


def _pipeline(**config):
    return ZISVFM(PipelineConfig(backend="standin", **config), backends=Backends(None, None, None), verbose=False)


def test_pipeline_stage2_uses_raw_attention_and_the_unweighted_scope():
    rng = np.random.default_rng(12)
    raw, renormalised, mass = _frames_with_register_share(rng, n_patches=24)
    keys = rng.normal(size=(6, 24, 4))
    feats = PatchFeatures(attention=renormalised, keys=keys, grid_shape=(4, 6), patch_size=2, padded_shape=(8, 12),
                          attention_mass=mass)
    masks = np.zeros((1, 8, 12), bool)
    masks[0, :4, :6] = True
    w, _ = released_entropy_weights(raw)
    entropies, weights, index, similarity, _ = _pipeline().background_scores(feats, masks)
    assert index == int(np.argmin(w @ raw))
    np.testing.assert_allclose(similarity, background_similarity(keys, w, index), rtol=1e-9)
    unweighted = int(np.argmin(raw.sum(axis=0)))
    # Table IV "w/o": the paper's reading drops the weights everywhere; the released flag in Eq. (3) only
    _, w_both, i_both, sim_both, _ = _pipeline(entropy_weighting=False).background_scores(feats, masks)
    assert i_both == unweighted and (w_both == 1).all()
    np.testing.assert_allclose(sim_both, background_similarity(keys, np.ones(6), unweighted), rtol=1e-9)
    _, _, i_eq3, sim_eq3, _ = _pipeline(entropy_weighting=False, unweighted_scope="eq3").background_scores(feats, masks)
    assert i_eq3 == unweighted
    np.testing.assert_allclose(sim_eq3, background_similarity(keys, w, unweighted), rtol=1e-9)
    assert not np.allclose(sim_eq3, sim_both)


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


def released_mask_scores(masks, similarity, grid, k, threshold=0.4):
    """_assign_patches_from_masks + filter_background_masks of the released code
    (model/filter_masks.py), from their description: a patch goes to the mask of highest
    coverage among those covering more than the threshold; a mask scores the mean over its
    patches and has none (background) without patches."""
    h, w = grid
    pad = np.zeros((len(masks), h * k, w * k))
    pad[:, :masks.shape[1], :masks.shape[2]] = masks
    cover = pad.reshape(len(masks), h, k, w, k).mean(axis=(2, 4)).reshape(len(masks), -1)
    patches = {i: [] for i in range(len(masks))}
    for p in range(h * w):
        valid = np.where(cover[:, p] > threshold)[0]
        if len(valid):
            patches[valid[np.argmax(cover[valid, p])]].append(p)
    return np.array([np.mean(similarity[v]) if v else np.nan for v in patches.values()])


def test_default_mask_scores_are_the_released_per_patch_rule():
    rng = np.random.default_rng(5)
    assert PATCH_ASSIGNMENTS[0] == "majority" and PipelineConfig().patch_assignment == "majority"
    for _ in range(20):
        labels = rng.integers(0, 6, (5, 7)).repeat(5, axis=0).repeat(5, axis=1)[:23, :31]  # blocky regions
        masks = np.stack([labels == i for i in range(1, 6)])
        masks[rng.integers(0, 5)] |= rng.random((23, 31)) < 0.1  # overlaps and specks
        sim = rng.uniform(-1, 1, 4 * 5)
        ours = mask_background_scores(masks, sim, (4, 5), 7)
        np.testing.assert_allclose(ours, released_mask_scores(masks, sim, (4, 5), 7), equal_nan=True)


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


# ----------------------------------------------------------------------------------------------
# PipelineConfig: the released code's settings, and Table I's 500 px / 80 % rule for ZISVFM
# ----------------------------------------------------------------------------------------------

def test_released_config_sets_every_stage2_and_colouring_difference():
    paper, released = PipelineConfig(), PipelineConfig.released()
    assert (paper.patch_assignment, paper.unweighted_scope, paper.dinov2_interpolation) == \
        ("majority", "eq3_eq4", "released")
    assert (paper.depth_percentiles, paper.depth_holes_in_range, paper.comparison_area_rule) == \
        ((1.0, 99.0), False, True)
    assert (released.colormap, released.inverse_depth, released.depth_percentiles, released.depth_holes_in_range) == \
        ("inferno", True, None, True)
    assert (released.unweighted_scope, released.dinov2_interpolation, released.patch_assignment) == \
        ("eq3", "released", "majority")
    assert PipelineConfig.released(unweighted_scope="eq3_eq4").unweighted_scope == "eq3_eq4"


@pytest.mark.parametrize("field, value", [("unweighted_scope", "eq4"), ("dinov2_interpolation", "bicubic"),
                                          ("dinov2_interpolation", "timm"), ("patch_assignment", "vote"),
                                          ("depth_percentiles", (99, 1)), ("depth_percentiles", (0, 101))])
def test_new_options_are_validated(field, value):
    with pytest.raises(ValueError, match=field):
        PipelineConfig(**{field: value})
    with pytest.raises(TypeError, match="comparison_area_rule"):
        PipelineConfig(comparison_area_rule="yes")
    with pytest.raises(TypeError, match="depth_percentiles"):   # a wrong type, not a wrong value
        PipelineConfig(depth_percentiles=5)


def test_table1_area_rule_applies_to_zisvfm_rows():
    from types import SimpleNamespace

    from zisvfm_lite.reproduce.runner import predict_frame

    labels = np.zeros((40, 50), np.int32)
    labels[:20, :20] = 1        # 400 px: under 500, background under the rule
    labels[20:, 20:] = 2        # 600 px: kept
    result = SimpleNamespace(labels=labels, timings={}, independent_proposals=np.zeros((0, 40, 50), bool),
                             scores=[], keep=[], counts=lambda: {})
    scene = SimpleNamespace(shape=(40, 50), rgb=None, depth=None, intrinsics=None, name="s")
    for rule, expected in [(True, {0, 2}), (False, {0, 1, 2})]:
        model = SimpleNamespace(config=PipelineConfig(comparison_area_rule=rule), segment=lambda *a: result)
        out, _ = predict_frame(model, "zisvfm-", scene)
        assert set(np.unique(out)) == expected
        assert ((out > 0) == (labels == 2 if rule else labels > 0)).all()
    whole = np.ones((40, 50), np.int32)  # one segment over 80 % of the image: background under the rule
    result.labels = whole
    model = SimpleNamespace(config=PipelineConfig(), segment=lambda *a: result)
    assert not predict_frame(model, "zisvfm", scene)[0].any()
