"""Contract checks every implementation of the three model roles must pass.

Shared by the stand-in tests (``test_standins.py``), the tiny-real-model tests and the
pipeline tests: each ``check_*`` function runs the role on the given input, asserts the
interface of ``zisvfm_lite.models.interfaces`` (types, shapes, dtypes, value ranges, SAM's
record keys) and returns the output for further, implementation-specific assertions.
"""
import inspect

import numpy as np

from zisvfm_lite.models.interfaces import PatchDescriptor, PatchFeatures, PromptedSegmenter, ProposalGenerator

AMG_KEYS = ("segmentation", "area", "bbox", "predicted_iou", "stability_score", "point_coords", "crop_box")


def _check_identity(model, protocol):
    assert isinstance(model, protocol), f"{type(model).__name__} does not implement {protocol.__name__}"
    assert isinstance(model.name, str) and model.name
    assert isinstance(model.is_standin, bool)
    if model.is_standin:
        assert "stand-in" in model.name.lower()


def check_proposal_generator(gen, colorized_depth: np.ndarray, depth_mm: np.ndarray | None = None) -> list[dict]:
    """Stage 1: SAM ``SamAutomaticMaskGenerator.generate`` records."""
    _check_identity(gen, ProposalGenerator)
    if getattr(gen, "accepts_intrinsics", False):
        # The pipeline passes the camera only to generators that say they use it.
        assert "intrinsics" in inspect.signature(gen.generate).parameters
    h, w = colorized_depth.shape[:2]
    records = gen.generate(colorized_depth, depth_mm=depth_mm)
    assert isinstance(records, list)
    for r in records:
        missing = [k for k in AMG_KEYS if k not in r]
        assert not missing, f"record lacks {missing}"
        m = np.asarray(r["segmentation"])
        assert m.shape == (h, w) and m.dtype == bool
        assert m.any(), "empty proposal"
        assert int(r["area"]) == int(m.sum())
        ys, xs = np.nonzero(m)
        x, y, bw, bh = r["bbox"]
        assert (x, y) == (xs.min(), ys.min())
        # SAM's boxes: w = x_max - x_min (batched_mask_to_box); allow the +1 convention too.
        assert bw in (xs.max() - xs.min(), xs.max() - xs.min() + 1)
        assert bh in (ys.max() - ys.min(), ys.max() - ys.min() + 1)
        assert np.isfinite(float(r["predicted_iou"]))
        assert 0.0 <= float(r["stability_score"]) <= 1.0
        pts = np.asarray(r["point_coords"], dtype=float)
        assert pts.ndim == 2 and pts.shape[1] == 2
        assert (pts[:, 0] >= 0).all() and (pts[:, 0] <= w).all() and (pts[:, 1] >= 0).all() and (pts[:, 1] <= h).all()
        assert len(r["crop_box"]) == 4
    return records


def check_patch_descriptor(desc, rgb: np.ndarray) -> PatchFeatures:
    """Stage 2: attention (N_h, N_p) rows summing to one, keys (N_h, N_p, d), padded grid."""
    _check_identity(desc, PatchDescriptor)
    h, w = rgb.shape[:2]
    k = desc.patch_size
    f = desc.describe(rgb)
    assert isinstance(f, PatchFeatures)
    gh, gw = -(-h // k), -(-w // k)
    assert tuple(f.grid_shape) == (gh, gw)
    assert f.patch_size == k
    assert tuple(f.padded_shape) == (gh * k, gw * k)
    n_h, n_p = f.attention.shape
    assert n_p == gh * gw and n_h >= 1
    assert f.keys.ndim == 3 and f.keys.shape[:2] == (n_h, n_p) and f.keys.shape[2] >= 1
    assert np.isfinite(f.attention).all() and np.isfinite(f.keys).all()
    assert (f.attention >= 0).all()
    np.testing.assert_allclose(f.attention.sum(axis=1), 1.0, atol=1e-5)
    if f.head_names is not None:
        assert len(f.head_names) == n_h
    if f.attention_mass is not None:
        assert np.shape(f.attention_mass) == (n_h,)
    return f


def check_prompted_segmenter(seg, rgb: np.ndarray, points=None, boxes=None, proposals=None) -> np.ndarray:
    """Stage 3: one (H, W) bool mask per prompt, in prompt order."""
    _check_identity(seg, PromptedSegmenter)
    h, w = rgb.shape[:2]
    seg.set_image(rgb)
    masks = seg.segment(points=points, boxes=boxes, proposals=proposals)
    n = len(points) if points is not None else len(boxes)
    assert isinstance(masks, np.ndarray)
    assert masks.shape == (n, h, w) and masks.dtype == bool
    return masks
