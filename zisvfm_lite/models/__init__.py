"""Model roles of ZISVFM and the real backends (SAM through segment-anything, DINOv2 through timm).

The interfaces (:mod:`.interfaces`) import nothing heavy. The backends need torch, timm and
segment-anything, so their names are imported on first use (PEP 562 ``__getattr__``):
``from zisvfm_lite.models import SamProposalGenerator`` works, but importing the package
alone does not load torch.
"""
from __future__ import annotations

from .._lazy import lazy_getattr
from .interfaces import Backends, PatchDescriptor, PatchFeatures, PromptedSegmenter, ProposalGenerator

_LAZY = {
    # checkpoints
    "CheckpointSpec": "checkpoints", "CheckpointDownloadError": "checkpoints",
    "SAM_CHECKPOINTS": "checkpoints", "DINOV2_CHECKPOINTS": "checkpoints", "DINOV2_VARIANTS": "checkpoints",
    "ENV_VAR": "checkpoints", "resolve_checkpoint": "checkpoints", "checkpoints_available": "checkpoints",
    "fetch_models": "fetch", "fetch_main": "fetch", "download_checkpoint": "fetch",
    "default_cache_dir": "checkpoints", "resolve_device": "checkpoints",
    # SAM
    "PAPER_AMG_SETTINGS": "sam", "SamProposalGenerator": "sam", "SamPromptedSegmenter": "sam",
    "load_sam": "sam", "load_sam_state_dict": "sam", "pad_point_sets": "sam", "paper_amg_settings": "sam",
    # DINOv2
    "DinoV2Descriptor": "dinov2", "load_dinov2": "dinov2", "load_dinov2_state_dict": "dinov2",
    "create_dinov2_model": "dinov2", "cls_patch_attention": "dinov2",
    # SAM 2.1 and DINOv3 (issue 15)
    "SAM2_CHECKPOINTS": "registry", "DINOV3_CHECKPOINTS": "registry",
    "DINOV3_VARIANTS": "registry", "SAM2_PAPER_AMG_SETTINGS": "sam2", "SAM2_DIFFERENCES": "sam2",
    "Sam2ProposalGenerator": "sam2", "Sam2PromptedSegmenter": "sam2", "load_sam2": "sam2",
    "create_sam2_model": "sam2", "DinoV3Descriptor": "dinov3", "load_dinov3": "dinov3",
    "create_dinov3_model": "dinov3",
    # both
    "build_foundation_backends": "foundation",
}

__all__ = ["Backends", "PatchDescriptor", "PatchFeatures", "PromptedSegmenter", "ProposalGenerator", *_LAZY]


__getattr__ = lazy_getattr(__name__, {name: f".{module}" for name, module in _LAZY.items()}, globals())


def __dir__():
    return sorted(__all__)
