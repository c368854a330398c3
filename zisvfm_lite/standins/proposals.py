"""Stage-1 stand-in: multi-granularity region growing on depth, in the shape of SAM's AMG.

SAM's automatic mask generator (``SamAutomaticMaskGenerator``) does, per image:

1. lay a regular grid of ``points_per_side`` x ``points_per_side`` point prompts;
2. for every point predict three masks at different granularities (sub-part, part,
   whole) together with a predicted IoU (the mask decoder's quality head);
3. drop masks with predicted IoU < ``pred_iou_thresh`` (0.88);
4. drop masks whose *stability score* < ``stability_score_thresh`` (0.95): the IoU of the
   mask logits thresholded at +offset and at -offset (offset 1.0);
5. box non-maximum suppression at ``box_nms_thresh`` (0.7 by default, 0.5 in ZISVFM);
6. return records with ``segmentation``, ``area``, ``bbox`` (XYWH), ``predicted_iou``,
   ``point_coords``, ``stability_score`` and ``crop_box``.

:class:`DepthProposalGenerator` keeps steps 1 and 3-6 as they are (it calls SAM's own
grid builder and torchvision's NMS) and replaces the network of step 2 by region growing
on the depth image (:mod:`~zisvfm_lite.standins.geometry` computes the cues): every
pixel gets a boundary strength b(p), in units of a tolerance, from its relative depth
jump and the crease angle of its surface normals; at three tolerance sets (the three
"granularities", :data:`DEFAULT_GRANULARITIES`) a pixel is a wall where b >= 1:

``part``   walls at small depth jumps and at every crease (ridge or valley): box faces,
           the top of a can, flat patches of a plane;
``object`` walls at depth jumps and at *concave* creases only: a convex object is one
           region, and it is cut from the table it stands on (the valley at its foot);
``union``  walls only at large jumps and sharp valleys: touching objects merge, objects
           merge with what they lean on: the "unions" ZISVFM's Algorithm 1 removes.

Growing pixel by pixel (flood fill) leaks through the first one-pixel gap in an edge, so
the region grows over superpixels instead (:mod:`~zisvfm_lite.standins.regions`): the
image is cut into ~10 px superpixels along the strength ridges, and adjacent regions are
merged, weakest shared border first, while the *mean* strength along their border is
below the tolerance. A grid point's mask at a granularity is the region that holds it.
The same region hit by several points is reported once (SAM would return near-identical
masks that NMS removes).

The soft "logit" of a mask (:func:`soft_mask_logits`) is +1 on the seed's region grown at
tolerance 1 - offset, 0 where only the region grown at 1 + offset reaches (pixels the
tolerance margin leaves undecided), -1 elsewhere, blurred like SAM's upsampled low-resolution
logits (:data:`MASK_SIGMA_PX`). SAM's stability score, IoU(logit > +offset, logit > -offset)
(:func:`stability_score`), then falls for a mask about to merge with a neighbour (the
undecided ring) and for small, thin or ragged masks (the blurred edge), as SAM's does: on
the bundled scenes kept masks score about 0.97-0.99 and some small ones fail 0.95.
:meth:`DepthProposalGenerator.soft_logits` returns the logit map so that SAM's
``calculate_stability_score`` can be applied to it directly (the tests check both agree).

The predicted quality (SAM's ``predicted_iou``) is replaced by an edge-support score:
the share of the region's outer border (pixel pairs; the image border does not count)
that is a *clear* wall of the ``object`` granularity (strength at least
:data:`QUALITY_MARGIN` = 1.3 tolerances) or a hole, times the granularity's ``prior``
(SAM's IoU head prefers whole objects to sub-parts and unions), and scaled down for
slivers thinner than ``min_thickness_px``. Its scale is not SAM's, so
``pred_iou_thresh`` defaults to :data:`DEFAULT_PRED_IOU_THRESH` (SAM: 0.88).

Inputs: the stand-in reads ``depth_mm`` (the metric depth) because the cues it needs
(relative jumps, normals) are geometric; it does not look at the colours of the
colorized image except to recover a relative depth when ``depth_mm`` is not given
(:func:`~zisvfm_lite.standins.geometry.depth_from_colorized`). Given a photo instead (the
SAM (RGB) baseline), it reads lightness as relief
(:func:`~zisvfm_lite.standins.geometry.photo_relief`), so colour, texture and shading edges
become walls and objects break into parts: SAM's over-segmentation of RGB. This is *not* SAM.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy import ndimage
from skimage.segmentation import expand_labels

from ..validation import as_depth_image, as_rgb_image, check_int, check_number
from ..camera import Intrinsics, as_intrinsics
from .geometry import BoundaryCues, boundary_cues, depth_from_colorized, photo_relief, smoothing_for
from .regions import HOLE, agglomerate, border_statistics, oversegment

#: SAM's parameters at ZISVFM's values (Sec. IV-A): stability 0.95, box NMS 0.5.
SAM_STABILITY_SCORE_THRESH = 0.95
ZISVFM_BOX_NMS_THRESH = 0.5
#: The stand-in's edge-support score is not SAM's learned IoU, so SAM's 0.88 does not carry
#: over: a region is kept when at least 70 % of its outline is a clear object wall.
DEFAULT_PRED_IOU_THRESH = 0.7


@dataclass(frozen=True)
class Granularity:
    """One tolerance set of the region growing (one of SAM's "multimask" outputs).

    jump: relative depth jump |dz| / z that makes a wall (0.01 = 1 cm at 1 m).
    crease_deg: normal angle that makes a wall.
    concave_only: only valleys count as crease walls (ridges are crossed).
    prior: factor on the predicted quality of this level's masks (SAM's IoU head, trained
        on single objects, scores whole objects above sub-parts and unions); it decides
        which mask survives box NMS when a part, an object and a union overlap.
    """

    name: str
    jump: float
    crease_deg: float
    concave_only: bool
    prior: float = 1.0


#: The three granularities, finest first (SAM's multimask order: sub-part, part, whole).
DEFAULT_GRANULARITIES = (
    Granularity("part", jump=0.008, crease_deg=35.0, concave_only=False, prior=0.9),
    Granularity("object", jump=0.012, crease_deg=35.0, concave_only=True, prior=1.0),
    Granularity("union", jump=0.035, crease_deg=70.0, concave_only=True, prior=0.9),
)


def boundary_strength(cues: BoundaryCues, granularity: Granularity) -> np.ndarray:
    """b(p) in units of the tolerance: a pixel is a wall at tolerance t when b(p) >= t.

    b = max(jump / jump_tol, crease / crease_tol [valleys only if concave_only]); holes are
    walls at every tolerance (b = inf).

    Parameters
    ----------
    cues : BoundaryCues
        The frame's cues.
    granularity : Granularity
        The tolerance set.

    Returns
    -------
    numpy.ndarray
        (H, W) float64 strength, ``inf`` on holes.
    """
    crease = cues.crease_deg / granularity.crease_deg
    if granularity.concave_only:
        crease = np.where(cues.concave, crease, 0.0)
    return np.where(cues.holes, np.inf, np.maximum(cues.jump / granularity.jump, crease))


#: Fixed settings: normals compared this far on either side of a crease (px); superpixel seed
#: spacing (px); the largest strength one border pixel pair adds (:func:`~.regions.border_statistics`);
#: a "clear" wall is this many tolerances strong; regions grow this far into holes (px).
CREASE_RADIUS_PX, SUPERPIXEL_SPACING_PX, STRENGTH_CAP, QUALITY_MARGIN, HOLE_PX = 3, 10, 3.0, 1.3, 3
#: Blur of the stand-in's soft masks (pixels): SAM's mask decoder predicts its logits at a
#: quarter of its 1024 px input and upsamples them, so its mask edges are soft over a few pixels.
MASK_SIGMA_PX = 2.0


def soft_mask_logits(tight: np.ndarray, loose: np.ndarray) -> np.ndarray:
    """The stand-in's soft mask of one seed: +1 in its region at tolerance 1 - offset (``tight``),
    0 where only the region at 1 + offset (``loose``) reaches (undecided), -1 elsewhere, blurred
    with a Gaussian of :data:`MASK_SIGMA_PX` (SAM's low-resolution logits, upsampled).

    Parameters
    ----------
    tight, loose : (H, W) bool
        The seed's regions at the two tolerances (``tight`` inside ``loose``).

    Returns
    -------
    numpy.ndarray
        (H, W) float64 logits in [-1, 1].
    """
    y = tight.astype(np.float64) + loose - 1.0
    return ndimage.gaussian_filter(y, MASK_SIGMA_PX, mode="nearest", truncate=4.0)


def stability_score(logits: np.ndarray, offset: float) -> float:
    """SAM's stability score (``calculate_stability_score``, Sec. III-C-2): the IoU of the
    mask thresholded at +offset and at -offset, nested, so the ratio of their areas.

    Parameters
    ----------
    logits : (H, W) float64
        Soft mask logits (:func:`soft_mask_logits`).
    offset : float
        The threshold offset.

    Returns
    -------
    float
        The score in [0, 1] (0 for an empty mask).
    """
    union = int(np.count_nonzero(logits > -offset))
    return int(np.count_nonzero(logits > offset)) / union if union else 0.0


@dataclass
class PointDetail:
    """What one grid point produced at one granularity (kept for the notebook)."""

    point: tuple[float, float]
    granularity: str
    region: int                 # region id at the nominal tolerance (0 = on a hole)
    area: int = 0
    stability: float = 0.0
    quality: float = 0.0
    status: str = ""            # "kept", "hole", "duplicate", "low quality", "unstable", "small", "nms"


class LevelMaps(NamedTuple):
    """One granularity after agglomeration: ``labels`` is the region map at the nominal
    tolerance (0 = hole), ``tight`` / ``loose`` the maps at tolerance 1 -/+ offset."""

    labels: np.ndarray
    tight: np.ndarray
    loose: np.ndarray


@dataclass
class FrameGeometry:
    """What :meth:`DepthProposalGenerator.analyse` computes once per frame; every
    granularity reads it (passed explicitly, never kept as hidden state).

    intrinsics: the camera used; cues: :class:`BoundaryCues`;
    superpixels: (H, W) int labels (0 = hole); reference_clear: per-border count of clear
    pixel pairs at the quality reference granularity; warnings: what the frame lacks;
    smoothing_sigma: the sigma the normals were smoothed with (px).
    """

    intrinsics: Intrinsics
    cues: BoundaryCues
    superpixels: np.ndarray
    reference_clear: np.ndarray
    warnings: list = field(default_factory=list)
    smoothing_sigma: float = 3.0


class StandinWarning(UserWarning):
    """A frame the stand-in cannot handle well (e.g. no depth measured at all)."""


class DepthProposalGenerator:
    """Weight-free STAND-IN for SAM's automatic mask generator on colorized depth.

    Parameters that mirror SAM's mean the same thing: points_per_side (32),
    pred_iou_thresh (:data:`DEFAULT_PRED_IOU_THRESH`; SAM's 0.88 applies to its learned
    IoU head, another scale), stability_score_thresh (0.95), stability_offset (0.05:
    the tolerance margin and the threshold offset on the soft logits in [-1, 1]; SAM's is 1.0
    on its logits), box_nms_thresh (0.5 as in ZISVFM),
    min_mask_region_area (0 as in ZISVFM).
    Stand-in specific: intrinsics (the camera; ``generate(..., intrinsics=...)`` overrides it;
    default fx = fy = 570 px at 640x480), smoothing_sigma of the normals (pixels, or ``"auto"``:
    3 px on terraced depth, 2 px on dithered depth, :func:`~.geometry.smoothing_for`) and
    min_thickness_px (slivers thinner than this score lower). The granularities are
    :data:`DEFAULT_GRANULARITIES`; the other fixed settings are the module's constants.

    After :meth:`generate`, ``last_frame`` (:class:`FrameGeometry`), ``last_point_grid``
    ((N, 2) pixel x, y), ``last_point_details`` (one :class:`PointDetail` per point and
    granularity) and ``last_levels`` (:class:`LevelMaps` per granularity) are kept for inspection;
    the computation itself passes them explicitly.
    """

    name = "stand-in: multi-granularity region merging on depth jumps and creases, not SAM"
    is_standin = True
    accepts_intrinsics = True

    def __init__(self, points_per_side: int = 32, pred_iou_thresh: float = DEFAULT_PRED_IOU_THRESH,
                 stability_score_thresh: float = SAM_STABILITY_SCORE_THRESH, stability_offset: float = 0.05,
                 box_nms_thresh: float = ZISVFM_BOX_NMS_THRESH, min_mask_region_area: int = 0,
                 intrinsics=None, smoothing_sigma: float | str = "auto", min_thickness_px: float = 11.0):
        self.points_per_side = check_int(points_per_side, "points_per_side", 1)
        self.pred_iou_thresh = check_number(pred_iou_thresh, "pred_iou_thresh", 0.0, 1.0)
        self.stability_score_thresh = check_number(stability_score_thresh, "stability_score_thresh", 0.0, 1.0)
        self.stability_offset = check_number(stability_offset, "stability_offset", 0.0, 0.9)
        self.box_nms_thresh = check_number(box_nms_thresh, "box_nms_thresh", 0.0, 1.0)
        self.min_mask_region_area = check_int(min_mask_region_area, "min_mask_region_area", minimum=0)
        self.granularities = DEFAULT_GRANULARITIES
        self.intrinsics = None if intrinsics is None else as_intrinsics(intrinsics, (480, 640))
        auto = isinstance(smoothing_sigma, str) and smoothing_sigma == "auto"
        self.smoothing_sigma = "auto" if auto else check_number(smoothing_sigma, "smoothing_sigma", low=0.0,
                                                                hint=" of pixels, or 'auto'")
        self.min_thickness_px = float(min_thickness_px)
        self.last_frame: FrameGeometry | None = None
        self.last_point_grid: np.ndarray | None = None
        self.last_point_details: list[PointDetail] = []
        self.last_levels: dict[str, LevelMaps] = {}

    # ----------------------------------------------------------------- helpers
    def _depth(self, colorized_depth, depth_mm) -> np.ndarray:
        image = None if colorized_depth is None else as_rgb_image(colorized_depth, "colorized_depth")
        if depth_mm is None:
            if image is None:
                raise ValueError("colorized_depth: expected an (H, W, 3) image when depth_mm is None, got None")
            depth = depth_from_colorized(image, "viridis")
            # Mostly not the colormap's colours: a photo, read as relief.
            return photo_relief(image) if 2 * np.count_nonzero((depth == 0) & image.any(axis=2)) > depth.size else depth
        depth = as_depth_image(depth_mm, "depth_mm")
        if image is not None and image.shape[:2] != depth.shape:
            raise ValueError(f"colorized_depth: expected size {depth.shape} like depth_mm, got {image.shape[:2]}")
        return depth

    # ----------------------------------------------------------------- per frame
    def analyse(self, colorized_depth, depth_mm=None, intrinsics=None) -> FrameGeometry:
        """Cues and superpixels of one frame (see the module docstring).

        Parameters
        ----------
        colorized_depth : (H, W, 3) uint8 or None (when ``depth_mm`` is given).
        depth_mm : (H, W) depth in mm, 0 = hole; recovered from the colours when None.
        intrinsics : Intrinsics, 3x3 K, (fx, fy, cx, cy) or None (the generator's, else
            the defaults).

        Returns
        -------
        FrameGeometry
        """
        depth = self._depth(colorized_depth, depth_mm)
        camera = as_intrinsics(intrinsics if intrinsics is not None else self.intrinsics, depth.shape)
        sigma = smoothing_for(depth) if self.smoothing_sigma == "auto" else self.smoothing_sigma
        cues = boundary_cues(depth, camera, sigma, CREASE_RADIUS_PX)
        # Superpixels follow the ridges of the finest cue set, so every level's borders exist.
        finest = np.maximum.reduce([boundary_strength(cues, g) for g in self.granularities])
        # Holes at object borders take the nearest region (expand_labels).
        sp = expand_labels(oversegment(finest, cues.holes, SUPERPIXEL_SPACING_PX), HOLE_PX)
        ref = boundary_strength(cues, next(g for g in self.granularities if g.name == "object"))
        clear = border_statistics(sp, ref, STRENGTH_CAP, QUALITY_MARGIN).clear
        no_depth = ["no depth measured in this frame: no proposals"] if cues.holes.all() else []
        return FrameGeometry(camera, cues, sp, clear, no_depth, sigma)

    def _level_candidates(self, frame: FrameGeometry, g: Granularity, grid: np.ndarray,
                          details: list) -> tuple[LevelMaps, list]:
        """One granularity: every grid point's region, its stability and quality, and the
        masks that pass SAM's filters as (mask, box_xyxy, quality, stability, detail)."""
        sp = frame.superpixels
        stats = border_statistics(sp, boundary_strength(frame.cues, g), STRENGTH_CAP, QUALITY_MARGIN)
        # Quality is judged against the reference granularity's walls at every level (same
        # superpixel pairs, same order), so a part whose border with its sibling part is
        # only a ridge scores low, as SAM scores sub-parts low.
        stats.clear = frame.reference_clear
        off = self.stability_offset
        tight_s, nominal_s, loose_s = agglomerate(int(sp.max()), stats, np.bincount(sp.ravel()),
                                                  (1.0 - off, 1.0, 1.0 + off))
        maps = LevelMaps(nominal_s.root[sp], tight_s.root[sp], loose_s.root[sp])
        h, w = sp.shape
        px = np.clip(np.floor(grid[:, 0]).astype(int), 0, w - 1)
        py = np.clip(np.floor(grid[:, 1]).astype(int), 0, h - 1)
        boxes = ndimage.find_objects(maps.loose)
        reach = int(4.0 * MASK_SIGMA_PX + 0.5) + 1
        scores: dict[tuple[int, int], float] = {}
        best: dict[int, PointDetail] = {}
        for x, y, gx, gy in zip(px, py, grid[:, 0], grid[:, 1]):
            s = int(sp[y, x])
            region = int(nominal_s.root[s])
            d = PointDetail((float(gx), float(gy)), g.name, region)
            details.append(d)
            if s == HOLE:
                d.status = "hole"
                continue
            key = (int(tight_s.root[s]), int(loose_s.root[s]))
            if key not in scores:   # on the loose region's box plus the blur's reach (the logits are -1 beyond)
                ys, xs = boxes[key[1] - 1]
                crop = (slice(max(ys.start - reach, 0), min(ys.stop + reach, h)),
                        slice(max(xs.start - reach, 0), min(xs.stop + reach, w)))
                logits = soft_mask_logits(maps.tight[crop] == key[0], maps.loose[crop] == key[1])
                scores[key] = stability_score(logits, self.stability_offset)
            d.area, d.stability = nominal_s.area[region], scores[key]
            d.quality = nominal_s.quality[region] * g.prior
            prev = best.setdefault(region, d)
            if prev is not d:       # the same region again: the more stable seed reports it
                loser, best[region] = (prev, d) if d.stability > prev.stability else (d, prev)
                loser.status = "duplicate"
        objects = ndimage.find_objects(maps.labels)
        candidates = [c for c in (self._candidate(maps, objects, region, d) for region, d in best.items())
                      if c is not None]
        return maps, candidates

    def _candidate(self, maps: LevelMaps, objects, region: int, d: PointDetail):
        """SAM's per-mask filters (quality, stability, thin slivers, small regions) on one region."""
        if d.quality < self.pred_iou_thresh or d.stability < self.stability_score_thresh:
            d.status = "low quality" if d.quality < self.pred_iou_thresh else "unstable"
            return None
        ys, xs = objects[region - 1]
        mask = maps.labels == region
        # Thin slivers along an edge are what SAM's quality head scores lowest. The thickness
        # is the region's inradius; 11 px (regions under ~22 px across score lower, and under
        # ~15 px fail the 0.7 threshold) was chosen on the synthetic tuning set, where it
        # removes the strips along table edges and depth shadows (5 px kept them).
        thickness = float(ndimage.distance_transform_edt(np.pad(mask[ys, xs], 1)).max())
        if thickness < self.min_thickness_px:
            d.quality *= thickness / self.min_thickness_px
            if d.quality < self.pred_iou_thresh:
                d.status = "low quality"
                return None
        if self.min_mask_region_area > 0:       # SAM's post-processing of small holes and islands
            from segment_anything.utils.amg import remove_small_regions

            for mode in ("holes", "islands"):
                mask, _ = remove_small_regions(mask, self.min_mask_region_area, mode=mode)
            if not mask.any():
                d.status = "small"
                return None
            ys, xs = ndimage.find_objects(mask.astype(np.int8))[0]
        # XYXY with inclusive maxima, as SAM's batched_mask_to_box (its NMS input).
        return mask, [xs.start, ys.start, xs.stop - 1, ys.stop - 1], d.quality, d.stability, d

    def soft_logits(self, point: tuple[float, float], granularity: str = "object") -> np.ndarray:
        """The soft "mask logit" of one seed at one granularity (:func:`soft_mask_logits`).

        ``segment_anything.utils.amg.calculate_stability_score(logits, 0.0, stability_offset)``
        on it equals the stability score :meth:`generate` reports. Requires a previous
        :meth:`generate`.

        Parameters
        ----------
        point : (x, y)
            The seed, in pixels.
        granularity : str
            Name of a granularity.

        Returns
        -------
        numpy.ndarray
            (H, W) float64 logits in [-1, 1].
        """
        if self.last_frame is None:
            raise ValueError("soft_logits: call generate() first")
        if granularity not in self.last_levels:
            raise ValueError(f"granularity: expected one of {list(self.last_levels)}, got {granularity!r}")
        maps = self.last_levels[granularity]
        x, y = int(point[0]), int(point[1])
        if maps.labels[y, x] == HOLE:
            return np.full(maps.labels.shape, -1.0)
        return soft_mask_logits(maps.tight == maps.tight[y, x], maps.loose == maps.loose[y, x])

    # ----------------------------------------------------------------- main
    def generate(self, colorized_depth: np.ndarray, depth_mm: np.ndarray | None = None,
                 intrinsics=None) -> list[dict]:
        """Proposals as SAM AMG records (see the module docstring for what is computed).

        Parameters
        ----------
        colorized_depth : (H, W, 3) uint8, the colorized depth (SAM's input).
        depth_mm : (H, W) depth in mm (the stand-in reads it; recovered from the colours
            when None).
        intrinsics : Intrinsics, 3x3 K, (fx, fy, cx, cy) or None (see :meth:`analyse`).

        Returns
        -------
        list of dict
            SAM's record keys plus ``granularity`` (which tolerance set made it). A frame
            the stand-in cannot handle well issues a :class:`StandinWarning` and lists the
            reason in ``last_frame.warnings``.
        """
        from segment_anything.utils.amg import build_point_grid

        frame = self.analyse(colorized_depth, depth_mm, intrinsics)
        h, w = frame.superpixels.shape
        grid = build_point_grid(self.points_per_side) * np.array([w, h], dtype=np.float64)   # SAM's, in pixels
        self.last_frame, self.last_point_grid, self.last_levels, self.last_point_details = frame, grid, {}, []
        for message in frame.warnings:
            warnings.warn(message, StandinWarning, stacklevel=2)
        candidates = []
        for g in self.granularities:
            self.last_levels[g.name], found = self._level_candidates(frame, g, grid, self.last_point_details)
            candidates.extend(found)
        return nms_records(candidates, self.box_nms_thresh, (h, w))


# ----------------------------------------------------------------- SAM's last steps, on the candidates
# A candidate is (mask, box_xyxy, quality, stability, detail), detail its PointDetail.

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
    from torchvision.ops import nms

    if not candidates:
        return []
    boxes = torch.tensor([c[1] for c in candidates], dtype=torch.float32)
    scores = torch.tensor([c[2] for c in candidates], dtype=torch.float32)
    keep = nms(boxes, scores, box_nms_thresh).tolist()      # SAM's batched_nms with one category
    for c in candidates:
        c[4].status = "nms"
    records = []
    for i in keep:
        mask, box, quality, stability, d = candidates[i]
        d.status = "kept"
        x0, y0, x1, y1 = box        # bbox: XYWH as SAM's, w = x1 - x0
        records.append({"segmentation": mask, "area": int(mask.sum()),
                        "bbox": [int(x0), int(y0), int(x1 - x0), int(y1 - y0)], "predicted_iou": float(quality),
                        "point_coords": [[float(d.point[0]), float(d.point[1])]], "stability_score": float(stability),
                        "crop_box": [0, 0, shape[1], shape[0]], "granularity": d.granularity})
    return records

