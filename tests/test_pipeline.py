"""The pipeline's wiring, with small deterministic fake models (the real and stand-in models
have their own tests; the tiny-random-model run of the whole pipeline is in test_pipeline_models.py)."""
import numpy as np
import pytest

from zisvfm_lite import PipelineConfig, ZISVFM
from zisvfm_lite.models.interfaces import Backends, PatchFeatures

H, W, K = 56, 70, 14


def _scene():
    """A plane at 1000 mm with two boxes at 800 mm; RGB: grey background, coloured boxes."""
    depth = np.full((H, W), 1000.0)
    rgb = np.full((H, W, 3), 120, np.uint8)
    gt = np.zeros((H, W), np.int32)
    for label, (y, x, color) in enumerate([(10, 8, (200, 30, 30)), (30, 40, (30, 30, 200))], 1):
        depth[y:y + 16, x:x + 20] = 800.0
        rgb[y:y + 16, x:x + 20] = color
        gt[y:y + 16, x:x + 20] = label
    return rgb, depth, gt


class FakeProposals:
    name, is_standin = "fake proposals", True

    def generate(self, colorized_depth, depth_mm=None):
        gt = _scene()[2]
        masks = [gt == 1, gt == 2, gt > 0, gt == 0]  # two objects, their union, the background
        return [{"segmentation": m, "area": int(m.sum()), "bbox": [0, 0, 1, 1], "predicted_iou": 1.0,
                 "stability_score": 1.0, "point_coords": [[0, 0]]} for m in masks]


class FakeDescriptor:
    """Two heads; keys say 'object' (1, 0) or 'background' (0, 1) from the RGB saturation."""
    name, is_standin, patch_size = "fake descriptor", True, K

    def describe(self, rgb):
        h, w = -(-rgb.shape[0] // K), -(-rgb.shape[1] // K)
        sat = np.zeros((h * K, w * K))
        sat[:rgb.shape[0], :rgb.shape[1]] = rgb.max(axis=2) - rgb.min(axis=2)
        obj = sat.reshape(h, K, w, K).mean(axis=(1, 3)).reshape(-1) > 20
        attention = np.stack([obj + 0.01, np.ones(h * w)])
        attention /= attention.sum(axis=1, keepdims=True)
        keys = np.stack([np.stack([obj, ~obj], 1).astype(float)] * 2)
        return PatchFeatures(attention, keys, (h, w), K, (h * K, w * K))


class FakeSegmenter:
    """Returns each proposal grown by one pixel, so stage 3's effect is visible."""
    name, is_standin = "fake segmenter", True

    def set_image(self, rgb):
        self.calls = getattr(self, "calls", 0) + 1

    def segment(self, points=None, boxes=None, proposals=None):
        from scipy.ndimage import binary_dilation

        self.last = {"points": points, "boxes": boxes}
        return np.stack([binary_dilation(p) for p in proposals])


def _pipeline(**overrides):
    backends = Backends(FakeProposals(), FakeDescriptor(), FakeSegmenter())
    return ZISVFM(PipelineConfig(backend="standin", **overrides), backends=backends, verbose=False)


def test_three_stages_end_to_end():
    rgb, depth, gt = _scene()
    pipe = _pipeline()
    r = pipe.segment(rgb, depth)
    assert r.raw_proposals.shape == (4, H, W)
    assert len(r.independent_proposals) == 3          # the union of the two boxes is removed
    assert r.keep.tolist() == [True, True, False]     # the background plane is removed
    assert r.scores[2] > 0.47 > max(r.scores[:2])
    assert r.similarity_map.shape == (4, 5)
    assert len(r.point_prompts) == 2 and all(p.shape == (3, 2) for p in r.point_prompts)
    for pts, m in zip(r.point_prompts, r.kept_proposals):
        assert m[pts[:, 1], pts[:, 0]].all()
    assert pipe.backends.segmenter.calls == 1         # one image embedding per frame
    assert set(np.unique(r.labels)) == {0, 1, 2}
    for i, m in enumerate(r.final_masks):
        assert m[r.labels == i + 1].all()              # each label lies inside its final mask
    assert r.is_standin and "STAND-IN" in r.backend
    assert set(r.timings) >= {"stage1_proposals", "algorithm1", "stage2_descriptor", "stage3_prompts", "total"}


def test_variants_switches():
    rgb, depth, _ = _scene()
    minus = _pipeline(point_prompts=False).segment(rgb, depth)
    np.testing.assert_array_equal(minus.final_masks, minus.kept_proposals)
    assert minus.point_prompts == []
    boxes = _pipeline(prompt_type="box")
    r = boxes.segment(rgb, depth)
    assert r.box_prompts.shape == (2, 4) and boxes.backends.segmenter.last["points"] is None
    unweighted = _pipeline(entropy_weighting=False).segment(rgb, depth)
    assert (unweighted.weights == 1).all()
    tight = _pipeline(tau=-1.0).segment(rgb, depth)
    assert len(tight.kept_proposals) == 0 and (tight.labels == 0).all()


def test_config_validation_and_released_preset():
    with pytest.raises(ValueError, match="backend"):
        PipelineConfig(backend="gpu")
    with pytest.raises(ValueError, match="prompt_type"):
        PipelineConfig(prompt_type="scribble")
    with pytest.raises(ValueError, match="iou_threshold"):
        PipelineConfig(iou_threshold=1.5)
    released = PipelineConfig.released()
    assert (released.colormap, released.inverse_depth, released.patch_assignment) == ("inferno", True, "majority")
    assert released.hash() != PipelineConfig().hash()
    assert PipelineConfig(device="cuda").hash() == PipelineConfig().hash()


def test_bad_frame_inputs():
    rgb, depth, _ = _scene()
    pipe = _pipeline()
    with pytest.raises(ValueError, match="depth"):
        pipe.segment(rgb, depth[:-1])
    with pytest.raises(ValueError, match="rgb"):
        pipe.segment(rgb.astype(float), depth)


def test_auto_backend_picks_standin_without_checkpoints(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("ZISVFM_CHECKPOINTS", str(tmp_path))
    monkeypatch.setenv("TORCH_HOME", str(tmp_path / "torch"))
    model = ZISVFM(PipelineConfig(backend="auto"), verbose=True)
    out = capsys.readouterr().out
    assert model.is_standin
    assert "backend='auto' chose 'standin'" in out and "not present" in out and "STAND-IN" in out
