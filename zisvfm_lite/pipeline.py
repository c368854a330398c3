"""ZISVFM end to end: stage 1 (proposals on colorized depth + Algorithm 1), stage 2 (background
removal with ViT attention and keys) and stage 3 (point-prompted masks on RGB), Sec. III-B."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from dataclasses import dataclass, field

import numpy as np

from .algorithms.background import (PATCH_ASSIGNMENTS, attention_entropy, background_patch_index,
                                    background_similarity, entropy_weights, mask_background_scores,
                                    remove_background_masks)
from .algorithms.depth_colormap import colorize_depth
from .algorithms.independent_masks import make_masks_independent
from .algorithms.label_maps import depth_noise_filter, largest_component, masks_to_labels
from .algorithms.prompts import box_prompt, sample_point_prompts
from .models.interfaces import Backends, PatchFeatures
from .validation import as_depth_image, as_rgb_image, check_positive_int, check_probability

BACKENDS = ("auto", "foundation", "standin")
PROMPT_TYPES = ("kmedoids", "random", "box")


@dataclass
class PipelineConfig:
    """Every setting of ZISVFM; the defaults are the paper's (Sec. IV-A).

    backend: "foundation" (SAM + DINOv2 from official checkpoints), "standin" (the
        weight-free teaching stand-ins) or "auto" (foundation when its checkpoints are
        present, stand-in otherwise; the choice is printed).
    sam_model_type / dinov2_variant: "vit_h" and "vitb14_reg" in the paper.
    amg_settings: overrides of SAM's automatic mask generator settings (the paper's are in
        ``zisvfm_lite.models.sam.PAPER_AMG_SETTINGS``).
    colormap / inverse_depth: "viridis" on depth (paper); the released code uses
        "inferno" on inverse depth.
    iou_threshold, max_combination: theta = 0.8 and k_max = 3 of Algorithm 1.
    tau: background similarity threshold (0.47); entropy_weighting: Eq. (2) on, or all
        heads weighted 1 (Table IV "w/o").
    patch_assignment: "pixel" (paper) or "majority" (released code, with coverage_threshold).
    point_prompts: False gives "ZISVFM-" (no stage 3). prompt_type: "kmedoids" (cluster
        centres, paper), "random" or "box" (Table V); n_points: 3.
    largest_component / noise_filter_mm: the released code's extra filters (off by
        default; the released values are True and 200 mm).
    """

    backend: str = "auto"
    sam_model_type: str = "vit_h"
    dinov2_variant: str = "vitb14_reg"
    sam_checkpoint: str | None = None
    dinov2_checkpoint: str | None = None
    device: str | None = None
    amg_settings: dict = field(default_factory=dict)
    standin_options: dict = field(default_factory=dict)
    colormap: str = "viridis"
    inverse_depth: bool = False
    iou_threshold: float = 0.8
    max_combination: int = 3
    tau: float = 0.47
    entropy_weighting: bool = True
    patch_size: int = 14
    patch_assignment: str = "pixel"
    coverage_threshold: float = 0.4
    point_prompts: bool = True
    prompt_type: str = "kmedoids"
    n_points: int = 3
    largest_component: bool = False
    noise_filter_mm: float | None = None
    seed: int = 0

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: expected one of {BACKENDS}, got {self.backend!r}")
        if self.prompt_type not in PROMPT_TYPES:
            raise ValueError(f"prompt_type: expected one of {PROMPT_TYPES}, got {self.prompt_type!r}")
        if self.patch_assignment not in PATCH_ASSIGNMENTS:
            raise ValueError(f"patch_assignment: expected one of {PATCH_ASSIGNMENTS}, got {self.patch_assignment!r}")
        check_probability(self.iou_threshold, "iou_threshold")
        check_probability(self.coverage_threshold, "coverage_threshold")
        check_positive_int(self.max_combination, "max_combination")
        check_positive_int(self.n_points, "n_points")
        check_positive_int(self.patch_size, "patch_size")
        if not np.isfinite(self.tau):
            raise ValueError(f"tau: expected a finite number, got {self.tau}")

    @classmethod
    def released(cls, **overrides) -> "PipelineConfig":
        """The authors' released code's behaviour instead of the paper's text."""
        settings = dict(colormap="inferno", inverse_depth=True, patch_assignment="majority",
                        largest_component=True, noise_filter_mm=200.0)
        settings.update(overrides)
        return cls(**settings)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    def hash(self, exclude: tuple[str, ...] = ("device",)) -> str:
        """A short stable hash of the settings that change results (the device does not)."""
        data = {k: v for k, v in self.to_dict().items() if k not in exclude}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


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
        return {"raw": len(self.raw_proposals), "independent": len(self.independent_proposals),
                "kept": len(self.kept_proposals), "final": int(len(np.unique(self.labels)) - 1)}


def resolve_backends(config: PipelineConfig, sam=None, dinov2=None, verbose: bool = True) -> Backends:
    """Build the three model roles that ``config.backend`` asks for (models injected win)."""
    backend = config.backend
    if backend == "auto":
        if sam is not None or dinov2 is not None:
            backend = "foundation"
        else:
            from .models.checkpoints import checkpoints_available

            found = checkpoints_available(config.sam_model_type, config.dinov2_variant,
                                          sam_checkpoint=config.sam_checkpoint,
                                          dinov2_checkpoint=config.dinov2_checkpoint)
            backend = "foundation" if found else "standin"
            if verbose:
                print(f"backend='auto' chose {backend!r}: checkpoints for SAM {config.sam_model_type} and "
                      f"DINOv2 {config.dinov2_variant} are {'present' if found else 'not present'}")
    if backend == "standin":
        from .standins import build_standin_backends

        return build_standin_backends(seed=config.seed, **config.standin_options)
    from .models.foundation import build_foundation_backends

    return build_foundation_backends(sam_type=config.sam_model_type, dinov2_variant=config.dinov2_variant,
                                     sam_checkpoint=config.sam_checkpoint, dinov2_checkpoint=config.dinov2_checkpoint,
                                     device=config.device, amg_settings=config.amg_settings or None,
                                     sam=sam, dinov2=dinov2)


class ZISVFM:
    """The method of the paper: ``ZISVFM(config).segment(rgb, depth)``.

    ``backends`` (a :class:`~zisvfm_lite.models.interfaces.Backends`) or ``sam``/``dinov2``
    (a ``segment_anything`` ``Sam`` and a timm ViT) may be injected instead of loading
    checkpoints; otherwise ``config.backend`` decides.
    """

    def __init__(self, config: PipelineConfig | None = None, *, backends: Backends | None = None,
                 sam=None, dinov2=None, verbose: bool = True, **overrides):
        if config is None:
            config = PipelineConfig(**overrides)
        elif overrides:
            config = dataclasses.replace(config, **overrides)
        self.config = config
        self.backends = backends if backends is not None else resolve_backends(config, sam, dinov2, verbose)
        if verbose:
            print(self.backends.describe())

    @property
    def is_standin(self) -> bool:
        return self.backends.is_standin

    # -- stage 1 -----------------------------------------------------------------------------
    def propose(self, depth: np.ndarray) -> tuple[np.ndarray, list, np.ndarray]:
        """Colorize the depth (Sec. III-C-1) and run the proposal generator (Sec. III-C-2)."""
        c = self.config
        colorized = colorize_depth(depth, c.colormap, inverse=c.inverse_depth)
        records = self.backends.proposals.generate(colorized, depth_mm=depth)
        return colorized, records, records_to_masks(records, depth.shape)

    def clean_proposals(self, raw: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """The released code's optional filters, applied before Algorithm 1 as it does."""
        c = self.config
        masks = raw
        if c.noise_filter_mm is not None and len(masks):
            masks = masks[depth_noise_filter(masks, depth, c.noise_filter_mm)]
        if c.largest_component and len(masks):
            masks = largest_component(masks)
        return masks

    # -- stage 2 -----------------------------------------------------------------------------
    def background_scores(self, features: PatchFeatures, masks: np.ndarray):
        """Eq. (1)-(5) and the per-mask score, from the descriptor's output."""
        c = self.config
        entropies = attention_entropy(features.attention)
        weights = entropy_weights(features.attention) if c.entropy_weighting else np.ones(len(entropies))
        index = background_patch_index(features.attention, weights)
        similarity = background_similarity(features.keys, weights, index)
        scores = mask_background_scores(masks, similarity, features.grid_shape, features.patch_size,
                                        c.patch_assignment, c.coverage_threshold)
        return entropies, weights, index, similarity, scores

    # -- stage 3 -----------------------------------------------------------------------------
    def prompts_for(self, masks: np.ndarray) -> tuple[list, np.ndarray | None]:
        c = self.config
        if c.prompt_type == "box":
            boxes = np.stack([box_prompt(m) for m in masks]) if len(masks) else np.zeros((0, 4), np.int64)
            return [], boxes
        points = [sample_point_prompts(m, c.n_points, c.prompt_type, seed=c.seed + i) for i, m in enumerate(masks)]
        return points, None

    def segment(self, rgb, depth) -> SegmentationResult:
        """Run one RGB-D frame through the three stages; returns every intermediate."""
        rgb = as_rgb_image(rgb, "rgb")
        depth = as_depth_image(depth, "depth")
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"depth: expected the RGB image's size {rgb.shape[:2]}, got {depth.shape}")
        c = self.config
        timings = {}
        t = time.perf_counter()
        colorized, records, raw = self.propose(depth)
        timings["stage1_proposals"] = time.perf_counter() - t

        t = time.perf_counter()
        filtered = self.clean_proposals(raw, depth)
        independent = make_masks_independent(filtered, c.iou_threshold, c.max_combination)
        timings["algorithm1"] = time.perf_counter() - t

        t = time.perf_counter()
        features = self.backends.descriptor.describe(rgb)
        timings["stage2_descriptor"] = time.perf_counter() - t
        t = time.perf_counter()
        entropies, weights, index, similarity, scores = self.background_scores(features, independent)
        kept, keep = remove_background_masks(independent, scores, c.tau)
        timings["stage2_scoring"] = time.perf_counter() - t

        t = time.perf_counter()
        points, boxes = [], None
        final = kept
        if c.point_prompts and len(kept):
            points, boxes = self.prompts_for(kept)
            self.backends.segmenter.set_image(rgb)
            final = self.backends.segmenter.segment(points=points or None, boxes=boxes, proposals=kept)
        labels = masks_to_labels(final)
        timings["stage3_prompts"] = time.perf_counter() - t
        timings["total"] = sum(timings.values())
        return SegmentationResult(
            backend=self.backends.describe(), is_standin=self.is_standin, colorized_depth=colorized,
            proposal_records=records, raw_proposals=raw, filtered_proposals=filtered,
            independent_proposals=independent, features=features, entropies=entropies, weights=weights,
            background_patch=index, similarity=similarity, scores=scores, keep=keep, kept_proposals=kept,
            point_prompts=points, box_prompts=boxes, final_masks=np.asarray(final, bool), labels=labels,
            timings=timings)


def records_to_masks(records: list, image_shape: tuple[int, int]) -> np.ndarray:
    """Stack the ``segmentation`` of SAM-style records into (N, H, W) bool (N may be 0)."""
    if not records:
        return np.zeros((0,) + tuple(image_shape), bool)
    masks = np.stack([np.asarray(r["segmentation"], bool) for r in records])
    if masks.shape[1:] != tuple(image_shape):
        raise ValueError(f"records: expected masks of size {tuple(image_shape)}, got {masks.shape[1:]}")
    return masks
