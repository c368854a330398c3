"""Turning a set of instance masks into the label map that the UOIS evaluation reads."""
from __future__ import annotations

import cv2
import numpy as np

from ..constants import RELEASED_NOISE_FILTER_MM
from ..validation import as_mask_stack


def masks_to_labels(masks, min_area: int = 0, max_fraction: float = 1.0) -> np.ndarray:
    """Label map (H, W) int32 from masks (M, H, W): 0 = not an object, mask i -> label i + 1.

    Where masks overlap (stage 3's prompted masks may), the smaller mask wins: masks are
    painted from the largest to the smallest, so a small object in front of a large one
    is not swallowed. Masks with fewer than ``min_area`` pixels or more than
    ``max_fraction`` of the image are dropped first (Sec. IV-C-1 uses 500 and 0.8).
    A label whose mask is entirely covered by smaller masks does not appear.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        The instance masks; M may be 0.
    min_area : int, default 0
        Masks with fewer pixels are dropped (Sec. IV-C-1's 500 px,
        :data:`~zisvfm_lite.constants.BASELINE_MIN_AREA`, for the comparison with SAM).
    max_fraction : float, default 1.0
        Masks covering more than this share of the image are dropped
        (Sec. IV-C-1's 80 %, :data:`~zisvfm_lite.constants.BASELINE_MAX_FRACTION`).

    Returns
    -------
    numpy.ndarray of int32, shape (H, W)
        The label map: 0 = not an object, mask i -> label i + 1.
    """
    m = as_mask_stack(masks)
    labels = np.zeros(m.shape[1:], np.int32)
    areas = m.sum(axis=(1, 2))
    keep = (areas >= min_area) & (areas <= max_fraction * labels.size) & (areas > 0)
    for i in sorted(np.flatnonzero(keep), key=lambda j: (-areas[j], j)):
        labels[m[i]] = i + 1
    return labels


def largest_component(masks) -> np.ndarray:
    """The released code's option: keep only the largest 8-connected component of each mask.

    Uses OpenCV's connected components; an empty mask stays empty.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        The masks.

    Returns
    -------
    numpy.ndarray of bool, shape (M, H, W)
        Every mask reduced to its largest component.
    """
    m = as_mask_stack(masks)
    out = np.zeros_like(m)
    for i, mask in enumerate(m):
        n, comp, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
        if n >= 2:
            out[i] = comp == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return out


def depth_noise_filter(masks, depth_mm, min_depth_mm: float = RELEASED_NOISE_FILTER_MM) -> np.ndarray:
    """The released code's noise filter on the masks' depth.

    A mask is kept when the mean of the nearest quarter of its depth values (holes count as
    0 mm) reaches ``min_depth_mm``; masks made mostly of holes or of implausibly near pixels
    are dropped.

    Parameters
    ----------
    masks : array-like (M, H, W) bool
        The masks.
    depth_mm : array-like (H, W)
        Depth in millimetres, 0 = hole.
    min_depth_mm : float
        The threshold (the released code's 200 mm).

    Returns
    -------
    ndarray (M,) bool
        The keep flags.
    """
    m = as_mask_stack(masks)
    depth = np.asarray(depth_mm, np.float64)
    if depth.shape != m.shape[1:]:
        raise ValueError(f"depth_mm: expected shape {m.shape[1:]}, got {depth.shape}")
    quarters = [np.sort(depth[mask])[: int(np.count_nonzero(mask) * 0.25)] for mask in m]   # the nearest quarter
    return np.array([q.size > 0 and q.mean() >= min_depth_mm for q in quarters], bool)
