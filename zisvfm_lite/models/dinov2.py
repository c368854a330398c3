"""DINOv2 (through ``timm``) as ZISVFM's stage-2 patch descriptor (Sec. III-D).

:class:`DinoV2Descriptor` runs a timm DINOv2 ViT on the RGB image and reads its **last**
attention block: the CLS-to-patch attention of every head after the softmax, and the key
vectors of the patch tokens per head. The CLS and register tokens (timm's
``num_prefix_tokens``) are left out of both.

The query/key/value projections are captured by a forward hook on
``blocks[-1].attn.qkv`` and the attention is recomputed from them here
(``softmax(q k^T * scale)``), because timm's fused ``scaled_dot_product_attention`` never
materialises the attention matrix.

Known difference from the official ``facebookresearch/dinov2`` code: when the image grid is
not 37 x 37, timm resamples the position embeddings bicubically with anti-aliasing, the
official code without it, so features differ slightly (not in kind) at other input sizes.
"""
from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from ..validation import as_rgb_image
from .checkpoints import (DINOV2_VARIANTS, check_state_dict_fits, checkpoint_spec, load_state_dict_file,
                          resolve_checkpoint, resolve_device)
from .interfaces import PatchFeatures

#: The official DINOv2 weights are trained at 518 px (a 37 x 37 patch grid); models are built
#: at that size so an official ``pos_embed`` loads without resampling, and with
#: ``dynamic_img_size=True`` so timm resamples it to each image's grid at run time.
DINOV2_PRETRAIN_SIZE = 518

_WIDTHS = {384: "vits14", 768: "vitb14", 1024: "vitl14", 1536: "vitg14"}


def create_dinov2_model(variant: str = "vitb14_reg"):
    """A randomly initialised timm DINOv2 ViT of ``variant`` (see ``DINOV2_VARIANTS``)."""
    import timm

    if variant not in DINOV2_VARIANTS:
        raise ValueError(f"dinov2_variant: expected one of {sorted(DINOV2_VARIANTS)}, got {variant!r}")
    return timm.create_model(DINOV2_VARIANTS[variant], pretrained=False, num_classes=0,
                             img_size=DINOV2_PRETRAIN_SIZE, dynamic_img_size=True)


def _describe_state(state: dict) -> tuple[int | None, bool]:
    """(embedding width, has registers) of an official or timm-layout DINOv2 state dict."""
    weight = state.get("patch_embed.proj.weight")
    width = None if weight is None else int(weight.shape[0])
    return width, ("register_tokens" in state or "reg_token" in state)


def _variant_name(width, registers) -> str:
    base = _WIDTHS.get(width, f"a ViT of width {width}")
    return base + ("_reg" if registers and width in _WIDTHS else (" with registers" if registers else ""))


def load_dinov2_state_dict(model, state: dict, file_label: str = "state dict", expected: str | None = None):
    """Load a DINOv2 state dict into a timm ViT.

    Accepts the official hub layout (``cls_token``, ``pos_embed`` with a CLS entry,
    ``register_tokens``, ``mask_token``, ``blocks.N.ls1.gamma``...) and timm's own layout.
    The mapping is timm's ``checkpoint_filter_fn`` (register_tokens -> ``reg_token``, the
    CLS position folded into ``cls_token`` for ``no_embed_class`` models, ``mask_token``
    dropped, ``pos_embed`` resampled if the grid differs). A checkpoint of another variant
    raises a one-sentence ValueError.
    """
    from timm.models.vision_transformer import checkpoint_filter_fn

    own_width, own_regs = model.embed_dim, getattr(model, "num_reg_tokens", 0) > 0
    expected = expected or _variant_name(own_width, own_regs)
    width, regs = _describe_state(state)
    if width is None:
        raise ValueError(f"{file_label} is not a DINOv2 checkpoint (no 'patch_embed.proj.weight'); "
                         f"expected DINOv2 {expected}")
    if (width, regs) != (own_width, own_regs):
        raise ValueError(f"{file_label} holds DINOv2 {_variant_name(width, regs)} weights, not the expected "
                         f"DINOv2 {expected}")
    try:
        converted = checkpoint_filter_fn(dict(state), model)
    except (RuntimeError, ValueError, AssertionError, KeyError) as exc:
        raise ValueError(f"{file_label} could not be converted to the timm layout of DINOv2 {expected} "
                         f"({type(exc).__name__})") from exc
    check_state_dict_fits(model, converted, file_label, f"DINOv2 {expected}")
    model.load_state_dict(converted, strict=True)
    return model


def load_dinov2(variant: str = "vitb14_reg", checkpoint=None, device=None, cache_dir=None):
    """Build the timm DINOv2 ``variant`` and load the official hub checkpoint into it.

    ``checkpoint``: a file (or a folder holding the official file name); default: the cache.
    Returns the model in eval mode on ``device`` (CUDA when present).
    """
    spec = checkpoint_spec("dinov2", variant)
    path = resolve_checkpoint("dinov2", variant, checkpoint, cache_dir)
    state = load_state_dict_file(path, spec.label, spec.fetch_command(cache_dir))
    state = state.get("model", state)
    width, regs = _describe_state(state)
    if width is not None and _variant_name(width, regs) != variant:  # fail before building a big model
        raise ValueError(f"{path.name} holds DINOv2 {_variant_name(width, regs)} weights, not the expected "
                         f"DINOv2 {variant}")
    model = create_dinov2_model(variant)
    load_dinov2_state_dict(model, state, path.name, variant)
    return model.to(resolve_device(device)).eval()


def cls_patch_attention(qkv: torch.Tensor, num_heads: int, scale: float, num_prefix_tokens: int,
                        q_norm=None, k_norm=None):
    """CLS-to-patch attention and patch keys of one attention block (Sec. III-D, the a_i and F).

    qkv: (1, N, 3 * N_h * d), the output of the block's ``qkv`` projection for N tokens
    ordered [CLS, registers..., patches...]. Computes ``softmax(q k^T * scale)`` for the CLS
    query only (the CLS row of the full attention matrix; the other rows are not needed),
    drops the ``num_prefix_tokens`` CLS/register columns and renormalises each head's row
    over the patches. Returns ``attention`` (N_h, N_p), ``keys`` (N_h, N_p, d) and
    ``attention_mass`` (N_h,), the share of each head's CLS attention that fell on patches.
    """
    _, n_tokens, width = qkv.shape
    head_dim = width // (3 * num_heads)
    q, k, _ = qkv.reshape(1, n_tokens, 3, num_heads, head_dim).permute(2, 0, 3, 1, 4).unbind(0)
    if q_norm is not None:
        q = q_norm(q)
    if k_norm is not None:
        k = k_norm(k)
    q, k = q[0].float(), k[0].float()  # (N_h, N, d)
    logits = torch.einsum("hd,hnd->hn", q[:, 0] * scale, k)
    full = logits.softmax(dim=-1)  # (N_h, N): the CLS row of the attention matrix of each head
    patches = full[:, num_prefix_tokens:]
    mass = patches.sum(dim=-1)
    return patches / mass[:, None], k[:, num_prefix_tokens:], mass


class DinoV2Descriptor:
    """Stage 2: last-block CLS attention and patch keys of a timm DINOv2 ViT on RGB.

    The image is normalised with the ImageNet mean/std and **padded at the bottom and right**
    to a multiple of the patch size K = 14 (with zeros after normalisation, i.e. the ImageNet
    mean colour, as the authors' code does), so patch (r, c) covers pixels
    [r*K:(r+1)*K, c*K:(c+1)*K] of the original image and N_p = ceil(H/14) * ceil(W/14).
    The model must accept that size: models from :func:`create_dinov2_model` /
    :func:`load_dinov2` are built with ``dynamic_img_size=True``.
    """

    is_standin = False

    def __init__(self, model, device=None, name: str | None = None):
        from timm.data import IMAGENET_DEFAULT_MEAN, IMAGENET_DEFAULT_STD
        from timm.models.vision_transformer import VisionTransformer

        if not isinstance(model, VisionTransformer):
            raise ValueError(f"model: expected a timm VisionTransformer (DINOv2), got {type(model).__name__}")
        if getattr(model, "cls_token", None) is None:
            raise ValueError("model: expected a ViT with a CLS token (DINOv2), this one has none")
        attn = model.blocks[-1].attn
        if not hasattr(attn, "qkv") or not hasattr(attn, "num_heads"):
            raise ValueError("model: expected the last block's attention to have a fused 'qkv' projection")
        patch = model.patch_embed.patch_size
        if patch[0] != patch[1]:
            raise ValueError(f"model: expected square patches, got {patch}")
        self.device = resolve_device(device)
        self.model = model.to(self.device).eval()
        self.patch_size = int(patch[0])
        self.num_heads = int(attn.num_heads)
        self.num_prefix_tokens = int(model.num_prefix_tokens)
        self._mean = torch.tensor(IMAGENET_DEFAULT_MEAN, device=self.device).view(3, 1, 1)
        self._std = torch.tensor(IMAGENET_DEFAULT_STD, device=self.device).view(3, 1, 1)
        arch = (getattr(model, "pretrained_cfg", None) or {}).get("architecture") or type(model).__name__
        self.name = name or (f"DINOv2 {arch} ({self.num_heads} heads, "
                             f"{getattr(model, 'num_reg_tokens', 0)} registers, last block)")

    def padded_shape(self, height: int, width: int) -> tuple[int, int]:
        """(H, W) rounded up to multiples of the patch size."""
        k = self.patch_size
        return -(-height // k) * k, -(-width // k) * k

    def preprocess(self, rgb: np.ndarray) -> torch.Tensor:
        """(1, 3, H_pad, W_pad) float tensor: ImageNet-normalised RGB, zero-padded bottom/right."""
        image = as_rgb_image(rgb, "rgb")
        height, width = image.shape[:2]
        x = torch.from_numpy(np.ascontiguousarray(image)).to(self.device).permute(2, 0, 1).float() / 255.0
        x = (x - self._mean) / self._std
        pad_h, pad_w = self.padded_shape(height, width)
        return F.pad(x, (0, pad_w - width, 0, pad_h - height), value=0.0)[None]

    def describe(self, rgb: np.ndarray) -> PatchFeatures:
        """Per-head CLS-to-patch attention and patch keys of the last block for ``rgb`` (H, W, 3) uint8."""
        x = self.preprocess(rgb)
        padded = tuple(x.shape[-2:])
        if not self.model.dynamic_img_size and tuple(self.model.patch_embed.img_size) != padded:
            raise ValueError(f"model: built for {tuple(self.model.patch_embed.img_size)} px input, the padded "
                             f"image is {padded}; build it with timm.create_model(..., dynamic_img_size=True)")
        attn = self.model.blocks[-1].attn
        captured = {}
        hook = attn.qkv.register_forward_hook(lambda module, args, output: captured.__setitem__("qkv", output))
        try:
            with torch.inference_mode():
                self.model.forward_features(x)
                attention, keys, mass = cls_patch_attention(
                    captured["qkv"], self.num_heads, float(attn.scale), self.num_prefix_tokens,
                    attn.q_norm, attn.k_norm)
        finally:
            hook.remove()
        k = self.patch_size
        grid = (padded[0] // k, padded[1] // k)
        return PatchFeatures(attention=attention.cpu().numpy().astype(np.float64),
                             keys=keys.cpu().numpy().astype(np.float32),
                             grid_shape=grid, patch_size=k, padded_shape=padded,
                             attention_mass=mass.cpu().numpy().astype(np.float64))
