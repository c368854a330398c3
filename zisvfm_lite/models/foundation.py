"""The paper's foundation backends: SAM for stages 1 and 3, DINOv2 for stage 2.

:func:`build_foundation_backends` loads (or takes) one SAM and one DINOv2 model and wraps
them in the three roles of :mod:`zisvfm_lite.models.interfaces`. Stage 1 and stage 3 share
the same SAM weights (one model in memory, two ``SamPredictor`` states).
"""
from __future__ import annotations

from .checkpoints import resolve_checkpoint, resolve_device
from .dinov2 import DinoV2Descriptor, load_dinov2
from .interfaces import Backends
from .sam import SamPromptedSegmenter, SamProposalGenerator, load_sam, sam_type_of


def build_foundation_backends(sam_type: str = "vit_h", dinov2_variant: str = "vitb14_reg",
                              sam_checkpoint=None, dinov2_checkpoint=None, device=None,
                              amg_settings: dict | None = None, sam=None, dinov2=None,
                              cache_dir=None, segmenter_options: dict | None = None,
                              amg_impl: str = "fast") -> Backends:
    """SAM + DINOv2 backends (the paper: SAM ViT-H, DINOv2 ViT-B/14 with registers).

    sam_checkpoint / dinov2_checkpoint: local files overriding the cache (see
    :mod:`zisvfm_lite.models.checkpoints`; a missing file raises FileNotFoundError with the
    fetch command). sam / dinov2: already built models (a ``segment_anything`` Sam, a timm
    ViT) used instead of loading checkpoints. amg_settings: overrides of
    ``PAPER_AMG_SETTINGS`` for stage 1. segmenter_options: keyword arguments of
    :class:`SamPromptedSegmenter` (``batch_size``, ``multimask_output``). amg_impl: stage 1's
    generator, ``"fast"`` (the kit's exact rewrite, default) or ``"official"``
    (``SamAutomaticMaskGenerator``); both return the same records.
    device: None picks CUDA when present, else the CPU (slow; logged once).
    SAM 2.1 types / DINOv3 variants (or such model objects) are built by
    :func:`~zisvfm_lite.models.newer_backends.build_backends_with_newer_models`.
    """
    from .newer_backends import build_backends_with_newer_models, uses_newer_models  # SAM 2.1 / DINOv3 (issue 15)

    if uses_newer_models(sam_type, dinov2_variant, sam, dinov2):
        return build_backends_with_newer_models(sam_type, dinov2_variant, sam_checkpoint, dinov2_checkpoint, device,
                                                amg_settings, sam, dinov2, cache_dir, segmenter_options, amg_impl)
    dev = resolve_device(device)
    notes = [f"device: {dev}"]
    if sam is None:
        path = resolve_checkpoint("sam", sam_type, sam_checkpoint, cache_dir)
        sam = load_sam(sam_type, path, device=dev)
        notes.append(f"SAM {sam_type} weights: {path}")
    else:
        notes.append(f"SAM {sam_type_of(sam)}: model object given by the caller")
    if dinov2 is None:
        path = resolve_checkpoint("dinov2", dinov2_variant, dinov2_checkpoint, cache_dir)
        dinov2 = load_dinov2(dinov2_variant, path, device=dev)
        notes.append(f"DINOv2 {dinov2_variant} weights: {path}")
    else:
        arch = (getattr(dinov2, "pretrained_cfg", None) or {}).get("architecture", type(dinov2).__name__)
        notes.append(f"DINOv2 {arch}: model object given by the caller")
    proposals = SamProposalGenerator(sam, device=dev, amg_impl=amg_impl, **(amg_settings or {}))
    descriptor = DinoV2Descriptor(dinov2, device=dev)
    segmenter = SamPromptedSegmenter(sam, device=dev, **(segmenter_options or {}))
    if amg_impl != "fast":
        notes.append(f"stage 1 generator: {amg_impl} (segment-anything's SamAutomaticMaskGenerator)")
    changed = proposals.changed_settings()
    if changed:
        notes.append(f"stage 1 AMG settings differ from the paper's: {changed}")
    return Backends(proposals=proposals, descriptor=descriptor, segmenter=segmenter, notes=notes)
