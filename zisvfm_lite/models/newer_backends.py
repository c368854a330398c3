"""Backends with SAM 2.1 and/or DINOv3 in the three roles, in any pairing with SAM v1 / DINOv2.

:func:`zisvfm_lite.models.foundation.build_foundation_backends` hands over to
:func:`build_backends_with_newer_models` when :func:`uses_newer_models` says a newer model is
asked for (by ``sam_type`` / ``dinov2_variant``, or by a model object of that kind). Stage 1 and
stage 3 share one SAM model, as for SAM v1.
"""
from __future__ import annotations

from .interfaces import Backends
from .newer_checkpoints import is_dinov3_variant, is_sam2_type


def _is_sam2_model(model) -> bool:
    return model is not None and type(model).__module__.startswith("sam2.")


def _is_dinov3_model(model) -> bool:
    return model is not None and type(model).__module__ == "timm.models.eva"


def uses_newer_models(sam_type=None, dinov2_variant=None, sam=None, dinov2=None) -> bool:
    """True when a SAM 2.1 or DINOv3 model is asked for (by name, or given as a model object)."""
    new_sam = _is_sam2_model(sam) if sam is not None else is_sam2_type(sam_type)
    new_desc = _is_dinov3_model(dinov2) if dinov2 is not None else is_dinov3_variant(dinov2_variant)
    return bool(new_sam or new_desc)


def _sam_roles(sam_type, sam, checkpoint, device, amg_settings, cache_dir, segmenter_options, notes, amg_impl):
    """(proposal generator, prompted segmenter) of SAM v1 or SAM 2.1 on one shared model."""
    if _is_sam2_model(sam) or (sam is None and is_sam2_type(sam_type)):
        from .sam2 import (Sam2PromptedSegmenter, Sam2ProposalGenerator, SAM2_DIFFERENCES, load_sam2,
                           sam2_type_of)

        if sam is None:
            sam = load_sam2(sam_type, checkpoint, device=device, cache_dir=cache_dir)
            notes.append(f"SAM 2.1 {sam_type} weights: {checkpoint or 'cache'}")
        else:
            notes.append(f"SAM 2.1 {sam2_type_of(sam)}: model object given by the caller")
        notes.append("SAM 2.1 differs from SAM v1 where no setting maps: " + "; ".join(SAM2_DIFFERENCES))
        if amg_impl not in (None, "official"):
            notes.append(f"stage 1 generator: sam2's SAM2AutomaticMaskGenerator (amg_impl={amg_impl!r} is for SAM v1)")
        return (Sam2ProposalGenerator(sam, device=device, **(amg_settings or {})),
                Sam2PromptedSegmenter(sam, device=device, **(segmenter_options or {})))
    from .checkpoints import resolve_checkpoint
    from .sam import SamPromptedSegmenter, SamProposalGenerator, load_sam, sam_type_of

    if sam is None:
        path = resolve_checkpoint("sam", sam_type, checkpoint, cache_dir)
        sam = load_sam(sam_type, path, device=device)
        notes.append(f"SAM {sam_type} weights: {path}")
    else:
        notes.append(f"SAM {sam_type_of(sam)}: model object given by the caller")
    impl = {} if amg_impl is None else {"amg_impl": amg_impl}
    return (SamProposalGenerator(sam, device=device, **impl, **(amg_settings or {})),
            SamPromptedSegmenter(sam, device=device, **(segmenter_options or {})))


def _descriptor(variant, model, checkpoint, device, cache_dir, notes):
    """The stage-2 descriptor: DINOv3 or DINOv2."""
    if _is_dinov3_model(model) or (model is None and is_dinov3_variant(variant)):
        from .dinov3 import DinoV3Descriptor, load_dinov3

        if model is None:
            model = load_dinov3(variant, checkpoint, device=device, cache_dir=cache_dir)
            notes.append(f"DINOv3 {variant} weights: {checkpoint or 'cache'}")
        else:
            notes.append("DINOv3: model object given by the caller")
        return DinoV3Descriptor(model, device=device)
    from .checkpoints import resolve_checkpoint
    from .dinov2 import DinoV2Descriptor, load_dinov2

    if model is None:
        path = resolve_checkpoint("dinov2", variant, checkpoint, cache_dir)
        model = load_dinov2(variant, path, device=device)
        notes.append(f"DINOv2 {variant} weights: {path}")
    else:
        notes.append("DINOv2: model object given by the caller")
    return DinoV2Descriptor(model, device=device)


def build_backends_with_newer_models(sam_type: str, dinov2_variant: str, sam_checkpoint=None,
                                     dinov2_checkpoint=None, device=None, amg_settings: dict | None = None,
                                     sam=None, dinov2=None, cache_dir=None,
                                     segmenter_options: dict | None = None, amg_impl: str | None = None) -> Backends:
    """SAM v1 / SAM 2.1 + DINOv2 / DINOv3 backends (at least one of them newer).

    Parameters
    ----------
    sam_type, dinov2_variant : str
        Registry keys (``"sam2.1_hiera_large"``, ``"dinov3_vitb16"``, or the SAM v1 / DINOv2 ones).
    sam_checkpoint, dinov2_checkpoint : path, optional
        Local files overriding the cache (the DINOv3 files are gated: always local).
    device : optional
        None picks CUDA when present.
    amg_settings : dict, optional
        Overrides of the paper's stage-1 settings (SAM 2.1: ``SAM2_PAPER_AMG_SETTINGS`` names).
    sam, dinov2 : optional
        Model objects used instead of loading checkpoints.
    cache_dir : path, optional
        Cache folder to search.
    segmenter_options : dict, optional
        ``batch_size`` / ``multimask_output`` of the stage-3 segmenter.
    amg_impl : str, optional
        SAM v1's stage-1 generator implementation (``"fast"`` / ``"official"``); SAM 2.1 always
        uses sam2's own generator.

    Returns
    -------
    Backends
    """
    from .checkpoints import resolve_device

    dev = resolve_device(device)
    notes = [f"device: {dev}"]
    proposals, segmenter = _sam_roles(sam_type, sam, sam_checkpoint, dev, amg_settings, cache_dir,
                                      segmenter_options, notes, amg_impl)
    descriptor = _descriptor(dinov2_variant, dinov2, dinov2_checkpoint, dev, cache_dir, notes)
    changed = proposals.changed_settings()
    if changed:
        notes.append(f"stage 1 AMG settings differ from the paper's: {changed}")
    return Backends(proposals=proposals, descriptor=descriptor, segmenter=segmenter, notes=notes)
