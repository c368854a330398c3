"""DINOv3 (through ``timm``'s ``vit_*_patch16_dinov3*``) as ZISVFM's stage-2 patch descriptor (Sec. III-D).

:class:`DinoV3Descriptor` plays the role of :class:`~zisvfm_lite.models.dinov2.DinoV2Descriptor`
with the paper's mechanism unchanged: the **last** attention block's CLS-to-patch attention of
every head after the softmax, and the key vectors of the patch tokens per head, with the CLS
and the four register ("storage") tokens left out of both and each head's row renormalised
over the patches (``attention_mass`` keeps the share that fell on patches, as for DINOv2).

What differs from DINOv2, and how it is followed:

* **Patch size 16** (DINOv2: 14). The image is padded at the bottom and right to a multiple of
  16, and :class:`~zisvfm_lite.models.interfaces.PatchFeatures` carries ``patch_size=16``,
  which every later step (patch coverage, Eq. (5) maps, figures) reads.
* **Rotary position embeddings (RoPE)** instead of a learned position table: the model's own
  attention is read (timm's unfused path, captured after its softmax), so no resampling of
  positions is involved at any image size. The keys F of Eq. (3)-(5) are the patch keys as
  projected (after ``k_norm``) **before** the rotation: RoPE rotates each key by its patch's
  position, which would make the cosine similarity of Eq. (5) depend on where two patches sit
  rather than on what they show. The attention of Eq. (1) uses the rotated ones, as the model does.

The checkpoint layout of facebookresearch/dinov3 (``storage_tokens``, ``ls1.gamma``, ``qkv.bias``
with its k part masked, ``rope_embed.periods``, ``mask_token``) is mapped by timm's own
``timm.models.eva.checkpoint_filter_fn``.
"""
from __future__ import annotations

import numpy as np
import torch

from ..validation import check_choice
from .checkpoints import DINOV3_VARIANTS, load_official
from .dinov2 import PaddedViTInput, patch_attention
from .interfaces import PatchFeatures


def _dinov3_signature(state: dict) -> str:
    """Embedding width and patch size of an official or timm-layout DINOv3 state dict."""
    weight = state["patch_embed.proj.weight"]
    return f"width {weight.shape[0]}, {tuple(weight.shape[-2:])} patches"


#: What :func:`~zisvfm_lite.models.checkpoints.check_fits` reads of a DINOv3 file: key, signature, variants
#: (the official S, S+, B, L, H+ models).
_FIT = ("patch_embed.proj.weight", _dinov3_signature,
        {name: f"width {w}, (16, 16) patches" for name, w in (("dinov3_vits16 or dinov3_vits16plus", 384),
                                                              ("dinov3_vitb16", 768), ("dinov3_vitl16", 1024),
                                                              ("dinov3_vith16plus", 1280))})


def create_dinov3_model(variant: str = "dinov3_vitb16", **overrides):
    """A randomly initialised timm DINOv3 ViT of ``variant``.

    Parameters
    ----------
    variant : str
        A key of ``DINOV3_VARIANTS`` (``"dinov3_vitb16"``...).
    **overrides
        ``timm.create_model`` arguments replacing the variant's own (``embed_dim``, ``depth``,
        ``num_heads``...), e.g. a tiny model of the same architecture.

    Returns
    -------
    timm.models.eva.Eva
        Built with ``dynamic_img_size=True`` (any padded image size) and no classifier head.

    Raises
    ------
    ValueError
        If ``variant`` is not a DINOv3 variant.
    """
    import timm

    return timm.create_model(DINOV3_VARIANTS[check_choice(variant, "vit_model", DINOV3_VARIANTS)],
                             **{"pretrained": False, "num_classes": 0, "dynamic_img_size": True, **overrides})


def _check_eva(model):
    from timm.models.eva import Eva

    if not isinstance(model, Eva) or getattr(model, "rope", None) is None:
        raise ValueError(f"model: expected a timm DINOv3 ViT (timm.models.eva.Eva with RoPE), got "
                         f"{type(model).__name__}")
    return model


def load_dinov3(variant: str = "dinov3_vitb16", checkpoint=None, device=None, cache_dir=None, **overrides):
    """Build the timm DINOv3 ``variant`` and load an official checkpoint into it.

    Parameters
    ----------
    variant : str
        A DINOv3 registry key (``"dinov3_vits16"``...).
    checkpoint : str or os.PathLike, optional
        A file (or a folder holding the official file name); default: the cache. The
        official files are gated (see :mod:`.checkpoints`): download them yourself.
    device : str or torch.device, optional
        Where the model goes (CUDA when present).
    cache_dir : str or os.PathLike, optional
        The cache folder to search instead of the default ones.
    **overrides
        ``timm.create_model`` arguments (tests: a tiny model of the same architecture).

    Returns
    -------
    timm.models.eva.Eva
        The model in eval mode (``weights_only=True`` loading).

    Raises
    ------
    FileNotFoundError
        If the checkpoint is nowhere (the message says how to obtain it).
    ValueError
        If ``variant`` is not a DINOv3 variant, or the file is damaged or does not fit it.
    """
    from timm.models.eva import checkpoint_filter_fn

    return load_official("vit", check_choice(variant, "vit_model", DINOV3_VARIANTS),
                         lambda: create_dinov3_model(variant, **overrides), _FIT, checkpoint, cache_dir, device,
                         checkpoint_filter_fn, early=not overrides)


class DinoV3Descriptor(PaddedViTInput):
    """Stage 2: last-block CLS attention and patch keys of a timm DINOv3 ViT on RGB.

    The image is ImageNet-normalised and zero-padded (the ImageNet mean colour) at the bottom
    and right to a multiple of the patch size K = 16, so patch (r, c) covers pixels
    [r*K:(r+1)*K, c*K:(c+1)*K] and N_p = ceil(H/16) * ceil(W/16) (480 x 640: 30 x 40).

    Parameters
    ----------
    model : timm.models.eva.Eva
        A timm DINOv3 ViT (RoPE, a CLS token, square patches, built with
        ``dynamic_img_size=True``), e.g. from :func:`load_dinov3`.
    device : str or torch.device, optional
        Where the model runs; None: CUDA when present, else the CPU.
    name : str, optional
        The name in printouts; default: the architecture, heads and registers.

    Raises
    ------
    ValueError
        If ``model`` is not such a ViT.
    """

    is_standin = False

    def __init__(self, model, device=None, name: str | None = None):
        if not _check_eva(model).dynamic_img_size:
            raise ValueError("model: expected a model built with dynamic_img_size=True (any padded image size)")
        arch = self._bind(model, model.blocks[-1].attn, device)
        registers = self.num_prefix_tokens - 1
        self.name = name or f"DINOv3 {arch} ({self.num_heads} heads, {registers} registers, last block)"

    def _run_blocks(self, x: torch.Tensor) -> None:
        """The forward pass; the last block runs timm's unfused branch (same arithmetic), whose softmax
        its ``attn_drop`` receives (an identity in eval), for the hooks of :meth:`describe`."""
        attn = self.model.blocks[-1].attn
        fused, attn.fused_attn = attn.fused_attn, False
        try:
            self.model.forward_features(x)
        finally:
            attn.fused_attn = fused

    @torch.inference_mode()
    def describe(self, rgb: np.ndarray) -> PatchFeatures:
        """Per-head CLS-to-patch attention and patch keys of the last block for ``rgb`` (H, W, 3) uint8.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image; it is padded at the bottom and right to a multiple of 16.

        Returns
        -------
        PatchFeatures
            ``attention`` (N_h, N_p) float64, each row renormalised over the patches; ``keys``
            (N_h, N_p, d) float32, before RoPE; the patch grid, ``patch_size`` (16),
            ``padded_shape`` and ``attention_mass`` (N_h,) float64.

        Raises
        ------
        ValueError
            If ``rgb`` is not an (H, W, 3) uint8 image.
        """
        x = self.preprocess(rgb)
        attn = self.model.blocks[-1].attn
        out = self._capture(x, probs=attn.attn_drop, keys=attn.k_norm)  # keys: before RoPE rotates them
        return self._features(x, *patch_attention(out["probs"][0, :, 0].float(), out["keys"][0].float(),
                                                  self.num_prefix_tokens))
