"""The foundation backends: SAM for stages 1 and 3, a self-supervised ViT for stage 2.

:func:`build_foundation_backends` loads (or takes) one SAM and one ViT and wraps them in the
three roles of :mod:`zisvfm_lite.models.interfaces`. The paper's pair is SAM ViT-H with DINOv2
ViT-B/14 (registers); SAM 2.1 and DINOv3 (:mod:`.sam2`, :mod:`.dinov3`) can take either role in
any pairing. Stage 1 and stage 3 share the same SAM weights (one model in memory, two predictor
states).
"""
from __future__ import annotations

from .checkpoints import resolve_checkpoint, resolve_device
from .interfaces import Backends
from .registry import is_dinov3_variant, is_sam2_type


def _is_sam2_model(model) -> bool:
    return model is not None and type(model).__module__.startswith("sam2.")


def _is_dinov3_model(model) -> bool:
    return model is not None and type(model).__module__ == "timm.models.eva"


def uses_sam2_or_dinov3(sam_type=None, dinov2_variant=None, sam=None, dinov2=None) -> bool:
    """Whether a SAM 2.1 or DINOv3 model is asked for.

    Parameters
    ----------
    sam_type, dinov2_variant : str, optional
        Registry keys (``"sam2.1_hiera_large"``, ``"dinov3_vitb16"``, or the SAM v1 / DINOv2 ones).
    sam, dinov2 : object, optional
        Model objects; when given they decide instead of the names.

    Returns
    -------
    bool
        True when either role gets a newer model.
    """
    new_sam = _is_sam2_model(sam) if sam is not None else is_sam2_type(sam_type)
    new_desc = _is_dinov3_model(dinov2) if dinov2 is not None else is_dinov3_variant(dinov2_variant)
    return bool(new_sam or new_desc)


def _sam2_roles(sam_type, sam, checkpoint, device, amg_settings, cache_dir, segmenter_options, notes, amg_impl):
    """(proposal generator, prompted segmenter) of SAM 2.1 on one shared model."""
    from .sam2 import SAM2_DIFFERENCES, Sam2PromptedSegmenter, Sam2ProposalGenerator, load_sam2, sam2_type_of

    if sam is None:
        sam = load_sam2(sam_type, checkpoint, device=device, cache_dir=cache_dir)
        notes.append(f"SAM 2.1 {sam_type} weights: {checkpoint or 'cache'}")
    else:
        notes.append(f"SAM 2.1 {sam2_type_of(sam)}: model object given by the caller")
    notes.append("SAM 2.1 differs from SAM v1 where no setting maps: " + "; ".join(SAM2_DIFFERENCES))
    if amg_impl != "official":
        notes.append(f"stage 1 generator: sam2's SAM2AutomaticMaskGenerator (amg_impl={amg_impl!r} is for SAM v1)")
    return (Sam2ProposalGenerator(sam, device=device, **(amg_settings or {})),
            Sam2PromptedSegmenter(sam, device=device, **(segmenter_options or {})))


def _sam_roles(sam_type, sam, checkpoint, device, amg_settings, cache_dir, segmenter_options, notes, amg_impl):
    """(proposal generator, prompted segmenter) of SAM v1 or SAM 2.1 on one shared model."""
    if _is_sam2_model(sam) or (sam is None and is_sam2_type(sam_type)):
        return _sam2_roles(sam_type, sam, checkpoint, device, amg_settings, cache_dir, segmenter_options, notes,
                           amg_impl)
    from .sam import SamPromptedSegmenter, SamProposalGenerator, load_sam, sam_type_of

    if sam is None:
        path = resolve_checkpoint("sam", sam_type, checkpoint, cache_dir)
        sam = load_sam(sam_type, path, device=device)
        notes.append(f"SAM {sam_type} weights: {path}")
    else:
        notes.append(f"SAM {sam_type_of(sam)}: model object given by the caller")
    if amg_impl != "fast":
        notes.append(f"stage 1 generator: {amg_impl} (segment-anything's SamAutomaticMaskGenerator)")
    return (SamProposalGenerator(sam, device=device, amg_impl=amg_impl, **(amg_settings or {})),
            SamPromptedSegmenter(sam, device=device, **(segmenter_options or {})))


def _descriptor(variant, model, checkpoint, device, cache_dir, notes, interpolation):
    """The stage-2 descriptor: DINOv3 or DINOv2 (whose position table is resampled as ``interpolation`` says)."""
    if _is_dinov3_model(model) or (model is None and is_dinov3_variant(variant)):
        from .dinov3 import DinoV3Descriptor, load_dinov3

        if model is None:
            model = load_dinov3(variant, checkpoint, device=device, cache_dir=cache_dir)
            notes.append(f"DINOv3 {variant} weights: {checkpoint or 'cache'}")
        else:
            notes.append("DINOv3: model object given by the caller")
        return DinoV3Descriptor(model, device=device)
    from .dinov2 import DinoV2Descriptor, load_dinov2

    if model is None:
        path = resolve_checkpoint("dinov2", variant, checkpoint, cache_dir)
        model = load_dinov2(variant, path, device=device)
        notes.append(f"DINOv2 {variant} weights: {path}")
    else:
        arch = (getattr(model, "pretrained_cfg", None) or {}).get("architecture", type(model).__name__)
        notes.append(f"DINOv2 {arch}: model object given by the caller")
    return DinoV2Descriptor(model, device=device, pos_embed_interpolation=interpolation)


def build_foundation_backends(sam_type: str = "vit_h", dinov2_variant: str = "vitb14_reg",
                              sam_checkpoint=None, dinov2_checkpoint=None, device=None,
                              amg_settings: dict | None = None, sam=None, dinov2=None,
                              cache_dir=None, segmenter_options: dict | None = None,
                              amg_impl: str = "fast", dinov2_interpolation: str = "released") -> Backends:
    """SAM + ViT backends (the paper: SAM ViT-H, DINOv2 ViT-B/14 with registers).

    Parameters
    ----------
    sam_type : str, default "vit_h"
        SAM v1 (``"vit_h"``, ``"vit_l"``, ``"vit_b"``) or SAM 2.1 (``"sam2.1_hiera_large"``, ...).
    dinov2_variant : str, default "vitb14_reg"
        DINOv2 (``"vitb14_reg"``, ...) or DINOv3 (``"dinov3_vitb16"``, ...).
    sam_checkpoint, dinov2_checkpoint : path, optional
        Local files overriding the cache (see :mod:`zisvfm_lite.models.checkpoints`; a missing
        file raises FileNotFoundError with the fetch command; the DINOv3 files are gated and
        always local).
    device : str or torch.device, optional
        None picks CUDA when present, else the CPU (slow; logged once).
    amg_settings : dict, optional
        Overrides of the paper's stage-1 settings (``PAPER_AMG_SETTINGS``; for SAM 2.1
        ``SAM2_PAPER_AMG_SETTINGS`` names).
    sam, dinov2 : object, optional
        Already built models (a ``segment_anything`` Sam or a sam2 model; a timm ViT) used
        instead of loading checkpoints.
    cache_dir : path, optional
        The cache folder to search.
    segmenter_options : dict, optional
        Keyword arguments of the stage-3 segmenter (``batch_size``, ``multimask_output``).
    amg_impl : {"fast", "official"}, default "fast"
        SAM v1's stage-1 generator: the kit's exact rewrite or ``SamAutomaticMaskGenerator``;
        both return the same records. SAM 2.1 always uses sam2's own generator.
    dinov2_interpolation : {"released", "official"}, default "released"
        How DINOv2's position table is resampled to the frame
        (``PipelineConfig.dinov2_interpolation``); DINOv3 has rotary positions and no table.

    Returns
    -------
    Backends
        The three roles, with notes saying what was loaded and what differs from the paper.
    """
    dev = resolve_device(device)
    notes = [f"device: {dev}"]
    proposals, segmenter = _sam_roles(sam_type, sam, sam_checkpoint, dev, amg_settings, cache_dir,
                                      segmenter_options, notes, amg_impl)
    descriptor = _descriptor(dinov2_variant, dinov2, dinov2_checkpoint, dev, cache_dir, notes, dinov2_interpolation)
    changed = proposals.changed_settings()
    if changed:
        notes.append(f"stage 1 AMG settings differ from the paper's: {changed}")
    return Backends(proposals=proposals, descriptor=descriptor, segmenter=segmenter, notes=notes)
