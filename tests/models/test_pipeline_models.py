"""The whole pipeline with tiny random models of the real architectures (segment-anything's SAM,
timm's DINOv2 ViT with registers) on a bundled scene: what a user with checkpoints runs, minus
the weights. Random weights make meaningless masks, so this checks the plumbing, not accuracy."""
import numpy as np
import pytest

pytest.importorskip("segment_anything")
pytest.importorskip("timm")

from tests.support.tiny_models import tiny_dinov2, tiny_sam  # noqa: E402

from zisvfm_lite import PipelineConfig, ZISVFM, bundled_scenes  # noqa: E402

# A coarse point grid and no quality thresholds, so the random SAM still yields proposals quickly.
TEST_AMG = {"points_per_side": 4, "pred_iou_thresh": 0.0, "stability_score_thresh": 0.0, "box_nms_thresh": 0.5}


@pytest.fixture(scope="module")
def result_and_model():
    import torch

    torch.set_num_threads(2)
    scene = bundled_scenes()[0]
    config = PipelineConfig(backend="foundation", amg_settings=TEST_AMG, tau=2.0, device="cpu")  # tau 2: keep all
    model = ZISVFM(config, sam=tiny_sam(seed=0), vit=tiny_dinov2(reg_tokens=4), verbose=False)
    return scene, model, model.segment(scene.rgb, scene.depth)


def test_foundation_backends_are_named_and_not_standin(result_and_model):
    _, model, result = result_and_model
    assert not model.is_standin and not result.is_standin
    assert "SAM" in model.backends.proposals.name and "DINOv2" in model.backends.descriptor.name
    assert "STAND-IN" not in result.backend


def test_shapes_at_every_stage(result_and_model):
    scene, _, r = result_and_model
    h, w = scene.rgb.shape[:2]
    assert r.colorized_depth.shape == (h, w, 3) and r.colorized_depth.dtype == np.uint8
    assert r.raw_proposals.ndim == 3 and r.raw_proposals.shape[1:] == (h, w) and len(r.raw_proposals) > 0
    grid = (-(-h // 14), -(-w // 14))
    assert r.features.grid_shape == grid
    n_p = grid[0] * grid[1]
    # 4 register tokens + CLS are left out: exactly one attention value and one key per patch
    assert r.features.attention.shape == (4, n_p) and r.features.keys.shape[:2] == (4, n_p)
    np.testing.assert_allclose(r.features.attention.sum(axis=1), 1.0, atol=1e-5)
    assert r.entropies.shape == r.weights.shape == (4,)
    assert 0 <= r.background_patch < n_p and r.similarity.shape == (n_p,)
    assert r.scores.shape == (len(r.independent_proposals),)
    assert r.final_masks.shape == (len(r.kept_proposals), h, w)


def test_independent_proposals_are_disjoint(result_and_model):
    _, _, r = result_and_model
    assert r.independent_proposals.sum(axis=0).max() <= 1


def test_prompts_inside_proposals_and_labels_consistent(result_and_model):
    _, _, r = result_and_model
    assert len(r.point_prompts) == len(r.kept_proposals) > 0
    for pts, mask in zip(r.point_prompts, r.kept_proposals):
        assert mask[pts[:, 1], pts[:, 0]].all()
    for i, mask in enumerate(r.final_masks):
        assert mask[r.labels == i + 1].all()
    assert set(np.unique(r.labels)) - {0} <= set(range(1, len(r.final_masks) + 1))
