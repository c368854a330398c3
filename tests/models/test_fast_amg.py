"""The kit's stage-1 generator returns exactly segment-anything's records (tiny random SAMs, CPU)."""
from __future__ import annotations

import numpy as np
import pytest
import torch

pytest.importorskip("segment_anything")

from segment_anything import SamAutomaticMaskGenerator  # noqa: E402
from segment_anything.utils.amg import build_point_grid  # noqa: E402
from tests.support.tiny_models import blob_image, tiny_dinov2, tiny_sam, tiny_sam_official  # noqa: E402

from zisvfm_lite.models.fast_amg import (FastAutomaticMaskGenerator, _pack_on_device,  # noqa: E402
                                         masks_and_boxes, stability_scores, unpack_mask, upsample_logits,
                                         upsampled_rows)
from zisvfm_lite.models.sam import AMG_IMPLS, PAPER_AMG_SETTINGS, SamProposalGenerator  # noqa: E402

PERMISSIVE = {"pred_iou_thresh": 0.0, "stability_score_thresh": 0.0}


@pytest.fixture(scope="module")
def sam():
    return tiny_sam()


@pytest.fixture(scope="module")
def sam_full_decoder():
    """Official module tree: 16-wide one-block encoder, SAM's real 256-wide decoder."""
    return tiny_sam_official()


def sharpened(model):
    """``model`` with its decoder's outputs rescaled (per mask, per batch: the same for both
    generators) so that thresholds like the paper's (predicted IoU 0.88, stability 0.95) keep
    some masks and drop others; random decoders give logits near 0 and IoUs near 0."""
    model.mask_decoder.register_forward_hook(
        lambda module, args, out: (out[0] * (60 / out[0].std(dim=(-2, -1), keepdim=True)),
                                   out[1] - out[1].median() + 0.88))
    return model


def localised(model, window=slice(64, 142)):
    """``model`` with logits outside a fixed window of the 256 x 256 low-resolution frame set to
    -60, so each mask is a (noisy) blob inside every crop, clear of the crop's edges."""
    def hook(module, args, out):
        inside = torch.zeros(out[0].shape[-2:], dtype=torch.bool)
        inside[window, window] = True
        return torch.where(inside, out[0] * (60 / out[0].std(dim=(-2, -1), keepdim=True)), -60.0), out[1]

    model.mask_decoder.register_forward_hook(hook)
    return model


@pytest.fixture(scope="module")
def crop_sam():
    return localised(tiny_sam(seed=4))


@pytest.fixture(scope="module")
def crop_image():
    return blob_image(120, 160, seed=1)


@pytest.fixture(scope="module")
def sharp_full_decoder():
    return sharpened(tiny_sam_official(seed=0))


@pytest.fixture(scope="module")
def image():
    return blob_image(96, 128)


def both(sam, image, **settings):
    """(official records, kit records) for the same model, image and settings."""
    settings = {**PAPER_AMG_SETTINGS, **settings}
    with torch.no_grad():
        official = SamAutomaticMaskGenerator(sam, **settings).generate(image)
    return official, FastAutomaticMaskGenerator(sam, **settings).generate(image)


def assert_same_records(official, kit):
    assert len(kit) == len(official)
    for i, (ref, rec) in enumerate(zip(official, kit)):
        assert list(rec) == list(ref), i
        for key, value in ref.items():
            if key == "segmentation" and isinstance(value, np.ndarray):
                assert rec[key].dtype == bool and rec[key].shape == value.shape
                assert np.array_equal(rec[key], value), (i, key)
            else:  # exact equality, same Python types (float32 values as floats, ints as ints)
                assert rec[key] == value and type(rec[key]) is type(value), (i, key, rec[key], value)
                if key in ("bbox", "crop_box"):
                    assert all(type(a) is type(b) for a, b in zip(rec[key], value)), (i, key)


# ----------------------------------------------------------------------------- helpers

def test_pack_unpack_round_trip_and_device_packer_matches_numpy():
    rng = np.random.default_rng(0)
    masks = torch.from_numpy(rng.random((5, 7, 9)) > 0.5)  # 9 columns: rows padded to 2 bytes
    packed = _pack_on_device(masks)
    assert packed.dtype == torch.uint8 and packed.shape == (5, 7, 2)
    assert torch.equal(packed, torch.from_numpy(np.packbits(masks.numpy(), axis=-1)))
    for i in range(5):
        assert np.array_equal(unpack_mask(packed[i], (7, 9)), masks[i].numpy())


@pytest.mark.parametrize("shape", [(480, 640), (37, 53), (1, 9)])
def test_stability_masks_and_boxes_are_the_official_helpers(shape):
    """Same float32 stability scores, the same int64 boxes (empty, one-pixel, full and edge
    masks included), the masks packed bit for bit; on the CPU (numpy) and the torch path."""
    from segment_anything.utils.amg import batched_mask_to_box, calculate_stability_score

    rng = np.random.default_rng(shape[0])
    logits = torch.from_numpy((rng.normal(0, 3, (7, *shape)) + rng.normal(0, 3, (7, 1, 1))).astype(np.float32))
    logits[0] = -5.0  # empty: box [0, 0, 0, 0], stability 0 / 0
    logits[1] = -5.0
    logits[1, shape[0] // 2, shape[1] - 1] = 0.5  # one pixel at the right edge
    logits[2] = 7.0  # full
    logits[3] = torch.where(logits[3] > 0, 1.0, 0.0)  # exactly at the thresholds 0 and 1: strict '>'
    official_stability = calculate_stability_score(logits, 0.0, 1.0)
    official_boxes = batched_mask_to_box(logits > 0.0)
    for path in ("cpu", "torch"):
        if path == "cpu":
            stability = stability_scores(logits, 0.0, 1.0)
            packed, boxes = masks_and_boxes(logits, 0.0)
        else:  # what runs on a GPU, here on the CPU
            stability = stability_scores(logits.double(), 0.0, 1.0)
            packed, boxes = masks_and_boxes(logits.double(), 0.0)
        nan = official_stability.isnan()  # 0 / 0 for masks without a pixel above -1
        assert bool(nan[0]) and stability.dtype == torch.float32 and torch.equal(stability.isnan(), nan), path
        assert torch.equal(stability[~nan], official_stability[~nan]), path
        assert boxes.dtype == official_boxes.dtype and torch.equal(boxes, official_boxes), path
        assert torch.equal(packed, torch.from_numpy(np.packbits((logits > 0.0).numpy(), axis=-1))), path
    tie = torch.full((1, 2, 3), 0.1)  # float32(0.1) > 0.1 is False in torch: the scalar is cast to float32
    assert stability_scores(tie, 0.0, 0.1).item() == calculate_stability_score(tie, 0.0, 0.1).item() == 0.0


def test_upsampled_rows_hand_values():
    # 640x480 frame: input 768 x 1024; output row 767 reads rows 191 and 192 -> 193 rows
    assert upsampled_rows(256, 1024, 768) == 193
    assert upsampled_rows(256, 1024, 1024) == 256
    assert upsampled_rows(256, 1024, 1) == 2
    assert upsampled_rows(256, 1000, 700) == 256  # no integer ratio: nothing skipped


@pytest.mark.parametrize("input_size, original_size", [((768, 1024), (480, 640)), ((1024, 768), (128, 96)),
                                                       ((1024, 1024), (50, 50)), ((8, 1024), (3, 400))])
@pytest.mark.parametrize("n", [1, 2, 3, 5, 12])
@pytest.mark.parametrize("threads", [1, 2])
def test_upsample_logits_is_postprocess_masks_bit_for_bit(sam, input_size, original_size, n, threads):
    """At one thread PyTorch's bilinear kernel rounds by layout: the test covers both counts."""
    low_res = torch.randn(4, 3, 256, 256, generator=torch.Generator().manual_seed(n)) * 4
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with torch.no_grad():
            official = sam.postprocess_masks(low_res, input_size, original_size).flatten(0, 1)
        pick = torch.tensor([7, 0, 11, 3, 5, 1, 2, 4, 6, 8, 9, 10][:n])
        ours = upsample_logits(low_res.flatten(0, 1)[pick], 1024, input_size, original_size)
    finally:
        torch.set_num_threads(before)
    assert ours.shape == (n, *original_size)
    assert torch.equal(ours, official[pick])


def test_bad_settings_raise_value_errors(sam):
    with pytest.raises(ValueError, match="points_per_side, point_grids"):
        FastAutomaticMaskGenerator(sam, points_per_side=None)
    with pytest.raises(ValueError, match="points_per_side, point_grids"):
        FastAutomaticMaskGenerator(sam, points_per_side=4, point_grids=[build_point_grid(2)])
    with pytest.raises(ValueError, match="output_mode: expected 'binary_mask'"):
        FastAutomaticMaskGenerator(sam, output_mode="coco_rle")  # the RLE modes serve no stage of the kit
    with pytest.raises(ValueError, match="mask_batch"):
        FastAutomaticMaskGenerator(sam, mask_batch=0)
    with pytest.raises(TypeError, match="points_per_batch"):
        FastAutomaticMaskGenerator(sam, points_per_batch=2.5)
    with pytest.raises(ValueError, match="image"):
        FastAutomaticMaskGenerator(sam, points_per_side=2).generate(np.zeros((8, 8, 3), np.float32))


# ----------------------------------------------------------------------------- exactness

def test_paper_settings_on_the_official_module_tree(sharp_full_decoder, image):
    official, kit = both(sharp_full_decoder, image, points_per_side=2)
    with torch.no_grad():  # every candidate: the paper's thresholds must keep some and drop others
        loose = SamAutomaticMaskGenerator(sharp_full_decoder, **{**PAPER_AMG_SETTINGS, **PERMISSIVE,
                                                                 "points_per_side": 2, "box_nms_thresh": 1.0}
                                          ).generate(image)
    assert len(official) >= 1
    assert all(r["predicted_iou"] > 0.88 and r["stability_score"] >= 0.95 for r in official)
    assert min(r["predicted_iou"] for r in loose) <= 0.88 and min(r["stability_score"] for r in loose) < 0.95
    assert_same_records(official, kit)


@pytest.mark.parametrize("threads", [1, 2])
def test_permissive_thresholds_on_a_full_size_decoder(sam_full_decoder, image, threads):
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        official, kit = both(sam_full_decoder, image, points_per_side=2, points_per_batch=3, box_nms_thresh=1.0,
                             **PERMISSIVE)
    finally:
        torch.set_num_threads(before)
    assert len(official) == 2 * 2 * 3  # many masks survive: the post-processing path is exercised
    assert_same_records(official, kit)


@pytest.mark.parametrize("shape", [(96, 128), (128, 96)])  # landscape and portrait
def test_permissive_thresholds_many_masks(sam, shape):
    official, kit = both(sam, blob_image(*shape), points_per_side=4, points_per_batch=7, box_nms_thresh=1.0,
                         **PERMISSIVE)
    assert len(official) == 4 * 4 * 3  # every candidate survives, in NMS score order
    assert_same_records(official, kit)


@pytest.mark.parametrize("points_per_batch", [16, 1])
def test_intermediate_thresholds_keep_some(image, points_per_batch):
    model = sharpened(tiny_sam(seed=2))
    settings = dict(points_per_side=4, points_per_batch=points_per_batch, box_nms_thresh=1.0,
                    stability_score_thresh=0.9)
    official, kit = both(model, image, **settings)
    with torch.no_grad():
        loose = SamAutomaticMaskGenerator(model, **{**PAPER_AMG_SETTINGS, **settings, **PERMISSIVE}).generate(image)
    assert 0 < len(official) < len(loose)  # the thresholds drop some masks and keep others
    # a batch left empty makes the official boxes float32 (bbox [0.0, ...]); the kit must follow
    assert isinstance(official[0]["bbox"][0], float) == (points_per_batch == 1)
    assert_same_records(official, kit)


def test_crop_layers(crop_sam, crop_image):
    official, kit = both(crop_sam, crop_image, points_per_side=4, crop_n_layers=1, crop_overlap_ratio=0.25,
                         crop_n_points_downscale_factor=2, box_nms_thresh=0.95, **PERMISSIVE)
    assert len({tuple(r["crop_box"]) for r in official}) >= 2  # masks from the full frame and from crops
    assert_same_records(official, kit)


def test_min_mask_region_area_with_crops(crop_sam, crop_image):
    settings = dict(points_per_side=3, crop_n_layers=1, crop_overlap_ratio=0.25, box_nms_thresh=0.95,
                    min_mask_region_area=20, **PERMISSIVE)
    official, kit = both(crop_sam, crop_image, **settings)
    with torch.no_grad():
        plain = SamAutomaticMaskGenerator(crop_sam, **{**PAPER_AMG_SETTINGS, **settings,
                                                       "min_mask_region_area": 0}).generate(crop_image)
    plain_masks = {r["segmentation"].tobytes() for r in plain}
    assert any(r["segmentation"].tobytes() not in plain_masks for r in official)  # some masks were cleaned
    assert_same_records(official, kit)


def test_ties_in_nms_are_broken_as_the_official_code_breaks_them(crop_image):
    """Constant predicted IoU and every grid point twice: every NMS score ties."""
    model = localised(tiny_sam(seed=3))
    head = model.mask_decoder.iou_prediction_head.layers[-1]
    with torch.no_grad():
        head.weight.zero_()
        head.bias.fill_(0.9)
    grid = build_point_grid(3)
    grids = [np.repeat(grid, 2, axis=0), np.repeat(build_point_grid(2), 2, axis=0)]
    official, kit = both(model, crop_image, points_per_side=None, point_grids=grids, points_per_batch=5,
                         box_nms_thresh=0.95, crop_n_layers=1, crop_overlap_ratio=0.25, stability_score_thresh=0.0)
    assert len(official) >= 3 and len({r["predicted_iou"] for r in official}) == 1
    assert_same_records(official, kit)


def test_mask_batch_does_not_change_the_records(sam, image):
    settings = {**PAPER_AMG_SETTINGS, "points_per_side": 3, "box_nms_thresh": 1.0, **PERMISSIVE}
    one = FastAutomaticMaskGenerator(sam, mask_batch=1, **settings)
    records = one.generate(image)
    assert set(one.last_timings) >= {"encoder", "decoder", "upsample", "filters", "nms", "records"}
    assert_same_records(records, FastAutomaticMaskGenerator(sam, mask_batch=64, **settings).generate(image))


# ----------------------------------------------------------------------------- the kit's stage 1

def test_proposal_generator_uses_the_fast_generator_by_default(sam, image):
    fast = SamProposalGenerator(sam, points_per_side=2, box_nms_thresh=1.0, **PERMISSIVE)
    official = SamProposalGenerator(sam, amg_impl="official", points_per_side=2, box_nms_thresh=1.0, **PERMISSIVE)
    assert isinstance(fast.generator, FastAutomaticMaskGenerator) and fast.amg_impl == "fast"
    assert type(official.generator) is SamAutomaticMaskGenerator
    assert_same_records(official.generate(image), fast.generate(image))
    with pytest.raises(ValueError, match="amg_impl"):
        SamProposalGenerator(sam, amg_impl="faster")


def test_pipeline_config_amg_impl_reaches_the_backend(sam):
    from zisvfm_lite.models import build_foundation_backends
    from zisvfm_lite import pipeline
    from zisvfm_lite.pipeline import PipelineConfig

    assert AMG_IMPLS == ("fast", "official") and PipelineConfig().amg_impl == "fast"
    with pytest.raises(ValueError, match="amg_impl"):
        PipelineConfig(amg_impl="turbo")
    official = PipelineConfig(amg_impl="official")
    assert official.hash() == PipelineConfig().hash()  # same records: same results, same runs
    assert PipelineConfig(**official.to_dict()) == official
    config = PipelineConfig(backend="foundation", amg_impl="official", device="cpu")
    backends = pipeline.resolve_backends(config, sam=sam, vit=tiny_dinov2(), verbose=False)
    assert type(backends.proposals.generator) is SamAutomaticMaskGenerator
    assert any("official" in note for note in backends.notes)
    default = build_foundation_backends(sam=sam, vit=tiny_dinov2(), device="cpu")
    assert isinstance(default.proposals.generator, FastAutomaticMaskGenerator)
