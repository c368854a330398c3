"""ZISVFM end to end: stage 1 (proposals on colorized depth + Algorithm 1), stage 2 (background
removal with ViT attention and keys) and stage 3 (point-prompted masks on RGB), Sec. III-B."""
from __future__ import annotations

import dataclasses
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np

from .algorithms.background import (attention_entropy, background_patch_index, background_similarity,
                                    cls_softmax_attention, entropy_weights, mask_background_scores,
                                    remove_background_masks)
from .algorithms.depth_colormap import colorize_depth
from .algorithms.independent_masks import make_masks_independent
from .algorithms.label_maps import depth_noise_filter, largest_component, masks_to_labels
from .algorithms.prompts import box_prompt, sample_point_prompts
from .camera import as_intrinsics
from .config import PipelineConfig
from .models.checkpoints import checkpoints_available
from .models import build_foundation_backends
from .models.interfaces import Backends, PatchFeatures
from .standins import build_standin_backends
from .validation import MAX_TESTED_SIDE, MIN_IMAGE_SIDE, as_metric_depth, as_rgb_image, check_image_size


class BackgroundScores(NamedTuple):
    """Stage 2's intermediate values (Eq. (1)-(5)) and the per-mask background scores."""

    entropies: np.ndarray    # Eq. (1), one per head
    weights: np.ndarray      # Eq. (2)'s weights as Eq. (3) used them (ones without entropy weighting)
    index: int               # Eq. (3): the background patch
    similarity: np.ndarray   # Eq. (4)-(5): every patch's similarity to it
    scores: np.ndarray       # the per-mask scores that tau thresholds (end of Sec. III-D)


@dataclass
class SegmentationResult:
    """Every intermediate of one frame, for the notebooks and the evaluation."""

    backend: str
    is_standin: bool
    colorized_depth: np.ndarray
    proposal_records: list
    raw_proposals: np.ndarray
    filtered_proposals: np.ndarray
    independent_proposals: np.ndarray
    features: PatchFeatures
    entropies: np.ndarray
    weights: np.ndarray
    background_patch: int
    similarity: np.ndarray
    scores: np.ndarray
    keep: np.ndarray
    kept_proposals: np.ndarray
    point_prompts: list
    box_prompts: np.ndarray | None
    final_masks: np.ndarray
    labels: np.ndarray
    timings: dict

    @property
    def similarity_map(self) -> np.ndarray:
        """S_cos of Eq. (5) on the (h, w) patch grid."""
        return self.similarity.reshape(self.features.grid_shape)

    def counts(self) -> dict:
        """How many masks are left after each step.

        Returns
        -------
        dict of str to int
            ``"raw"`` (stage 1 proposals), ``"independent"`` (after Algorithm 1), ``"kept"``
            (after stage 2) and ``"final"`` (the object labels in ``labels``).
        """
        return {"raw": len(self.raw_proposals), "independent": len(self.independent_proposals),
                "kept": len(self.kept_proposals), "final": int(len(np.unique(self.labels)) - 1)}


def resolve_backends(config: PipelineConfig, sam=None, vit=None, verbose: bool = True) -> Backends:
    """Build the three model roles that ``config.backend`` asks for (models injected win).

    Parameters
    ----------
    config : PipelineConfig
        The settings: backend, model types, checkpoints, device, generator and stand-in options.
    sam : optional
        An already built SAM (a ``segment_anything`` ``Sam`` or a sam2 model) used instead of
        loading a checkpoint; with ``backend="auto"`` it selects the foundation backends.
    vit : optional
        An already built timm ViT (DINOv2 or DINOv3) for stage 2, likewise.
    verbose : bool, default True
        Print which backend ``backend="auto"`` chose, and why.

    Returns
    -------
    Backends
        The proposal generator, the patch descriptor and the prompted segmenter.
    """
    c, backend = config, config.backend
    if backend == "auto" and (sam is not None or vit is not None):
        backend = "foundation"
    elif backend == "auto":
        found = checkpoints_available(c.sam_model, c.vit_model, sam_checkpoint=c.sam_checkpoint,
                                      vit_checkpoint=c.vit_checkpoint)
        backend = "foundation" if found else "standin"
        if verbose:
            print(f"backend='auto' chose {backend!r}: checkpoints for SAM {c.sam_model} and "
                  f"DINOv2 {c.vit_model} are {'present' if found else 'not present'}")
    if backend == "standin":
        return build_standin_backends(seed=c.seed, **c.standin_options)
    return build_foundation_backends(sam_type=c.sam_model, vit_model=c.vit_model, sam_checkpoint=c.sam_checkpoint,
                                     vit_checkpoint=c.vit_checkpoint, device=c.device, sam=sam, vit=vit,
                                     amg_settings=c.amg_settings or None, amg_impl=c.amg_impl,
                                     dinov2_interpolation=c.dinov2_interpolation)


class ZISVFM:
    """The method of the paper: ``ZISVFM(config).segment(rgb, depth)``.

    ``backends`` (a :class:`~zisvfm_lite.models.interfaces.Backends`) or ``sam``/``vit``
    (a ``segment_anything`` ``Sam`` and a timm ViT) may be injected instead of loading
    checkpoints; otherwise ``config.backend`` decides.

    Parameters
    ----------
    config : PipelineConfig, optional
        The settings; None: ``PipelineConfig(**overrides)``, the paper's defaults.
    backends : Backends, optional
        The three model roles, used as they are.
    sam, vit : optional
        Models injected into :func:`resolve_backends` when ``backends`` is None.
    verbose : bool, default True
        Print the backends, and stage messages for frames above the tested size.
    **overrides
        :class:`PipelineConfig` fields that replace those of ``config``.
    """

    def __init__(self, config: PipelineConfig | None = None, *, backends: Backends | None = None,
                 sam=None, vit=None, verbose: bool = True, **overrides):
        self.config = dataclasses.replace(config if config is not None else PipelineConfig(), **overrides)
        self.verbose = verbose
        self.backends = backends if backends is not None else resolve_backends(self.config, sam, vit, verbose)
        if verbose:
            print(self.backends.label())

    @property
    def is_standin(self) -> bool:
        return self.backends.is_standin

    # -- stage 1 -----------------------------------------------------------------------------
    def propose(self, depth: np.ndarray, intrinsics=None) -> tuple[np.ndarray, list, np.ndarray]:
        """Colorize the depth (millimetres, 0 = hole; Sec. III-C-1) and run the proposal generator (Sec. III-C-2).

        ``intrinsics`` reach generators that use the camera (``accepts_intrinsics``, the
        stand-in); SAM sees only the colorized image.

        Parameters
        ----------
        depth : numpy.ndarray, shape (H, W)
            Depth in millimetres, 0 = hole.
        intrinsics : Intrinsics, optional
            The camera, for generators that accept it.

        Returns
        -------
        colorized : numpy.ndarray of uint8, shape (H, W, 3)
            The colorized depth, the generator's input.
        records : list of dict
            The generator's SAM-style records (``"segmentation"``, scores...).
        masks : numpy.ndarray of bool, shape (N, H, W)
            The records' masks (:func:`records_to_masks`).
        """
        c = self.config
        colorized = colorize_depth(depth, c.colormap, inverse=c.inverse_depth, percentiles=c.depth_percentiles,
                                   holes_in_range=c.depth_holes_in_range)
        generator = self.backends.proposals
        camera = {"intrinsics": intrinsics} if intrinsics is not None and getattr(generator, "accepts_intrinsics",
                                                                                  False) else {}
        records = generator.generate(colorized, depth_mm=depth, **camera)
        return colorized, records, records_to_masks(records, depth.shape)

    def clean_proposals(self, raw: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """The released code's optional filters, applied before Algorithm 1 as it does.

        ``config.noise_filter_mm`` drops proposals, then ``config.largest_component`` keeps
        the largest component of each; with both off, ``raw`` comes back as it is.

        Parameters
        ----------
        raw : numpy.ndarray of bool, shape (N, H, W)
            The stage-1 proposals.
        depth : numpy.ndarray, shape (H, W)
            Depth in millimetres, 0 = hole.

        Returns
        -------
        numpy.ndarray of bool, shape (M, H, W)
            The proposals left, M <= N.
        """
        c, masks = self.config, raw
        if c.noise_filter_mm is not None:
            masks = masks[depth_noise_filter(masks, depth, c.noise_filter_mm)]
        return largest_component(masks) if c.largest_component else masks

    # -- stage 2 -----------------------------------------------------------------------------
    def background_scores(self, features: PatchFeatures, masks: np.ndarray):
        """Eq. (1)-(5) and the per-mask score, from the descriptor's output.

        Eq. (3) sums the raw softmax attention (``attention * attention_mass``); Eq. (1)
        normalises each row over the patches. Without entropy weighting the Eq. (3) weights
        are 1, and so are Eq. (4)'s unless ``unweighted_scope == "eq3"``.

        Parameters
        ----------
        features : PatchFeatures
            The descriptor's output for the frame.
        masks : numpy.ndarray of bool, shape (M, H, W)
            The masks to score (the independent proposals).

        Returns
        -------
        BackgroundScores
            Entropies, Eq. (3) weights, background patch, similarity, scores (one per mask,
            NaN for a mask with no patch); it unpacks as a tuple.
        """
        c = self.config
        attention = cls_softmax_attention(features.attention, features.attention_mass)
        entropies = attention_entropy(attention)
        weights = entropy_weights(attention)
        eq3_weights = weights if c.entropy_weighting else np.ones(len(entropies))
        eq4_weights = weights if c.entropy_weighting or c.unweighted_scope == "eq3" else eq3_weights
        index = background_patch_index(attention, eq3_weights)
        similarity = background_similarity(features.keys, eq4_weights, index)
        scores = mask_background_scores(masks, similarity, features.grid_shape, features.patch_size,
                                        c.patch_assignment, c.coverage_threshold)
        return BackgroundScores(entropies, eq3_weights, index, similarity, scores)

    # -- frame size ---------------------------------------------------------------------------
    def _working_size(self, rgb, depth, intrinsics):
        """Downscale a frame whose longer side exceeds ``config.max_side`` (RGB: area average;
        depth: nearest, so holes stay holes and no depth is invented across edges)."""
        limit = self.config.max_side
        h, w = depth.shape
        if limit is None or max(h, w) <= limit:
            return rgb, depth, intrinsics
        f = limit / max(h, w)
        size = (max(MIN_IMAGE_SIDE, round(w * f)), max(MIN_IMAGE_SIDE, round(h * f)))
        rgb = cv2.resize(rgb, size, interpolation=cv2.INTER_AREA)
        depth = cv2.resize(depth, size, interpolation=cv2.INTER_NEAREST)
        if intrinsics is not None:
            intrinsics = intrinsics.scaled(size[0] / w, size[1] / h)
        return rgb, depth, intrinsics

    def _progress(self, input_shape, shape):
        """A printer of stage messages for frames beyond the tested size (silent otherwise)."""
        if max(shape) <= MAX_TESTED_SIDE or not self.verbose:
            return lambda message: None
        h, w = input_shape
        print(f"segment: a {w}x{h} frame is above the tested {MAX_TESTED_SIDE} px per side and may take minutes; "
              "PipelineConfig(max_side=1024) downscales it (labels come back at full size)")
        return lambda message: print(f"segment: {message} ...", flush=True)

    # -- stage 3 -----------------------------------------------------------------------------
    def prompts_for(self, masks: np.ndarray) -> tuple[list, np.ndarray | None]:
        """Stage 3's prompts for each mask (Sec. III-E): points, or boxes with ``prompt_type="box"``.

        Parameters
        ----------
        masks : numpy.ndarray of bool, shape (M, H, W)
            The object masks kept by stage 2.

        Returns
        -------
        points : list of numpy.ndarray
            Per mask, ``config.n_points`` (x, y) int64 points inside it (fewer for a tiny mask),
            mask i drawn with ``config.seed + i``; empty for boxes.
        boxes : numpy.ndarray of int64, shape (M, 4), or None
            The masks' boxes (x0, y0, x1, y1) with ``prompt_type="box"``, else None.
        """
        c = self.config
        if c.prompt_type == "box":
            return [], np.array([box_prompt(m) for m in masks], np.int64).reshape(-1, 4)
        points = [sample_point_prompts(m, c.n_points, c.prompt_type, seed=c.seed + i) for i, m in enumerate(masks)]
        return points, None

    def refine(self, rgb: np.ndarray, kept: np.ndarray) -> tuple[list, np.ndarray | None, np.ndarray]:
        """Stage 3 (Sec. III-E): the prompted segmenter's masks for the kept proposals.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image the segmenter sees.
        kept : numpy.ndarray of bool, shape (M, H, W)
            The object masks kept by stage 2.

        Returns
        -------
        points, boxes
            The prompts (:meth:`prompts_for`); ``[]`` and None without point prompts.
        final : numpy.ndarray of bool, shape (M, H, W)
            The prompted masks; ``kept`` itself with ``point_prompts=False`` or no mask kept.
        """
        if not (self.config.point_prompts and len(kept)):
            return [], None, kept
        points, boxes = self.prompts_for(kept)
        self.backends.segmenter.set_image(rgb)
        return points, boxes, self.backends.segmenter.segment(points=points or None, boxes=boxes, proposals=kept)

    def segment(self, rgb, depth, intrinsics=None) -> SegmentationResult:
        """Run one RGB-D frame through the three stages; returns every intermediate.

        Frames above 2048 px per side print their progress; ``config.max_side`` downscales them.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image.
        depth : numpy.ndarray, shape (H, W)
            Depth in millimetres, 0 = hole (16-bit or float; 8-bit depth, depth in metres
            and sides under 32 pixels are refused with the fix).
        intrinsics : Intrinsics or array_like, optional
            The camera (``zisvfm_lite.Intrinsics``, a 3x3 K, (fx, fy, cx, cy) or None for the
            defaults), passed to the proposal generator.

        Returns
        -------
        SegmentationResult
            Every intermediate of the three stages; ``labels`` (H, W) at the input size.

        Raises
        ------
        ValueError
            If ``rgb``, ``depth`` or ``intrinsics`` is malformed, or their sizes differ.
        """
        rgb = as_rgb_image(rgb, "rgb")
        depth = as_metric_depth(depth, "depth", np.float64)
        intrinsics = None if intrinsics is None else as_intrinsics(intrinsics)
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"depth: expected the RGB image's size {rgb.shape[:2]}, got {depth.shape}")
        input_shape = check_image_size(depth.shape, "rgb")
        rgb, depth, intrinsics = self._working_size(rgb, depth, intrinsics)
        say = self._progress(input_shape, depth.shape)
        c, timings = self.config, {}
        say("stage 1/3: proposals on the colorized depth")
        with _timed(timings, "stage1_proposals"):
            colorized, records, raw = self.propose(depth, intrinsics)
        with _timed(timings, "algorithm1"):
            filtered = self.clean_proposals(raw, depth)
            independent = make_masks_independent(filtered, c.iou_threshold, c.max_combination)
        say(f"stage 2/3: background removal of {len(independent)} proposals")
        with _timed(timings, "stage2_descriptor"):
            features = self.backends.descriptor.describe(rgb)
        with _timed(timings, "stage2_scoring"):
            entropies, weights, index, similarity, scores = self.background_scores(features, independent)
            kept, keep = remove_background_masks(independent, scores, c.tau)
        with _timed(timings, "stage3_prompts"):
            if c.point_prompts and len(kept):
                say(f"stage 3/3: prompted masks for {len(kept)} objects")
            points, boxes, final = self.refine(rgb, kept)
            # back at the input size (an identity when not downscaled), nearest neighbour
            labels = cv2.resize(masks_to_labels(final), input_shape[::-1], interpolation=cv2.INTER_NEAREST)
        timings["total"] = sum(timings.values())
        return SegmentationResult(
            backend=self.backends.label(), is_standin=self.is_standin, colorized_depth=colorized,
            proposal_records=records, raw_proposals=raw, filtered_proposals=filtered, independent_proposals=independent,
            features=features, entropies=entropies, weights=weights, background_patch=index, similarity=similarity,
            scores=scores, keep=keep, kept_proposals=kept, point_prompts=points, box_prompts=boxes,
            final_masks=np.asarray(final, bool), labels=labels, timings=timings)


@contextmanager
def _timed(timings: dict, key: str):
    """Store the seconds the ``with`` block takes under ``timings[key]``."""
    start = time.perf_counter()
    yield
    timings[key] = time.perf_counter() - start


def records_to_masks(records: list, image_shape: tuple[int, int]) -> np.ndarray:
    """Stack the ``segmentation`` of SAM-style records into (N, H, W) bool (N may be 0).

    Parameters
    ----------
    records : list of dict
        SAM-style records, each with a ``"segmentation"`` (H, W) mask.
    image_shape : tuple of int
        ``(H, W)``, the size every mask must have (and that of an empty stack).

    Returns
    -------
    numpy.ndarray of bool, shape (N, H, W)
        The masks, in the records' order.

    Raises
    ------
    ValueError
        If the masks are not of size ``image_shape``.
    """
    if not records:
        return np.zeros((0,) + tuple(image_shape), bool)
    masks = np.stack([np.asarray(r["segmentation"], bool) for r in records])
    if masks.shape[1:] != tuple(image_shape):
        raise ValueError(f"records: expected masks of size {tuple(image_shape)}, got {masks.shape[1:]}")
    return masks
