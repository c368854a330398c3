"""Model roles of ZISVFM and the real backends (SAM through segment-anything, DINOv2 through timm).

The interfaces (:mod:`.interfaces`) import nothing heavy. The backends need torch, timm and
segment-anything, so their names are imported on first use (PEP 562 ``__getattr__``):
``from zisvfm_lite.models import SamProposalGenerator`` works, but importing the package
alone does not load torch.
"""
from __future__ import annotations

import importlib

from .interfaces import Backends, PatchDescriptor, PatchFeatures, PromptedSegmenter, ProposalGenerator

_LAZY = {
    # checkpoints
    "CheckpointSpec": "checkpoints", "CheckpointDownloadError": "checkpoints",
    "SAM_CHECKPOINTS": "checkpoints", "DINOV2_CHECKPOINTS": "checkpoints", "DINOV2_VARIANTS": "checkpoints",
    "ENV_VAR": "checkpoints", "resolve_checkpoint": "checkpoints", "checkpoints_available": "checkpoints",
    "fetch_models": "checkpoints", "fetch_main": "checkpoints", "download_checkpoint": "checkpoints",
    "default_cache_dir": "checkpoints", "resolve_device": "checkpoints",
    # SAM
    "PAPER_AMG_SETTINGS": "sam", "SamProposalGenerator": "sam", "SamPromptedSegmenter": "sam",
    "load_sam": "sam", "load_sam_state_dict": "sam", "pad_point_sets": "sam", "paper_amg_settings": "sam",
    # DINOv2
    "DinoV2Descriptor": "dinov2", "load_dinov2": "dinov2", "load_dinov2_state_dict": "dinov2",
    "create_dinov2_model": "dinov2", "cls_patch_attention": "dinov2",
    # both
    "build_foundation_backends": "foundation",
}

__all__ = ["Backends", "PatchDescriptor", "PatchFeatures", "PromptedSegmenter", "ProposalGenerator", *_LAZY]


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(__all__)
