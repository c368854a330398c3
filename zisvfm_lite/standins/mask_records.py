"""The last steps of the stage-1 stand-in's mask generator, on its candidates.

A candidate is the tuple ``(mask, box_xyxy, quality, stability, detail)`` that
:class:`~.proposals.DepthProposalGenerator` builds per region and granularity (``detail``
is its :class:`~.proposals.PointDetail`, whose ``status`` and ``quality`` are updated here):

* :func:`penalise_internal_walls` - the score of a mask that spans two regions of the
  reference granularity (a union of two objects) is scaled down, as SAM's IoU head scores
  such a mask;
* :func:`nms_records` - SAM's box NMS (torchvision's ``batched_nms``) and SAM's record format;
* :func:`drop_small_regions` - SAM's ``min_mask_region_area`` post-processing.
"""
from __future__ import annotations

import numpy as np


def nms_records(candidates: list, box_nms_thresh: float, shape: tuple[int, int]) -> list[dict]:
    """SAM's AMG last step: box NMS over all masks of the crop, scored by predicted IoU,
    and the survivors as SAM records (``granularity`` added).

    Parameters
    ----------
    candidates : list of (mask, box_xyxy, quality, stability, detail)
        The masks that passed the per-mask filters.
    box_nms_thresh : float
        Box IoU above which the lower-scored mask is dropped.
    shape : (H, W)
        Image size (SAM's ``crop_box``).

    Returns
    -------
    list of dict
        SAM's record keys plus ``granularity``, in NMS order.
    """
    import torch
    from torchvision.ops import batched_nms

    if not candidates:
        return []
    h, w = shape
    boxes = torch.tensor([c[1] for c in candidates], dtype=torch.float32)
    scores = torch.tensor([c[2] for c in candidates], dtype=torch.float32)
    keep = batched_nms(boxes, scores, torch.zeros(len(candidates), dtype=torch.int64), box_nms_thresh).tolist()
    for c in candidates:
        c[4].status = "nms"
    records = []
    for i in keep:
        mask, box, quality, stability, d = candidates[i]
        d.status = "kept"
        x0, y0, x1, y1 = box
        records.append({
            "segmentation": mask,
            "area": int(mask.sum()),
            "bbox": [int(x0), int(y0), int(x1 - x0), int(y1 - y0)],     # XYWH as SAM: w = x1 - x0
            "predicted_iou": float(quality),
            "point_coords": [[float(d.point[0]), float(d.point[1])]],
            "stability_score": float(stability),
            "crop_box": [0, 0, w, h],
            "granularity": d.granularity,
        })
    return records


def penalise_internal_walls(candidate: tuple, reference: np.ndarray) -> tuple:
    """Scale a candidate's score by outer / (outer + inner) border pixel pairs, inner being
    the pairs inside the mask that straddle two regions of the ``reference`` level (0 =
    hole): SAM's IoU head scores a mask that spans two objects below either of them.

    Parameters
    ----------
    candidate : (mask, box_xyxy, quality, stability, detail)
        One candidate; its detail's ``quality`` is updated.
    reference : (H, W) int
        Region labels of the reference granularity (0 = hole).

    Returns
    -------
    tuple
        The candidate with the scaled quality (the same tuple when nothing is inside).
    """
    mask, box, quality, stability, d = candidate
    x0, y0, x1, y1 = box
    # One pixel of margin, so the border pairs at the box's edge are counted.
    ys, xs = slice(max(y0 - 1, 0), y1 + 2), slice(max(x0 - 1, 0), x1 + 2)
    m, ref = mask[ys, xs], reference[ys, xs]
    outer = int(np.count_nonzero(m[:, 1:] != m[:, :-1]) + np.count_nonzero(m[1:, :] != m[:-1, :]))
    inner = 0
    for ma, mb, ra, rb in ((m[:, 1:], m[:, :-1], ref[:, 1:], ref[:, :-1]),
                           (m[1:, :], m[:-1, :], ref[1:, :], ref[:-1, :])):
        inner += int(np.count_nonzero(ma & mb & (ra != rb) & (ra > 0) & (rb > 0)))
    if inner == 0 or outer == 0:
        return candidate
    d.quality = quality * outer / (outer + inner)
    return mask, box, d.quality, stability, d


def drop_small_regions(mask: np.ndarray, area: int) -> np.ndarray:
    """SAM's min_mask_region_area post-processing (``segment_anything.utils.amg.remove_small_regions``).

    Parameters
    ----------
    mask : (H, W) bool
        One mask.
    area : int
        Holes and islands smaller than this (pixels) are removed.

    Returns
    -------
    numpy.ndarray
        (H, W) bool.
    """
    from segment_anything.utils.amg import remove_small_regions

    mask, _ = remove_small_regions(mask, area, mode="holes")
    mask, _ = remove_small_regions(mask, area, mode="islands")
    return mask
