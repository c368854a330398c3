"""ZISVFM end to end: stage 1 (proposals on colorized depth + Algorithm 1), stage 2 (background
removal with ViT attention and keys) and stage 3 (point-prompted masks on RGB), Sec. III-B."""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import time
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from .algorithms.background import (PATCH_ASSIGNMENTS, attention_entropy, background_patch_index,
                                    background_similarity, cls_softmax_attention, entropy_weights,
                                    mask_background_scores, remove_background_masks)
from .algorithms.depth_colormap import colorize_depth
from .algorithms.independent_masks import make_masks_independent
from .algorithms.label_maps import depth_noise_filter, largest_component, masks_to_labels
from .algorithms.prompts import box_prompt, sample_point_prompts
from .constants import (ALGORITHM1_K_MAX, ALGORITHM1_THETA, COVERAGE_THRESHOLD, N_POINTS, PAPER_DINOV2_VARIANT,
                        PAPER_PROMPT, PAPER_SAM_MODEL, PAPER_TAU,
                        PATCH_SIZE, RELEASED_NOISE_FILTER_MM)
from .models.interfaces import Backends, PatchFeatures
from .validation import (MAX_TESTED_SIDE, MIN_IMAGE_SIDE, as_metric_depth, as_rgb_image, check_amg_settings,
                         check_bool, check_choice, check_image_size, check_int, check_number, check_positive_int,
                         check_probability)

BACKENDS = ("auto", "foundation", "standin")
PROMPT_TYPES = ("kmedoids", "random", "box")
AMG_IMPLS = ("fast", "official")  # as zisvfm_lite.models.sam.AMG_IMPLS (not imported: keeps torch out)
#: as zisvfm_lite.models.dinov2.POS_EMBED_INTERPOLATIONS (not imported: keeps torch out)
DINOV2_INTERPOLATIONS = ("official", "released", "timm")
#: What Table IV's "w/o" (entropy_weighting=False) drops: the weights of Eq. (3) and Eq. (4),
#: or those of Eq. (3) only (the released code's ``use_entropy_weights`` flag).
UNWEIGHTED_SCOPES = ("eq3_eq4", "eq3")


@dataclass
class PipelineConfig:
    """Every setting of ZISVFM; the defaults are the paper's (Sec. IV-A).

    backend: "foundation" (SAM + DINOv2 from official checkpoints), "standin" (the
        weight-free teaching stand-ins) or "auto" (foundation when its checkpoints are
        present, stand-in otherwise; the choice is printed).
    sam_model_type / dinov2_variant: "vit_h" and "vitb14_reg" in the paper.
    amg_settings: overrides of SAM's automatic mask generator settings (the paper's are in
        ``zisvfm_lite.models.sam.PAPER_AMG_SETTINGS``).
    amg_impl: "fast" (the kit's exact rewrite of the generator, default) or "official"
        (segment-anything's ``SamAutomaticMaskGenerator``); the records are the same, so it
        is left out of ``hash()``.
    colormap / inverse_depth: "viridis" on depth (paper); the released code uses
        "inferno" on 1 / (depth + 1e-6).
    depth_percentiles / depth_holes_in_range: the paper says only "viridis". The kit's own
        default normalises between the 1st and 99th percentile of the valid pixels and
        paints holes black, outside the colormap; the released code uses the plain min-max
        (None) over all pixels with holes counted as 0 inside the range (True).
    iou_threshold, max_combination: theta = 0.8 and k_max = 3 of Algorithm 1.
    dinov2_interpolation: how DINOv2's 37 x 37 position table is resampled to the frame's
        patch grid: "official" (default: as the official hub model of the variant does;
        the paper ran DINOv2), "released" (the authors' own ViT in the released code: no
        anti-aliasing, offset 0.1, for every variant) or "timm" (timm's own resampling).
    tau: background similarity threshold (0.47); entropy_weighting: Eq. (2) on, or the
        heads weighted 1 (Table IV "w/o"). Eq. (1)'s entropy is taken, as in the released
        code, on each head's CLS-to-patch attention normalised over the patches (with its
        epsilon 1e-10); Eq. (3) sums the raw softmax values (CLS/register share included).
    unweighted_scope: what "w/o" drops: "eq3_eq4" (default, the paper's reading: no
        weights in Eq. (3) nor Eq. (4)) or "eq3" (the released flag ``use_entropy_weights``:
        Eq. (3) unweighted, Eq. (4)'s features still weighted).
    patch_assignment: "majority" (default, the released code: each patch goes to the mask
        covering most of it, if more than coverage_threshold = 0.4, and a mask scores the
        mean over its patches) or "pixel" (another reading of the paper's "scores of the
        image patches of masks": the mean over the mask's pixels of their patch's score).
    point_prompts: False gives "ZISVFM-" (no stage 3). prompt_type: "kmedoids" (cluster
        centres, paper), "random" or "box" (Table V); n_points: 3.
    largest_component / noise_filter_mm: the released code's extra filters (off by
        default; the released values are True and 200 mm).
    comparison_area_rule: Table I's rule, "both methods designated all predicted masks
        smaller than 500 pixels as background, and also ... more than 80 %": True (default)
        applies it to ZISVFM's label maps in the reproduction runner as to the SAM
        baselines'; False scores ZISVFM's labels as the pipeline returns them.
    Every difference from the released code in the depth colouring and in stage 2 is one
    of these fields, documented beside the paper's reading; ``PipelineConfig.released()``
    sets them to the released code's values (comparison_area_rule is evaluation, which the
    released code does not contain, so it is left as it is).
    max_side: None (frames run at their own size) or a number of pixels: a frame whose
        longer side exceeds it is downscaled for the three stages and its labels are
        upscaled back (nearest neighbour) to the input size.
    Every field is checked here (type and range), so a typo fails at construction, not
    frames later; depth is always in millimetres (0 = hole) wherever it enters.
    """

    backend: str = "auto"
    sam_model_type: str = PAPER_SAM_MODEL
    dinov2_variant: str = PAPER_DINOV2_VARIANT
    sam_checkpoint: str | None = None
    dinov2_checkpoint: str | None = None
    device: str | None = None
    amg_settings: dict = field(default_factory=dict)
    amg_impl: str = "fast"
    standin_options: dict = field(default_factory=dict)
    colormap: str = "viridis"
    inverse_depth: bool = False
    depth_percentiles: tuple[float, float] | None = (1.0, 99.0)
    depth_holes_in_range: bool = False
    dinov2_interpolation: str = "official"
    iou_threshold: float = ALGORITHM1_THETA
    max_combination: int = ALGORITHM1_K_MAX
    tau: float = PAPER_TAU
    entropy_weighting: bool = True
    unweighted_scope: str = "eq3_eq4"
    patch_size: int = PATCH_SIZE
    patch_assignment: str = "majority"
    coverage_threshold: float = COVERAGE_THRESHOLD
    point_prompts: bool = True
    prompt_type: str = PAPER_PROMPT
    n_points: int = N_POINTS
    largest_component: bool = False
    noise_filter_mm: float | None = None
    comparison_area_rule: bool = True
    seed: int = 0
    max_side: int | None = None

    def __post_init__(self):
        if self.backend not in BACKENDS:
            raise ValueError(f"backend: expected one of {BACKENDS}, got {self.backend!r}")
        if self.prompt_type not in PROMPT_TYPES:
            raise ValueError(f"prompt_type: expected one of {PROMPT_TYPES}, got {self.prompt_type!r}")
        check_choice(self.amg_impl, "amg_impl", AMG_IMPLS)
        if self.patch_assignment not in PATCH_ASSIGNMENTS:
            raise ValueError(f"patch_assignment: expected one of {PATCH_ASSIGNMENTS}, got {self.patch_assignment!r}")
        check_probability(self.iou_threshold, "iou_threshold")
        check_probability(self.coverage_threshold, "coverage_threshold")
        check_positive_int(self.max_combination, "max_combination")
        check_positive_int(self.n_points, "n_points")
        check_positive_int(self.patch_size, "patch_size")
        _check_config_values(self)

    @classmethod
    def released(cls, **overrides) -> "PipelineConfig":
        """The authors' released code's behaviour instead of the paper's text.

        Yinmlmaoliang/zisvfm: inferno on 1 / (d + 1e-6) with the plain min-max over all
        pixels (holes as 0), its own ViT's position resampling, Table IV's flag on Eq. (3)
        only, the per-patch mask scores, the largest component and the 200 mm noise filter.
        """
        settings = dict(colormap="inferno", inverse_depth=True, depth_percentiles=None, depth_holes_in_range=True,
                        dinov2_interpolation="released", unweighted_scope="eq3", patch_assignment="majority",
                        largest_component=True, noise_filter_mm=RELEASED_NOISE_FILTER_MM)
        settings.update(overrides)
        return cls(**settings)

    def to_dict(self) -> dict:
        data = dataclasses.asdict(self)
        for key in _OMITTED_WHEN_NONE:  # newer fields: absent at their default, so older hashes still hold
            if data[key] is None:
                del data[key]
        if data["amg_impl"] == "fast":  # added later too: absent at its default, so stored runs still match
            del data["amg_impl"]
        return data

    def hash(self, exclude: tuple[str, ...] = ("device", "amg_impl")) -> str:
        """A short stable hash of the settings that change results (the device and amg_impl do not)."""
        data = {k: v for k, v in self.to_dict().items() if k not in exclude}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


#: Fields added after runs were first recorded; left out of ``to_dict`` (and the hash) when None.
_OMITTED_WHEN_NONE = ("max_side",)


def _check_config_values(c: PipelineConfig) -> None:
    """Types and ranges of every PipelineConfig field not checked in ``__post_init__`` itself."""
    from .models.checkpoints import DINOV2_VARIANTS, SAM_CHECKPOINTS

    from .models.newer_checkpoints import is_sam2_type, newer_specs  # SAM 2.1 / DINOv3 (issue 15)

    check_choice(c.sam_model_type, "sam_model_type", (*SAM_CHECKPOINTS, *newer_specs("sam")))
    check_choice(c.dinov2_variant, "dinov2_variant", (*DINOV2_VARIANTS, *newer_specs("dinov2")))
    for name in ("sam_checkpoint", "dinov2_checkpoint"):
        if getattr(c, name) is not None and not isinstance(getattr(c, name), (str, os.PathLike)):
            raise TypeError(f"{name}: expected a file path or None, got {type(getattr(c, name)).__name__}")
    if c.device is not None and not isinstance(c.device, str) and not hasattr(c.device, "type"):
        raise TypeError(f"device: expected None, 'cpu', 'cuda' or a torch.device, got {c.device!r}")
    if not isinstance(c.standin_options, dict):
        raise TypeError(f"standin_options: expected a dict, got {type(c.standin_options).__name__}")
    if c.amg_settings:
        from .models.sam import PAPER_AMG_SETTINGS, amg_accepted_settings

        if is_sam2_type(c.sam_model_type):  # SAM 2.1's generator takes three more settings
            from .models.sam2 import sam2_accepted_settings as amg_accepted_settings
        check_amg_settings(c.amg_settings, {**amg_accepted_settings(), **PAPER_AMG_SETTINGS})
    elif not isinstance(c.amg_settings, dict):
        raise TypeError(f"amg_settings: expected a dict, got {type(c.amg_settings).__name__}")
    import matplotlib

    if not isinstance(c.colormap, str) or c.colormap not in matplotlib.colormaps:
        raise ValueError(f"colormap: expected a matplotlib colormap name such as 'viridis' (paper) or 'inferno' "
                         f"(released code), got {c.colormap!r}")
    for name in ("inverse_depth", "entropy_weighting", "point_prompts", "largest_component",
                 "depth_holes_in_range", "comparison_area_rule"):
        check_bool(getattr(c, name), name)
    check_choice(c.dinov2_interpolation, "dinov2_interpolation", DINOV2_INTERPOLATIONS)
    check_choice(c.unweighted_scope, "unweighted_scope", UNWEIGHTED_SCOPES)
    _check_depth_percentiles(c.depth_percentiles)
    # Stage-2 scores are cosine similarities in [-1, 1]; up to +-2 keeps / drops every mask whatever the rounding.
    check_number(c.tau, "tau", -2.0, 2.0, hint=f" (a cosine-similarity threshold; paper {PAPER_TAU})")
    if c.noise_filter_mm is not None:
        hint = f" (millimetres; None = off, released code: {RELEASED_NOISE_FILTER_MM:g})"
        if check_number(c.noise_filter_mm, "noise_filter_mm", 0.0, hint=hint) == 0:
            raise ValueError(f"noise_filter_mm: expected a distance > 0{hint}, got {c.noise_filter_mm!r}")
    check_int(c.seed, "seed", 0)
    if c.max_side is not None:
        check_int(c.max_side, "max_side", MIN_IMAGE_SIDE, hint=" pixels, or None (no downscaling)")


def _check_depth_percentiles(value) -> None:
    if value is None:
        return
    try:
        low, high = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"depth_percentiles: expected None or (low, high) percentiles, got {value!r}") from None
    if not (0.0 <= low < high <= 100.0):
        raise ValueError(f"depth_percentiles: expected 0 <= low < high <= 100 (kit default (1, 99), released "
                         f"code None), got {value!r}")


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

    backends = build_foundation_backends(sam_type=config.sam_model_type, dinov2_variant=config.dinov2_variant,
                                         sam_checkpoint=config.sam_checkpoint,
                                         dinov2_checkpoint=config.dinov2_checkpoint, device=config.device,
                                         amg_settings=config.amg_settings or None, sam=sam, dinov2=dinov2,
                                         amg_impl=config.amg_impl)
    if hasattr(backends.descriptor, "pos_embed_interpolation"):  # the DINOv2 descriptor
        backends.descriptor.pos_embed_interpolation = config.dinov2_interpolation
    return backends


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
        self.verbose = verbose
        self.backends = backends if backends is not None else resolve_backends(config, sam, dinov2, verbose)
        if verbose:
            print(self.backends.describe())

    @property
    def is_standin(self) -> bool:
        return self.backends.is_standin

    # -- stage 1 -----------------------------------------------------------------------------
    def propose(self, depth: np.ndarray, intrinsics=None) -> tuple[np.ndarray, list, np.ndarray]:
        """Colorize the depth (millimetres, 0 = hole; Sec. III-C-1) and run the proposal generator (Sec. III-C-2).

        ``intrinsics`` reach generators that use the camera (``accepts_intrinsics``, the
        stand-in); SAM sees only the colorized image."""
        c = self.config
        colorized = colorize_depth(depth, c.colormap, inverse=c.inverse_depth, percentiles=c.depth_percentiles,
                                   holes_in_range=c.depth_holes_in_range)
        generator = self.backends.proposals
        if intrinsics is not None and getattr(generator, "accepts_intrinsics", False):
            records = generator.generate(colorized, depth_mm=depth, intrinsics=intrinsics)
        else:
            records = generator.generate(colorized, depth_mm=depth)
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
        """Eq. (1)-(5) and the per-mask score, from the descriptor's output.

        Eq. (3) sums the raw softmax attention (``attention * attention_mass``); Eq. (1)
        normalises each row over the patches. Without entropy weighting the Eq. (3) weights
        are 1, and so are Eq. (4)'s unless ``unweighted_scope == "eq3"``. Returns
        a :class:`BackgroundScores` (entropies, Eq. (3) weights, background patch, similarity,
        scores), which unpacks as a tuple.
        """
        c = self.config
        attention = cls_softmax_attention(features.attention, features.attention_mass)
        entropies = attention_entropy(attention)
        weights = entropy_weights(attention)
        eq3_weights = weights if c.entropy_weighting else np.ones(len(entropies))
        eq4_weights = weights if c.entropy_weighting or c.unweighted_scope == "eq3" else eq3_weights
        index = background_patch_index(attention, eq3_weights)
        similarity = background_similarity(features.keys, eq4_weights, index)
        weights = eq3_weights
        scores = mask_background_scores(masks, similarity, features.grid_shape, features.patch_size,
                                        c.patch_assignment, c.coverage_threshold)
        return BackgroundScores(entropies, weights, index, similarity, scores)

    # -- frame size ---------------------------------------------------------------------------
    def _working_size(self, rgb, depth, intrinsics):
        """Downscale a frame whose longer side exceeds ``config.max_side`` (RGB: area average;
        depth: nearest, so holes stay holes and no depth is invented across edges)."""
        limit = self.config.max_side
        h, w = depth.shape
        if limit is None or max(h, w) <= limit:
            return rgb, depth, intrinsics
        import cv2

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
        c = self.config
        if c.prompt_type == "box":
            boxes = np.stack([box_prompt(m) for m in masks]) if len(masks) else np.zeros((0, 4), np.int64)
            return [], boxes
        points = [sample_point_prompts(m, c.n_points, c.prompt_type, seed=c.seed + i) for i, m in enumerate(masks)]
        return points, None

    def segment(self, rgb, depth, intrinsics=None) -> SegmentationResult:
        """Run one RGB-D frame through the three stages; returns every intermediate.

        rgb: (H, W, 3) uint8. depth: (H, W) in millimetres, 0 = hole (16-bit or float;
        8-bit depth, depth in metres and sides under 32 pixels are refused with the fix).
        Frames above 2048 px per side print their progress; ``config.max_side`` downscales
        them, and ``labels`` always come back at the input size.

        intrinsics: the camera (``zisvfm_lite.scenes.Intrinsics``, a 3x3 K,
        (fx, fy, cx, cy) or None for the defaults), passed to the proposal generator."""
        rgb = as_rgb_image(rgb, "rgb")
        depth = as_metric_depth(depth, "depth", np.float64)  # millimetres, 0 = hole
        if intrinsics is not None:
            from .scenes.scene import _as_intrinsics

            try:
                intrinsics = _as_intrinsics(intrinsics)
            except (TypeError, ValueError) as exc:
                raise ValueError(f"intrinsics: expected an Intrinsics, a 3x3 matrix K, (fx, fy, cx, cy) or None, "
                                 f"got {intrinsics!r} ({exc})") from exc
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"depth: expected the RGB image's size {rgb.shape[:2]}, got {depth.shape}")
        input_shape = check_image_size(depth.shape, "rgb")
        rgb, depth, intrinsics = self._working_size(rgb, depth, intrinsics)
        say = self._progress(input_shape, depth.shape)
        c = self.config
        timings = {}
        t = time.perf_counter()
        say("stage 1/3: proposals on the colorized depth")
        colorized, records, raw = self.propose(depth, intrinsics)
        timings["stage1_proposals"] = time.perf_counter() - t

        t = time.perf_counter()
        filtered = self.clean_proposals(raw, depth)
        independent = make_masks_independent(filtered, c.iou_threshold, c.max_combination)
        timings["algorithm1"] = time.perf_counter() - t

        t = time.perf_counter()
        say(f"stage 2/3: background removal of {len(independent)} proposals")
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
            say(f"stage 3/3: prompted masks for {len(kept)} objects")
            points, boxes = self.prompts_for(kept)
            self.backends.segmenter.set_image(rgb)
            final = self.backends.segmenter.segment(points=points or None, boxes=boxes, proposals=kept)
        labels = _to_input_size(masks_to_labels(final), input_shape)
        timings["stage3_prompts"] = time.perf_counter() - t
        timings["total"] = sum(timings.values())
        return SegmentationResult(
            backend=self.backends.describe(), is_standin=self.is_standin, colorized_depth=colorized,
            proposal_records=records, raw_proposals=raw, filtered_proposals=filtered,
            independent_proposals=independent, features=features, entropies=entropies, weights=weights,
            background_patch=index, similarity=similarity, scores=scores, keep=keep, kept_proposals=kept,
            point_prompts=points, box_prompts=boxes, final_masks=np.asarray(final, bool), labels=labels,
            timings=timings)


def _to_input_size(labels: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Labels of a downscaled frame (``max_side``) back at the input size, nearest neighbour."""
    if labels.shape == tuple(shape):
        return labels
    import cv2

    return cv2.resize(labels.astype(np.int32), (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)


def records_to_masks(records: list, image_shape: tuple[int, int]) -> np.ndarray:
    """Stack the ``segmentation`` of SAM-style records into (N, H, W) bool (N may be 0)."""
    if not records:
        return np.zeros((0,) + tuple(image_shape), bool)
    masks = np.stack([np.asarray(r["segmentation"], bool) for r in records])
    if masks.shape[1:] != tuple(image_shape):
        raise ValueError(f"records: expected masks of size {tuple(image_shape)}, got {masks.shape[1:]}")
    return masks
