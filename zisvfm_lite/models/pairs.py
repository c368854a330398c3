"""What changes when the models behind the three roles are swapped (issue 15, lesson 05).

Registry facts only, no weights: for each (stage 1/3 model, stage 2 model) pair, the patch size
and patch grid the descriptor gives at a frame size, the licence of the files, whether they can be
fetched or must be supplied, and whether they are in the local cache. The pipeline itself is the
same for every pair (Algorithm 1, Eq. (1)-(5), tau and the prompts are the paper's).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..constants import PAPER_PAIR

#: Pairs the lesson compares: the paper's, a CPU-friendly one, and the newest of both families.
LESSON_PAIRS = (PAPER_PAIR, ("sam2.1_hiera_tiny", "vits14_reg"), ("sam2.1_hiera_large", "dinov3_vitb16"))


@dataclass(frozen=True)
class ModelPairFacts:
    """One row of :func:`model_pair_facts`."""

    pair: str
    patch_size: int
    patch_grid: tuple[int, int]
    licences: str
    weights: str
    in_cache: bool
    is_paper_pair: bool


def descriptor_patch_size(dinov2_variant: str) -> int:
    """The stage-2 ViT's patch size: 16 for DINOv3, 14 for DINOv2 (every step after reads it).

    Parameters
    ----------
    dinov2_variant : str
        The stage-2 registry key, as ``PipelineConfig.dinov2_variant`` takes it.

    Returns
    -------
    int
        16 for a DINOv3 variant, else 14.
    """
    from .registry import is_dinov3_variant

    return 16 if is_dinov3_variant(dinov2_variant) else 14


def model_pair_facts(sam_model_type: str, dinov2_variant: str, image_shape=(480, 640),
                     cache_dir=None) -> ModelPairFacts:
    """What a pair means for one frame, from the checkpoint registry.

    ``in_cache`` says whether both files are on this machine; tables leave it out, so that a
    lesson's text does not depend on the machine.

    Parameters
    ----------
    sam_model_type, dinov2_variant : str
        Registry keys as ``PipelineConfig`` takes them (SAM v1 / SAM 2.1, DINOv2 / DINOv3).
    image_shape : tuple of int, default (480, 640)
        The frame (H, W); the descriptor pads it to a multiple of its patch size.
    cache_dir : str or pathlib.Path, optional
        Where to look for the files (default: the kit's checkpoint folders).

    Returns
    -------
    ModelPairFacts
        The pair's label, patch size and grid, licences, how to get the weights, whether they
        are cached, and whether it is the paper's pair.
    """
    from .checkpoints import checkpoint_spec, find_checkpoint
    from .registry import model_pair_label

    specs = [checkpoint_spec("sam", sam_model_type), checkpoint_spec("dinov2", dinov2_variant)]
    k = descriptor_patch_size(dinov2_variant)
    grid = (math.ceil(image_shape[0] / k), math.ceil(image_shape[1] / k))
    licences = " / ".join(dict.fromkeys(getattr(s, "licence", None) or "Apache-2.0" for s in specs))
    gated = [s for s in specs if getattr(s, "access", None)]
    present = all(find_checkpoint(s, cache_dir=cache_dir) is not None for s in specs)
    weights = "gated: supply the file" if gated else "fetch-models downloads them"
    return ModelPairFacts(model_pair_label(sam_model_type, dinov2_variant), k, grid, licences, weights, present,
                          (sam_model_type, dinov2_variant) == PAPER_PAIR)
