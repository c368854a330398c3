"""SAM backends (stage 1 AMG, stage 3 predictor) on tiny random SAMs, no weights."""
from __future__ import annotations

import inspect

import numpy as np
import pytest
import torch

pytest.importorskip("segment_anything")

from segment_anything import SamAutomaticMaskGenerator, SamPredictor  # noqa: E402
from tests.support.tiny_models import blob_image, tiny_sam, tiny_sam_official  # noqa: E402

from zisvfm_lite.models.interfaces import PromptedSegmenter, ProposalGenerator  # noqa: E402
from zisvfm_lite.models.sam import (PAPER_AMG_SETTINGS, SamPromptedSegmenter, SamProposalGenerator,  # noqa: E402
                                    pad_point_sets, sam_type_of)

PAPER_CHANGES = {"box_nms_thresh": 0.5, "crop_overlap_ratio": 0.0, "min_mask_region_area": 0,
                 "points_per_batch": 64, "stability_score_thresh": 0.95}  # Sec. IV-A of the paper


@pytest.fixture(scope="module")
def sam():
    return tiny_sam()


@pytest.fixture(scope="module")
def image():
    return blob_image(96, 128)


def test_paper_settings_are_the_papers_five_changes_over_sams_defaults():
    defaults = {name: p.default for name, p in
                inspect.signature(SamAutomaticMaskGenerator.__init__).parameters.items()
                if name not in ("self", "model")}
    assert set(PAPER_AMG_SETTINGS) == set(defaults)
    for name, value in PAPER_AMG_SETTINGS.items():
        assert value == PAPER_CHANGES.get(name, defaults[name]), name


def test_generator_builds_amg_with_paper_settings_and_overrides(sam):
    gen = SamProposalGenerator(sam, points_per_side=4, box_nms_thresh=0.3)
    amg = gen.generator
    assert isinstance(gen, ProposalGenerator) and not gen.is_standin
    assert amg.box_nms_thresh == 0.3 and gen.settings["box_nms_thresh"] == 0.3
    assert amg.crop_overlap_ratio == 0.0 and amg.min_mask_region_area == 0
    assert amg.points_per_batch == 64 and amg.stability_score_thresh == 0.95
    assert amg.point_grids[0].shape == (16, 2)
    assert gen.changed_settings() == {"points_per_side": 4, "box_nms_thresh": 0.3}
    paper = SamProposalGenerator(sam).generator
    assert paper.box_nms_thresh == 0.5 and paper.point_grids[0].shape == (32 * 32, 2)
    with pytest.raises(ValueError, match="box_nms"):
        SamProposalGenerator(sam, box_nms=0.5)
    with pytest.raises(ValueError, match="output_mode"):
        SamProposalGenerator(sam, output_mode="coco_rle")


def test_generate_returns_the_official_generators_records(sam, image):
    settings = dict(points_per_side=3, pred_iou_thresh=-10.0, stability_score_thresh=0.0, box_nms_thresh=1.0)
    records = SamProposalGenerator(sam, **settings).generate(image, depth_mm=np.ones(image.shape[:2]))
    with torch.no_grad():
        oracle = SamAutomaticMaskGenerator(sam, **{**PAPER_AMG_SETTINGS, **settings}).generate(image)
    assert len(records) == len(oracle) >= 2
    for rec, ref in zip(records, oracle):
        assert {"segmentation", "area", "bbox", "predicted_iou", "stability_score", "point_coords"} <= set(rec)
        seg = rec["segmentation"]
        assert seg.dtype == bool and seg.shape == image.shape[:2]
        assert rec["area"] == int(seg.sum()) and len(rec["bbox"]) == 4 and len(rec["point_coords"][0]) == 2
        np.testing.assert_array_equal(seg, ref["segmentation"])
        assert rec["bbox"] == ref["bbox"]
        assert rec["predicted_iou"] == pytest.approx(ref["predicted_iou"], abs=1e-5)


def test_generate_rejects_a_float_image(sam):
    with pytest.raises(ValueError, match="colorized_depth"):
        SamProposalGenerator(sam, points_per_side=2).generate(np.zeros((8, 8, 3), np.float32))


def test_pad_point_sets_repeats_each_sets_own_points():
    padded = pad_point_sets([np.array([[1, 2], [3, 4]]), np.array([[5, 6], [7, 8], [9, 10]]), np.array([[0, 0]])])
    np.testing.assert_array_equal(padded[0], [[1, 2], [3, 4], [1, 2]])
    np.testing.assert_array_equal(padded[1], [[5, 6], [7, 8], [9, 10]])
    np.testing.assert_array_equal(padded[2], [[0, 0]] * 3)
    assert pad_point_sets([np.array([[1, 2]])], n_points=2).shape == (1, 2, 2)


POINT_SETS = [np.array([[20, 20], [30, 25], [40, 30]]), np.array([[80, 60], [90, 70]]),
              np.array([[100, 10], [100, 10]]),  # one distinct point: the ambiguous case
              np.array([[10, 80], [50, 85], [30, 70]]), np.array([[64, 48]])]


def _oracle(sam, image, point_sets, multimask):
    """One ``SamPredictor.predict`` call per object (numpy API, its own coordinate transform)."""
    predictor = SamPredictor(sam)
    predictor.set_image(image)
    longest = max(len(p) for p in point_sets)
    masks = []
    for p in point_sets:
        single = len(np.unique(p, axis=0)) == 1
        if multimask == "auto":
            use_mm = single
            longest_multi = max(len(q) for q in point_sets if len(np.unique(q, axis=0)) > 1)
            coords = p[:1] if single else np.resize(p, (longest_multi, 2))
        else:
            use_mm, coords = multimask, np.resize(p, (longest, 2))
        out, iou, _ = predictor.predict(point_coords=coords.astype(float), point_labels=np.ones(len(coords)),
                                        multimask_output=use_mm)
        masks.append(out[int(np.argmax(iou))])
    return np.stack(masks)


@pytest.mark.parametrize("multimask", ["auto", False, True])
def test_batched_prompts_equal_one_call_per_object(sam, image, multimask):
    segmenter = SamPromptedSegmenter(sam, batch_size=2, multimask_output=multimask)
    assert isinstance(segmenter, PromptedSegmenter) and not segmenter.is_standin
    segmenter.set_image(image)
    masks = segmenter.segment(points=POINT_SETS)
    oracle = _oracle(sam, image, POINT_SETS, multimask)
    assert masks.dtype == bool and masks.shape == (len(POINT_SETS), *image.shape[:2])
    assert (masks != oracle).mean() < 1e-4  # batched float math may flip a pixel at logit ~0
    assert len({m.tobytes() for m in masks}) >= 3 and 0 < masks.mean() < 1  # not a trivial output
    assert segmenter.last_scores.shape == (len(POINT_SETS),)


def test_box_prompts_equal_one_call_per_box(sam, image):
    boxes = np.array([[10, 10, 60, 50], [60, 40, 120, 90], [0, 0, 127, 95]], float)
    segmenter = SamPromptedSegmenter(sam, batch_size=2)
    segmenter.set_image(image)
    masks = segmenter.segment(boxes=boxes)
    predictor = SamPredictor(sam)
    predictor.set_image(image)
    oracle = np.stack([predictor.predict(box=b, multimask_output=False)[0][0] for b in boxes])
    assert masks.shape == (3, *image.shape[:2]) and (masks != oracle).mean() < 1e-4
    assert len({m.tobytes() for m in masks}) == 3


def test_one_image_embedding_per_frame(sam, image):
    calls = []
    handle = sam.image_encoder.register_forward_hook(lambda *args: calls.append(1))
    try:
        segmenter = SamPromptedSegmenter(sam)
        segmenter.set_image(image)
        segmenter.segment(points=POINT_SETS)
        segmenter.segment(boxes=np.array([[0, 0, 50, 50]]))
    finally:
        handle.remove()
    assert len(calls) == 1


def test_segment_input_errors(sam, image):
    segmenter = SamPromptedSegmenter(sam)
    with pytest.raises(RuntimeError, match="set_image"):
        segmenter.segment(points=POINT_SETS)
    segmenter.set_image(image)
    with pytest.raises(ValueError, match=r"points\[1\]"):
        segmenter.segment(points=[np.array([[1, 1]]), np.array([[200, 10]])])  # x beyond width 128
    with pytest.raises(ValueError, match=r"points\[0\]"):
        segmenter.segment(points=[np.zeros((0, 2))])
    with pytest.raises(ValueError, match="boxes"):
        segmenter.segment(boxes=np.array([[10, 10, 5, 20]]))
    with pytest.raises(ValueError, match="neither"):
        segmenter.segment()
    assert segmenter.segment(points=[]).shape == (0, *image.shape[:2])
    with pytest.raises(ValueError, match="multimask_output"):
        SamPromptedSegmenter(sam, multimask_output="best")
    with pytest.raises(ValueError, match="sam"):
        SamPromptedSegmenter(object())


def test_official_module_tree_runs_through_both_wrappers(image):
    sam = tiny_sam_official()
    assert sam_type_of(sam) == "custom-16"
    segmenter = SamPromptedSegmenter(sam)
    segmenter.set_image(image)
    points = [np.array([[20, 20], [40, 30]])]
    predictor = SamPredictor(sam)
    predictor.set_image(image)
    oracle = predictor.predict(point_coords=points[0].astype(float), point_labels=np.ones(2),
                               multimask_output=False)[0]
    assert (segmenter.segment(points=points) != oracle).mean() < 1e-4
    records = SamProposalGenerator(sam, points_per_side=1, pred_iou_thresh=-10.0,
                                   stability_score_thresh=0.0).generate(image)
    assert len(records) == 1 and records[0]["segmentation"].shape == image.shape[:2]
