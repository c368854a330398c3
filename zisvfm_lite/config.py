"""The pipeline's settings: :class:`PipelineConfig`, every default from :mod:`zisvfm_lite.constants`.

``ZISVFM(config)`` (:mod:`zisvfm_lite.pipeline`) runs with them; a run folder stores
:meth:`PipelineConfig.to_dict` and refuses to continue under another :meth:`PipelineConfig.hash`.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
from dataclasses import dataclass, field

from .algorithms.background import PATCH_ASSIGNMENTS
from .constants import (ALGORITHM1_K_MAX, ALGORITHM1_THETA, COVERAGE_THRESHOLD, DINOV2_MODELS, DINOV3_MODELS,
                        N_POINTS, PAPER_AMG_SETTINGS, PAPER_PROMPT, PAPER_SAM_MODEL, PAPER_TAU, PAPER_VIT_MODEL,
                        RELEASED_NOISE_FILTER_MM, SAM2_MODELS, SAM2_PAPER_AMG_SETTINGS, SAM_V1_MODELS)
from .validation import (MIN_IMAGE_SIDE, check_amg_settings, check_bool, check_choice, check_int, check_number,
                         check_percentiles)

BACKENDS = ("auto", "foundation", "standin")
#: The depth colourings' colormaps: the paper's (Sec. III-C-1) and the released code's.
COLORMAPS = ("viridis", "inferno")
PROMPT_TYPES = ("kmedoids", "random", "box")
#: Stage 1's generator for SAM v1: the kit's exact fast rewrite, or segment-anything's own.
AMG_IMPLS = ("fast", "official")
#: How DINOv2's position table is resampled to the frame (:mod:`zisvfm_lite.models.dinov2`).
DINOV2_INTERPOLATIONS = ("released", "official")
#: What Table IV's "w/o" (entropy_weighting=False) drops: the weights of Eq. (3) and Eq. (4),
#: or those of Eq. (3) only (the released code's ``use_entropy_weights`` flag).
UNWEIGHTED_SCOPES = ("eq3_eq4", "eq3")


@dataclass
class PipelineConfig:
    """Every setting of ZISVFM; the defaults are the paper's (Sec. IV-A).

    Every difference from the released code in the depth colouring and in stage 2 is one
    of these fields, documented beside the paper's reading; ``PipelineConfig.released()``
    sets them to the released code's values (comparison_area_rule is evaluation, which the
    released code does not contain, so it is left as it is).

    Every field is checked here (type and range), so a typo fails at construction, not
    frames later; depth is always in millimetres (0 = hole) wherever it enters.

    Parameters
    ----------
    backend : {"auto", "foundation", "standin"}, default "auto"
        "foundation" (SAM + DINOv2 from official checkpoints), "standin" (the
        weight-free teaching stand-ins) or "auto" (foundation when its checkpoints are
        present, stand-in otherwise; the choice is printed).
    sam_model : str, default "vit_h"
        The SAM registry key (SAM v1, or SAM 2.1 such as "sam2.1_hiera_large"); "vit_h" in
        the paper.
    vit_model : str, default "vitb14_reg"
        The stage-2 registry key (DINOv2, or DINOv3 such as "dinov3_vitb16"); "vitb14_reg"
        in the paper.
    sam_checkpoint, vit_checkpoint : str or os.PathLike, optional
        Local checkpoint files (or folders holding the official file names) used instead of
        the cache search (:func:`~zisvfm_lite.models.checkpoints.resolve_checkpoint`).
    device : str or torch.device, optional
        Where the foundation models run; None: CUDA when present, else the CPU.
    amg_settings : dict, optional
        Overrides of SAM's automatic mask generator settings (the paper's are in
        ``zisvfm_lite.models.sam.PAPER_AMG_SETTINGS``).
    amg_impl : {"fast", "official"}, default "fast"
        "fast" (the kit's exact rewrite of the generator, default) or "official"
        (segment-anything's ``SamAutomaticMaskGenerator``); the records are the same, so it
        is left out of ``hash()``.
    standin_options : dict, optional
        Options of the stand-in backends, prefixed by role (``proposals_points_per_side=16``;
        see :func:`~zisvfm_lite.standins.build_standin_backends`).
    colormap : {"viridis", "inferno"}, default "viridis"
        The matplotlib colormap: "viridis" on depth (paper); the released code uses
        "inferno" on 1 / (depth + 1e-6).
    inverse_depth : bool, default False
        Colour 1 / (depth + 1e-6) instead of the depth (the released code: True, with
        "inferno").
    depth_percentiles : tuple of (float, float) or None, default (1.0, 99.0)
        With depth_holes_in_range: the paper says only "viridis". The kit's own
        default normalises between the 1st and 99th percentile of the valid pixels and
        paints holes black, outside the colormap; the released code uses the plain min-max
        (None) over all pixels with holes counted as 0 inside the range (True).
    depth_holes_in_range : bool, default False
        Count holes as depth 0 inside the colormap's range (the released code: True); see
        depth_percentiles.
    dinov2_interpolation : {"released", "official"}, default "released"
        How DINOv2's 37 x 37 position table is resampled to the frame's patch grid (the
        paper does not say): "released" (default: the authors' own ViT in the released code,
        no anti-aliasing, offset 0.1, for every variant) or "official" (as the official hub
        model of the variant does: anti-aliased to the grid size for the ``*_reg`` models).
    iou_threshold : float, default 0.8
        theta = 0.8 of Algorithm 1.
    max_combination : int, default 3
        k_max = 3 of Algorithm 1.
    tau : float, default 0.47
        Background similarity threshold (0.47): a mask scoring above it is removed.
    entropy_weighting : bool, default True
        Eq. (2) on, or the heads weighted 1 (Table IV "w/o"). Eq. (1)'s entropy is taken,
        as in the released code, on each head's CLS-to-patch attention normalised over the
        patches (with its epsilon 1e-10); Eq. (3) sums the raw softmax values (CLS/register
        share included).
    unweighted_scope : {"eq3_eq4", "eq3"}, default "eq3_eq4"
        What "w/o" drops: "eq3_eq4" (default, the paper's reading: no
        weights in Eq. (3) nor Eq. (4)) or "eq3" (the released flag ``use_entropy_weights``:
        Eq. (3) unweighted, Eq. (4)'s features still weighted).
    patch_assignment : {"majority", "pixel"}, default "majority"
        "majority" (default, the released code: each patch goes to the mask
        covering most of it, if more than coverage_threshold = 0.4, and a mask scores the
        mean over its patches) or "pixel" (another reading of the paper's "scores of the
        image patches of masks": the mean over the mask's pixels of their patch's score).
    coverage_threshold : float, default 0.4
        For "majority": the share of a patch its mask must exceed to own it.
    point_prompts : bool, default True
        False gives "ZISVFM-" (no stage 3).
    prompt_type : {"kmedoids", "random", "box"}, default "kmedoids"
        "kmedoids" (cluster centres, paper), "random" or "box" (Table V).
    n_points : int, default 3
        Point prompts per object: 3.
    largest_component : bool, default False
        One of the released code's extra filters (off by default; the released value is
        True): keep only the largest connected component of each proposal.
    noise_filter_mm : float, optional
        The other of the released code's extra filters (off by default, None; the released
        value is 200 mm): keep a proposal only when the mean of the nearest quarter of its
        depth values reaches this many millimetres.
    comparison_area_rule : bool, default True
        Table I's rule, "both methods designated all predicted masks
        smaller than 500 pixels as background, and also ... more than 80 %": True (default)
        applies it to ZISVFM's label maps in the reproduction runner as to the SAM
        baselines'; False scores ZISVFM's labels as the pipeline returns them.
    seed : int, default 0
        Seed of the point prompts (mask i uses seed + i) and of the stand-in segmenter.
    max_side : int, optional
        None (frames run at their own size) or a number of pixels: a frame whose
        longer side exceeds it is downscaled for the three stages and its labels are
        upscaled back (nearest neighbour) to the input size.

    Raises
    ------
    ValueError
        If a field is out of range or not one of its choices.
    TypeError
        If a field has the wrong type (checkpoints, device, options).
    """

    backend: str = "auto"
    sam_model: str = PAPER_SAM_MODEL
    vit_model: str = PAPER_VIT_MODEL
    sam_checkpoint: str | None = None
    vit_checkpoint: str | None = None
    device: str | None = None
    amg_settings: dict = field(default_factory=dict)
    amg_impl: str = "fast"
    standin_options: dict = field(default_factory=dict)
    colormap: str = "viridis"
    inverse_depth: bool = False
    depth_percentiles: tuple[float, float] | None = (1.0, 99.0)
    depth_holes_in_range: bool = False
    dinov2_interpolation: str = "released"
    iou_threshold: float = ALGORITHM1_THETA
    max_combination: int = ALGORITHM1_K_MAX
    tau: float = PAPER_TAU
    entropy_weighting: bool = True
    unweighted_scope: str = "eq3_eq4"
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
        _check_config_values(self)
        # a tuple of floats, also when read back from JSON (a list there)
        self.depth_percentiles = check_percentiles(self.depth_percentiles, "depth_percentiles")

    @classmethod
    def released(cls, **overrides) -> "PipelineConfig":
        """The authors' released code's behaviour instead of the paper's text.

        Yinmlmaoliang/zisvfm: inferno on 1 / (d + 1e-6) with the plain min-max over all
        pixels (holes as 0), Table IV's flag on Eq. (3)
        only, the per-patch mask scores, the largest component and the 200 mm noise filter.

        Parameters
        ----------
        **overrides
            Fields set on top of the released code's values (e.g. ``backend="standin"``).

        Returns
        -------
        PipelineConfig
            The configuration; the fields not overridden and not listed above keep their defaults.
        """
        return cls(**{**dict(colormap="inferno", inverse_depth=True, depth_percentiles=None, depth_holes_in_range=True,
                             unweighted_scope="eq3", patch_assignment="majority", largest_component=True,
                             noise_filter_mm=RELEASED_NOISE_FILTER_MM), **overrides})

    @classmethod
    def from_dict(cls, data: dict) -> "PipelineConfig":
        """The configuration a stored :meth:`to_dict` describes.

        Parameters
        ----------
        data : dict
            Field name -> value, as :meth:`to_dict` returns (run.json, launch.json).

        Returns
        -------
        PipelineConfig
            The configuration.

        Raises
        ------
        ValueError
            If a key is not a field (or a value is refused, as by the constructor).
        """
        unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"config: expected PipelineConfig fields, got unknown keys {unknown}")
        return cls(**data)

    def to_dict(self) -> dict:
        """The settings as a JSON-friendly dict (what run folders store).

        Returns
        -------
        dict
            Field name -> value, every field.
        """
        return dataclasses.asdict(self)

    def hash(self, exclude: tuple[str, ...] = ("device", "amg_impl")) -> str:
        """A short stable hash of the settings that change results.

        Parameters
        ----------
        exclude : tuple of str, default ("device", "amg_impl")
            Fields left out (neither the device nor the generator implementation changes results).

        Returns
        -------
        str
            16 hex digits of a sha256 of the other fields.
        """
        data = {k: v for k, v in self.to_dict().items() if k not in exclude}
        return hashlib.sha256(json.dumps(data, sort_keys=True, default=str).encode()).hexdigest()[:16]


def _check_config_values(c: PipelineConfig) -> None:
    """Types and ranges of every PipelineConfig field: what any stage would refuse, refused here."""
    for name, choices in (("backend", BACKENDS), ("colormap", COLORMAPS), ("prompt_type", PROMPT_TYPES),
                          ("amg_impl", AMG_IMPLS), ("patch_assignment", PATCH_ASSIGNMENTS),
                          ("dinov2_interpolation", DINOV2_INTERPOLATIONS), ("unweighted_scope", UNWEIGHTED_SCOPES),
                          ("sam_model", (*SAM_V1_MODELS, *SAM2_MODELS)),
                          ("vit_model", (*DINOV2_MODELS, *DINOV3_MODELS))):
        check_choice(getattr(c, name), name, choices)
    for name in ("inverse_depth", "entropy_weighting", "point_prompts", "largest_component",
                 "depth_holes_in_range", "comparison_area_rule"):
        check_bool(getattr(c, name), name)
    check_number(c.iou_threshold, "iou_threshold", 0.0, 1.0, low_open=True)  # theta of Algorithm 1
    check_number(c.coverage_threshold, "coverage_threshold", 0.0, 1.0)
    for name, minimum in (("max_combination", 1), ("n_points", 1), ("seed", 0)):
        check_int(getattr(c, name), name, minimum)
    # Stage-2 scores are cosine similarities in [-1, 1]; up to +-2 keeps / drops every mask whatever the rounding.
    check_number(c.tau, "tau", -2.0, 2.0, hint=f" (a cosine-similarity threshold; paper {PAPER_TAU})")
    if c.noise_filter_mm is not None:
        hint = f" (millimetres; None = off, released code: {RELEASED_NOISE_FILTER_MM:g})"
        check_number(c.noise_filter_mm, "noise_filter_mm", 0.0, low_open=True, hint=hint)
    if c.max_side is not None:
        check_int(c.max_side, "max_side", MIN_IMAGE_SIDE, hint=" pixels, or None (no downscaling)")
    for name in ("sam_checkpoint", "vit_checkpoint"):
        if getattr(c, name) is not None and not isinstance(getattr(c, name), (str, os.PathLike)):
            raise TypeError(f"{name}: expected a file path or None, got {type(getattr(c, name)).__name__}")
    if c.device is not None and not isinstance(c.device, str) and not hasattr(c.device, "type"):
        raise TypeError(f"device: expected None, 'cpu', 'cuda' or a torch.device, got {c.device!r}")
    if not isinstance(c.standin_options, dict):
        raise TypeError(f"standin_options: expected a dict, got {type(c.standin_options).__name__}")
    check_amg_settings(c.amg_settings, SAM2_PAPER_AMG_SETTINGS if c.sam_model in SAM2_MODELS else PAPER_AMG_SETTINGS)

