"""Model roles of ZISVFM and the real backends (SAM through segment-anything, DINOv2 through timm).

The interfaces (:mod:`.interfaces`) import nothing heavy. The backends need torch, timm and
segment-anything, so their names are imported on first use (PEP 562 ``__getattr__``):
``from zisvfm_lite.models import SamProposalGenerator`` works, but importing the package
alone does not load torch.

:func:`build_foundation_backends` loads (or takes) one SAM and one ViT and wraps them in the three
roles of :mod:`zisvfm_lite.models.interfaces`. The paper's pair is SAM ViT-H with DINOv2 ViT-B/14
(registers); SAM 2.1 and DINOv3 (:mod:`.sam2`, :mod:`.dinov3`) can take either role in any pairing.
Stages 1 and 3 share the same SAM weights (one model in memory, two predictor states).
"""
from __future__ import annotations

from ..constants import DINOV3_MODELS, PAPER_AMG_SETTINGS, PAPER_SAM_MODEL, PAPER_VIT_MODEL, SAM2_MODELS
from ..validation import lazy_getattr
from .checkpoints import (DINOV2_CHECKPOINTS, DINOV2_VARIANTS, DINOV3_CHECKPOINTS, SAM2_CHECKPOINTS, SAM_CHECKPOINTS,
                          checkpoints_available, resolve_checkpoint, resolve_device)
from .interfaces import Backends, PatchDescriptor, PatchFeatures, PromptedSegmenter, ProposalGenerator

_LAZY = {  # the backends' main names (each module has more)
    "fetch_models": "fetch", "SamProposalGenerator": "sam", "SamPromptedSegmenter": "sam", "load_sam": "sam",
    "DinoV2Descriptor": "dinov2", "load_dinov2": "dinov2", "Sam2ProposalGenerator": "sam2",
    "Sam2PromptedSegmenter": "sam2", "load_sam2": "sam2", "DinoV3Descriptor": "dinov3", "load_dinov3": "dinov3",
}

__all__ = ["Backends", "PatchDescriptor", "PatchFeatures", "PromptedSegmenter", "ProposalGenerator",
           "build_foundation_backends", "checkpoints_available", "resolve_checkpoint", "PAPER_AMG_SETTINGS",
           "SAM_CHECKPOINTS", "SAM2_CHECKPOINTS", "DINOV2_CHECKPOINTS", "DINOV2_VARIANTS", "DINOV3_CHECKPOINTS", *_LAZY]


__getattr__ = lazy_getattr(__name__, {name: f".{module}" for name, module in _LAZY.items()}, globals())


def _backend_modules():
    """The four backend modules. Imported on first use (deliberately lazy): they load torch, timm and
    segment-anything, which ``import zisvfm_lite`` and the stand-in lessons do without."""
    from . import dinov2, dinov3, sam, sam2

    return sam, sam2, dinov2, dinov3


def _sam_roles(sam_type, sam, checkpoint, device, amg_settings, cache_dir, segmenter_options, notes, amg_impl):
    """(proposal generator, prompted segmenter) of SAM v1 or SAM 2.1 on one shared model."""
    sam_v1, sam_2, _, _ = _backend_modules()
    is_sam2 = type(sam).__module__.startswith("sam2.") if sam is not None else sam_type in SAM2_MODELS
    if sam is None:
        path = resolve_checkpoint("sam", sam_type, checkpoint, cache_dir)
        sam = (sam_2.load_sam2 if is_sam2 else sam_v1.load_sam)(sam_type, path, device=device)
        notes.append(f"SAM{' 2.1' if is_sam2 else ''} {sam_type} weights: {path}")
    else:
        found = sam_2.sam2_type_of(sam) if is_sam2 else sam_v1.sam_type_of(sam)
        notes.append(f"SAM{' 2.1' if is_sam2 else ''} {found}: model object given by the caller")
    segmenter = (sam_2.Sam2PromptedSegmenter if is_sam2 else sam_v1.SamPromptedSegmenter)(
        sam, device=device, **(segmenter_options or {}))
    if not is_sam2:
        if amg_impl != "fast":
            notes.append(f"stage 1 generator: {amg_impl} (segment-anything's SamAutomaticMaskGenerator)")
        return sam_v1.SamProposalGenerator(sam, device=device, amg_impl=amg_impl, **(amg_settings or {})), segmenter
    notes.append("SAM 2.1 differs from SAM v1 where no setting maps: " + "; ".join(sam_2.SAM2_DIFFERENCES))
    if amg_impl != "official":
        notes.append(f"stage 1 generator: sam2's SAM2AutomaticMaskGenerator (amg_impl={amg_impl!r} is for SAM v1)")
    return sam_2.Sam2ProposalGenerator(sam, device=device, **(amg_settings or {})), segmenter


def _descriptor(variant, model, checkpoint, device, cache_dir, notes, interpolation):
    """The stage-2 descriptor: DINOv3 or DINOv2 (whose position table is resampled as ``interpolation`` says)."""
    _, _, dinov2, dinov3 = _backend_modules()
    is_dinov3 = type(model).__module__ == "timm.models.eva" if model is not None else variant in DINOV3_MODELS
    family = "DINOv3" if is_dinov3 else "DINOv2"
    if model is None:
        path = resolve_checkpoint("vit", variant, checkpoint, cache_dir)
        model = (dinov3.load_dinov3 if is_dinov3 else dinov2.load_dinov2)(variant, path, device=device)
        notes.append(f"{family} {variant} weights: {path}")
    else:
        arch = (getattr(model, "pretrained_cfg", None) or {}).get("architecture", type(model).__name__)
        notes.append(f"{family} {arch}: model object given by the caller")
    if is_dinov3:
        return dinov3.DinoV3Descriptor(model, device=device)
    return dinov2.DinoV2Descriptor(model, device=device, pos_embed_interpolation=interpolation)


def build_foundation_backends(sam_type: str = PAPER_SAM_MODEL, vit_model: str = PAPER_VIT_MODEL,
                              sam_checkpoint=None, vit_checkpoint=None, device=None,
                              amg_settings: dict | None = None, sam=None, vit=None,
                              cache_dir=None, segmenter_options: dict | None = None,
                              amg_impl: str = "fast", dinov2_interpolation: str = "released") -> Backends:
    """SAM + ViT backends (the paper: SAM ViT-H, DINOv2 ViT-B/14 with registers).

    Parameters
    ----------
    sam_type : str, default "vit_h"
        SAM v1 (``"vit_h"``, ``"vit_l"``, ``"vit_b"``) or SAM 2.1 (``"sam2.1_hiera_large"``, ...).
    vit_model : str, default "vitb14_reg"
        DINOv2 (``"vitb14_reg"``, ...) or DINOv3 (``"dinov3_vitb16"``, ...).
    sam_checkpoint, vit_checkpoint : path, optional
        Local files overriding the cache (see :mod:`zisvfm_lite.models.checkpoints`; a missing
        file raises FileNotFoundError with the fetch command; the DINOv3 files are gated and
        always local).
    device : str or torch.device, optional
        None picks CUDA when present, else the CPU (slow; logged once).
    amg_settings : dict, optional
        Overrides of the paper's stage-1 settings (``PAPER_AMG_SETTINGS``; for SAM 2.1
        ``SAM2_PAPER_AMG_SETTINGS`` names).
    sam, vit : object, optional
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
    descriptor = _descriptor(vit_model, vit, vit_checkpoint, dev, cache_dir, notes, dinov2_interpolation)
    changed = proposals.changed_settings()
    if changed:
        notes.append(f"stage 1 AMG settings differ from the paper's: {changed}")
    return Backends(proposals=proposals, descriptor=descriptor, segmenter=segmenter, notes=notes)
