"""The foundation backends, built on tiny random models, pass the same role contract as the
stand-ins (tests/support/backend_contract.py; the stand-ins run it in test_standins.py)."""
import numpy as np
import pytest

pytest.importorskip("segment_anything")
pytest.importorskip("timm")

from tests.support.backend_contract import check_patch_descriptor, check_prompted_segmenter, check_proposal_generator  # noqa: E402
from tests.support.tiny_models import blob_image, tiny_dinov2, tiny_sam  # noqa: E402

from zisvfm_lite import box_prompt, colorize_depth, sample_point_prompts  # noqa: E402
from zisvfm_lite.models import build_foundation_backends  # noqa: E402


@pytest.fixture(scope="module")
def backends():
    return build_foundation_backends(sam=tiny_sam(seed=0), vit=tiny_dinov2(reg_tokens=4), device="cpu",
                                     amg_settings={"points_per_side": 4, "pred_iou_thresh": 0.0,
                                                   "stability_score_thresh": 0.0})


@pytest.fixture(scope="module")
def frame():
    rgb = blob_image(96, 128, seed=0)
    depth = 600.0 + rgb.mean(axis=2)           # any positive depth; only the interface matters here
    return rgb, depth


def test_proposal_generator_contract(backends, frame):
    rgb, depth = frame
    records = check_proposal_generator(backends.proposals, colorize_depth(depth), depth)
    assert len(records) > 0


def test_patch_descriptor_contract(backends, frame):
    features = check_patch_descriptor(backends.descriptor, frame[0])
    assert features.attention.shape[0] == 4 and not backends.descriptor.is_standin


@pytest.mark.parametrize("prompt", ["points", "boxes"])
def test_prompted_segmenter_contract(backends, frame, prompt):
    rgb = frame[0]
    proposals = np.zeros((2, 96, 128), bool)
    proposals[0, 10:40, 10:50] = True
    proposals[1, 50:90, 60:120] = True
    if prompt == "points":
        masks = check_prompted_segmenter(backends.segmenter, rgb, proposals=proposals,
                                         points=[sample_point_prompts(m) for m in proposals])
    else:
        masks = check_prompted_segmenter(backends.segmenter, rgb, proposals=proposals,
                                         boxes=np.stack([box_prompt(m) for m in proposals]))
    assert masks.shape == proposals.shape


def test_intrinsics_do_not_reach_sam(backends, frame):
    """SAM sees only the colorized depth: the pipeline passes the camera to generators that
    declare ``accepts_intrinsics`` (the stand-in), and SAM's wrapper gets the same call as
    without them."""
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM

    assert not getattr(backends.proposals, "accepts_intrinsics", False)
    model = ZISVFM(PipelineConfig(backend="foundation"), backends=backends, verbose=False)
    depth = frame[1]
    _, with_camera, _ = model.propose(depth, intrinsics=(100.0, 100.0, 64.0, 48.0))
    _, without, _ = model.propose(depth)
    assert len(with_camera) == len(without)
    assert all(np.array_equal(a["segmentation"], b["segmentation"]) for a, b in zip(with_camera, without))
