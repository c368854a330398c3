"""The paper's methods as the reproduction runs them, and what one frame of each produces.

The methods (Sec. IV-C): ``zisvfm`` (stages 1-3), ``zisvfm-`` (stage 3 off: no point prompts),
``sam-rgb`` and ``sam-depth`` (the stage-1 generator alone on the RGB or the colorized depth
image, scored with the Sec. IV-C-1 comparison rules). :mod:`.runner` runs them over a dataset.
"""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..algorithms.label_maps import masks_to_labels
from ..constants import BASELINE_MAX_FRACTION, BASELINE_MIN_AREA
from ..config import PipelineConfig
from ..pipeline import ZISVFM, records_to_masks
from ..validation import check_image_size

METHODS = ("zisvfm", "zisvfm-", "sam-rgb", "sam-depth")
#: Methods whose records carry stage 2's per-mask scores and the independent proposals.
STAGE2_METHODS = ("zisvfm", "zisvfm-")


def method_config(method: str, config: PipelineConfig | None = None) -> PipelineConfig:
    """The pipeline configuration a method runs with: ZISVFM- is ZISVFM without point prompts.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    config : PipelineConfig or None
        The base configuration (default: the paper's).

    Returns
    -------
    PipelineConfig
        ``config`` with ``point_prompts`` set by the method (the baselines' is unchanged).
    """
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    config = PipelineConfig() if config is None else config
    if not isinstance(config, PipelineConfig):
        raise ValueError(f"config: expected a PipelineConfig, got {type(config).__name__}")
    if method in STAGE2_METHODS:
        config = dataclasses.replace(config, point_prompts=(method == "zisvfm"))
    return config


def baseline_labels(masks) -> np.ndarray:
    """Sec. IV-C-1: an automatic-mask-generator output as a label map (masks < 500 px or > 80 % dropped).

    Parameters
    ----------
    masks : ndarray (M, H, W) bool
        The masks.

    Returns
    -------
    ndarray (H, W) int32
        The label map (Table I's rule, :data:`~zisvfm_lite.constants.BASELINE_MIN_AREA`).
    """
    return masks_to_labels(masks, min_area=BASELINE_MIN_AREA, max_fraction=BASELINE_MAX_FRACTION)


def predict_frame(model: ZISVFM, method: str, scene) -> tuple[np.ndarray, dict]:
    """Run ``method`` on one scene.

    Parameters
    ----------
    model : ZISVFM
        The pipeline (its configuration is the method's, :func:`method_config`).
    method : str
        One of :data:`METHODS`.
    scene : Scene
        The frame.

    Returns
    -------
    (ndarray, dict)
        The label map (H, W) int32 and the extras for the record (timings, counts; for
        ZISVFM / ZISVFM- also the independent proposals, their scores and keep flags).
    """
    check_image_size(scene.shape, f"rgb of frame {getattr(scene, 'name', '?')!r}")
    extras: dict = {"timings": {}}
    if method in STAGE2_METHODS:
        result = model.segment(scene.rgb, scene.depth, scene.intrinsics)
        extras["timings"].update(result.timings)
        extras["proposals"] = result.independent_proposals
        extras["scores"] = [float(s) for s in result.scores]
        extras["keep"] = [bool(k) for k in result.keep]
        extras["counts"] = result.counts()
        labels = result.labels
        if model.config.comparison_area_rule:  # Table I, "both methods": the baselines' 500 px / 80 % rule
            ids = np.unique(labels[labels > 0])
            labels = baseline_labels(labels[None] == ids[:, None, None])
        return labels, extras
    start = time.perf_counter()
    if method == "sam-rgb":
        # The baseline sees the RGB image only; no metric depth is passed.
        records = model.backends.proposals.generate(scene.rgb, depth_mm=None)
        masks = records_to_masks(records, scene.shape)
    else:
        _, records, masks = model.propose(scene.depth)
    extras["timings"]["stage1_proposals"] = time.perf_counter() - start
    labels = baseline_labels(masks)
    extras["counts"] = {"raw": int(len(masks)), "final": int(len(np.unique(labels)) - 1)}
    return labels, extras
