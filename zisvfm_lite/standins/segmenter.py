"""Stage-3 stand-in: GrabCut prompted by points (or a box), with the depth proposal as prior.

SAM's predictor turns a few positive points into a mask that follows the *colour* edges
of the RGB image; ZISVFM uses it to repair the ragged borders of depth-based proposals
(Sec. III-E). :class:`GrabCutPromptedSegmenter` plays that role with ``cv2.grabCut``
(Rother et al., SIGGRAPH 2004: colour GMMs for foreground and background plus a graph
cut that prefers boundaries on colour edges), run in a crop around each object:

* points -> sure foreground (small discs of :data:`POINT_RADIUS_PX` px);
* the proposal -> probable foreground, its core (eroded by :data:`CORE_PX`) sure foreground;
* a ring of :data:`BAND_PX` px around the proposal -> probable background, so the cut may
  move the border by up to :data:`BAND_PX` px in either direction to snap it to colour edges;
* further out -> sure background; so are the other objects' proposal cores, so one
  object's mask cannot swallow its neighbour.

Box prompts (the Table V ablation) initialise GrabCut from the rectangle
(``GC_INIT_WITH_RECT``), as the paper does with SAM's box prompt; the proposal is not used.
Points without a proposal use a square of ``2 * BAND_PX`` px around the points as the
probable-foreground region.

Guard against collapse: GrabCut can shrink a mask to the seeds or flood the whole crop
when the colour models of object and background overlap. If the result has less than
``min_keep`` or more than ``max_grow`` times the prior's area, or loses the seed points,
the prior (the proposal, or the box) is returned instead; ``last_fallbacks`` records
which objects fell back. The result is kept to the connected components touching the
sure-foreground seeds, with holes filled.
Deterministic: ``cv2.setRNGSeed(seed)`` before every GrabCut call (its GMM
initialisation uses k-means with random centres). This is *not* SAM.
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy import ndimage

from ..validation import as_mask_stack, as_rgb_image, check_int, to_numpy


#: The unsure band around a proposal (px), its sure-foreground core is eroded by (px), the
#: radius of a point prompt's sure-foreground disc (px), the crop's margin (px).
BAND_PX, CORE_PX, POINT_RADIUS_PX, MARGIN_PX = 6, 6, 3, 20


def _disc(radius: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * radius + 1, 2 * radius + 1))


def _points_square(pts: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """The prior of points without a proposal: a square reaching ``2 * BAND_PX`` beyond them."""
    prior = np.zeros(shape, bool)
    if len(pts):
        x0, y0 = np.clip(pts.min(0) - 2 * BAND_PX, 0, None).astype(int)
        x1, y1 = np.minimum(pts.max(0) + 2 * BAND_PX, [shape[1] - 1, shape[0] - 1]).astype(int)
        prior[y0:y1 + 1, x0:x1 + 1] = True
    return prior


class GrabCutPromptedSegmenter:
    """Weight-free STAND-IN for SAM's prompted predictor on RGB (see the module docstring)."""

    name = "stand-in: GrabCut (colour GMM + graph cut) seeded by the prompts, not SAM"
    is_standin = True

    def __init__(self, iterations: int = 3, min_keep: float = 0.5, max_grow: float = 1.6, seed: int = 0):
        self.iterations = check_int(iterations, "iterations", 1)
        if not (0.0 <= min_keep <= 1.0 <= max_grow):
            raise ValueError(f"min_keep, max_grow: expected 0 <= min_keep <= 1 <= max_grow, got {min_keep}, {max_grow}")
        self.min_keep, self.max_grow = float(min_keep), float(max_grow)
        self.seed = int(seed)
        self._image: np.ndarray | None = None
        self.last_fallbacks: list[bool] = []

    def set_image(self, rgb: np.ndarray) -> None:
        """Keep the image (GrabCut has no embedding to precompute; OpenCV wants BGR order,
        which only permutes the colour axes of its GMMs and changes nothing).

        Parameters
        ----------
        rgb : (H, W, 3) uint8
            The RGB image.
        """
        self._image = np.ascontiguousarray(as_rgb_image(rgb, "rgb"))

    # ---------------------------------------------------------------- helpers
    def _grabcut(self, crop: np.ndarray, labels: np.ndarray | None, rect=None) -> np.ndarray | None:
        cv2.setRNGSeed(self.seed)
        mask = np.zeros(crop.shape[:2], np.uint8) if rect is not None else labels
        mode = cv2.GC_INIT_WITH_RECT if rect is not None else cv2.GC_INIT_WITH_MASK
        try:
            cv2.grabCut(crop, mask, rect, np.zeros((1, 65)), np.zeros((1, 65)), self.iterations, mode)
        except cv2.error:
            return None             # e.g. no background sample at all: caller falls back
        return (mask == cv2.GC_FGD) | (mask == cv2.GC_PR_FGD)

    @staticmethod
    def _seeded_components(mask: np.ndarray, seeds: np.ndarray) -> np.ndarray:
        labels, n = ndimage.label(mask)
        if n > 1:               # keep the components holding a seed (none: an empty mask)
            mask = np.isin(labels, labels[seeds & mask])
        return ndimage.binary_fill_holes(mask)

    def _crop(self, region: np.ndarray, pad: int):
        ys, xs = np.nonzero(region)
        h, w = region.shape
        return (slice(max(ys.min() - pad, 0), min(ys.max() + pad + 1, h)),
                slice(max(xs.min() - pad, 0), min(xs.max() + pad + 1, w)))

    def _segment_prior(self, prior: np.ndarray, pts: np.ndarray, others: np.ndarray | None) -> tuple[np.ndarray, bool]:
        """One object from a prior region (the proposal, or a square around the points)."""
        sl = self._crop(prior, BAND_PX + MARGIN_PX)
        p = prior[sl].astype(np.uint8)
        labels = np.full(p.shape, cv2.GC_BGD, np.uint8)
        labels[cv2.dilate(p, _disc(BAND_PX)).astype(bool)] = cv2.GC_PR_BGD      # the unsure ring
        labels[p.astype(bool)] = cv2.GC_PR_FGD
        labels[cv2.erode(p, _disc(CORE_PX)).astype(bool)] = cv2.GC_FGD          # the core
        if others is not None:
            other_core = cv2.erode(others[sl].astype(np.uint8), _disc(CORE_PX)).astype(bool)
            labels[other_core & ~p.astype(bool)] = cv2.GC_BGD
        seeds = np.zeros(p.shape, bool)
        for x, y in pts:
            cx, cy = int(round(x)) - sl[1].start, int(round(y)) - sl[0].start
            if 0 <= cy < p.shape[0] and 0 <= cx < p.shape[1]:
                cv2.circle(labels, (cx, cy), POINT_RADIUS_PX, int(cv2.GC_FGD), -1)
                seeds[cy, cx] = True
        seeds |= labels == cv2.GC_FGD
        prior_area = int(p.sum())
        has_background = np.isin(labels, (cv2.GC_BGD, cv2.GC_PR_BGD)).any()
        cut = self._grabcut(self._image[sl], labels) if has_background else None
        ok = cut is not None
        if ok:
            cut = self._seeded_components(cut, seeds)
            ok = self.min_keep * prior_area <= int(cut.sum()) <= self.max_grow * max(prior_area, 1)
        out = np.zeros_like(prior)
        out[sl] = cut if ok else p.astype(bool)
        return out, not ok

    def _segment_box(self, box) -> tuple[np.ndarray, bool]:
        h, w = self._image.shape[:2]
        x0, y0, x1, y1 = (int(round(v)) for v in box)
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, w - 1), min(y1, h - 1)
        box = np.zeros((h, w), bool)
        if x1 <= x0 or y1 <= y0:
            return box, True
        box[y0:y1 + 1, x0:x1 + 1] = True
        sl = self._crop(box, MARGIN_PX)
        cut = self._grabcut(self._image[sl], None, (x0 - sl[1].start, y0 - sl[0].start, x1 - x0 + 1, y1 - y0 + 1))
        if cut is None or cut.sum() < 0.05 * box.sum():
            return box, True                # fall back to the box itself
        out = np.zeros((h, w), bool)
        out[sl] = cut
        return out, False

    # ---------------------------------------------------------------- main
    def segment(self, points: list[np.ndarray] | None = None, boxes: np.ndarray | None = None,
                proposals: np.ndarray | None = None) -> np.ndarray:
        """(M, H, W) bool, one mask per prompt (see the module docstring).

        Parameters
        ----------
        points : list of (n_i, 2) arrays or None
            Positive point prompts (x, y), one array per object.
        boxes : (M, 4) array or None
            XYXY box prompts, used when ``points`` is None.
        proposals : (M, H, W) bool or None
            The depth proposals the prompts came from (the prior).

        Returns
        -------
        numpy.ndarray
            (M, H, W) bool, one mask per prompt.
        """
        if self._image is None:
            raise ValueError("segment: call set_image(rgb) first")
        h, w = self._image.shape[:2]
        props = None if proposals is None else as_mask_stack(proposals, "proposals", image_shape=(h, w))
        results = []                # (mask, fell back) per prompt
        if points is not None:
            if not isinstance(points, (list, tuple)):
                raise ValueError("points: expected a list of (n_i, 2) arrays, one per object")
            if props is not None and len(props) != len(points):
                raise ValueError(f"proposals: expected one proposal per point set ({len(points)}), got {len(props)}")
            union = props.any(axis=0) if props is not None and len(props) else None
            for i, pts in enumerate(points):
                pts = to_numpy(pts, f"points[{i}]").astype(np.float64).reshape(-1, 2) if len(pts) else np.zeros((0, 2))
                prior = props[i] if props is not None else _points_square(pts, (h, w))
                others = union & ~prior if union is not None else None
                results.append(self._segment_prior(prior, pts, others) if prior.any() else (prior, True))
        elif boxes is not None:
            b = to_numpy(boxes, "boxes").astype(np.float64)
            if b.ndim != 2 or b.shape[1] != 4:
                raise ValueError(f"boxes: expected (M, 4) XYXY boxes, got shape {b.shape}")
            results = [self._segment_box(box) for box in b]
        else:
            raise ValueError("points, boxes: expected point prompts or box prompts, got neither")
        self.last_fallbacks = [fell_back for _, fell_back in results]
        return np.stack([mask for mask, _ in results]) if results else np.zeros((0, h, w), bool)
