"""Tiny random SAM and DINOv2 models for tests and benchmarks (no weights, CPU, fast).

* :func:`tiny_sam_official` - segment-anything's own builder ``_build_sam`` with a one-block,
  16-wide image encoder: the exact module tree (and ``state_dict`` layout) of the official
  models, with SAM's full-size prompt encoder and mask decoder (256 wide, slow on a CPU:
  about 0.3 s per decoded prompt on two cores).
* :func:`tiny_sam` - the same classes (``ImageEncoderViT``, ``PromptEncoder``,
  ``MaskDecoder``, ``TwoWayTransformer``, ``Sam``) assembled with a 32-wide decoder, for
  behaviour tests that decode many prompts. The encoder still runs at SAM's fixed
  1024 x 1024 input, as every SAM does.
* :func:`tiny_dinov2` - a timm ``VisionTransformer`` configured like timm's DINOv2 models
  (patch 14, layer scale, ``reg_tokens`` with ``no_embed_class=True``, ``dynamic_img_size``),
  with its q/k projection scaled up so the random attention is far from uniform.
* :func:`dinov2_official_state_dict` - a timm DINOv2 state dict written back in the layout of
  the official hub checkpoints (``register_tokens``, ``mask_token``, CLS position inside
  ``pos_embed``), to test the loader's key mapping.
"""
from __future__ import annotations

from functools import partial

import numpy as np
import torch


def tiny_sam_official(seed: int = 0, embed_dim: int = 16, depth: int = 1, num_heads: int = 2):
    """``segment_anything.build_sam._build_sam`` with a tiny encoder (official layout).

    Parameters
    ----------
    seed : int, default 0
        The torch seed of the random weights.
    embed_dim : int, default 16
        The image encoder's width.
    depth : int, default 1
        The image encoder's number of blocks.
    num_heads : int, default 2
        The image encoder's attention heads.

    Returns
    -------
    segment_anything.modeling.Sam
        The model in eval mode.
    """
    from segment_anything.build_sam import _build_sam

    torch.manual_seed(seed)
    return _build_sam(encoder_embed_dim=embed_dim, encoder_depth=depth, encoder_num_heads=num_heads,
                      encoder_global_attn_indexes=(), checkpoint=None).eval()


def tiny_sam(seed: int = 0, embed_dim: int = 16, prompt_dim: int = 32):
    """SAM from segment-anything's modeling classes, small encoder and small decoder.

    Parameters
    ----------
    seed : int, default 0
        The torch seed of the random weights.
    embed_dim : int, default 16
        The image encoder's width.
    prompt_dim : int, default 32
        The width of the encoder's output, the prompt encoder and the mask decoder.

    Returns
    -------
    segment_anything.modeling.Sam
        The model in eval mode.
    """
    from segment_anything.modeling import ImageEncoderViT, MaskDecoder, PromptEncoder, Sam, TwoWayTransformer

    torch.manual_seed(seed)
    sam = Sam(
        image_encoder=ImageEncoderViT(img_size=1024, patch_size=16, embed_dim=embed_dim, depth=1, num_heads=2,
                                      mlp_ratio=2, out_chans=prompt_dim, qkv_bias=True,
                                      norm_layer=partial(torch.nn.LayerNorm, eps=1e-6), use_rel_pos=True,
                                      window_size=14, global_attn_indexes=()),
        prompt_encoder=PromptEncoder(embed_dim=prompt_dim, image_embedding_size=(64, 64),
                                     input_image_size=(1024, 1024), mask_in_chans=4),
        mask_decoder=MaskDecoder(transformer_dim=prompt_dim, num_multimask_outputs=3,
                                 transformer=TwoWayTransformer(depth=1, embedding_dim=prompt_dim, mlp_dim=64,
                                                               num_heads=2),
                                 iou_head_depth=2, iou_head_hidden_dim=32),
        pixel_mean=[123.675, 116.28, 103.53], pixel_std=[58.395, 57.12, 57.375])
    return sam.eval()


def tiny_dinov2(reg_tokens: int = 4, seed: int = 0, embed_dim: int = 32, depth: int = 2, num_heads: int = 4,
                img_size: int = 56, qk_gain: float = 8.0):
    """A timm DINOv2-style ViT (patch 14) with ``reg_tokens`` registers, random weights.

    Parameters
    ----------
    reg_tokens : int, default 4
        The number of register tokens (0: none, the class token then has a position).
    seed : int, default 0
        The torch seed of the random weights.
    embed_dim : int, default 32
        The width.
    depth : int, default 2
        The number of blocks.
    num_heads : int, default 4
        The attention heads.
    img_size : int, default 56
        The nominal input size (any size works: ``dynamic_img_size``).
    qk_gain : float, default 8.0
        The factor the q/k projection weights are scaled by (sharper attention).

    Returns
    -------
    timm.models.vision_transformer.VisionTransformer
        The model in eval mode, without a classifier head.
    """
    from timm.models.vision_transformer import VisionTransformer

    torch.manual_seed(seed)
    model = VisionTransformer(img_size=img_size, patch_size=14, embed_dim=embed_dim, depth=depth,
                              num_heads=num_heads, init_values=1.0, reg_tokens=reg_tokens,
                              no_embed_class=reg_tokens > 0, dynamic_img_size=True, num_classes=0)
    with torch.no_grad():  # sharpen the random attention so tests can tell heads and tokens apart
        for block in model.blocks:
            block.attn.qkv.weight[: 2 * embed_dim] *= qk_gain
        model.cls_token.normal_(0, 1)
        if model.reg_token is not None:
            model.reg_token.normal_(0, 1)
        model.pos_embed.normal_(0, 1)
    return model.eval()


def dinov2_official_state_dict(model, seed: int = 1) -> dict:
    """``model``'s weights in the official DINOv2 hub layout (facebookresearch/dinov2).

    Official models keep one ``pos_embed`` entry for the CLS token and add it to
    ``cls_token``; timm's register models hold ``cls_token + pos_embed[:, 0]`` instead, so a
    random CLS position is split off here. Registers are ``register_tokens`` and the
    iBOT ``mask_token`` (1, D) is present (the loader must drop it).

    Parameters
    ----------
    model : timm.models.vision_transformer.VisionTransformer
        A model as :func:`tiny_dinov2` builds it.
    seed : int, default 1
        Seeds the random CLS position and ``mask_token``.

    Returns
    -------
    dict of str to torch.Tensor
        The state dict in the official layout.
    """
    generator = torch.Generator().manual_seed(seed)
    state = {k: v.clone() for k, v in model.state_dict().items()}
    dim = model.embed_dim
    if model.reg_token is not None:
        cls_pos = torch.randn(1, 1, dim, generator=generator)
        state["cls_token"] = state["cls_token"] - cls_pos
        state["pos_embed"] = torch.cat([cls_pos, state["pos_embed"]], dim=1)
        state["register_tokens"] = state.pop("reg_token")
    state["mask_token"] = torch.randn(1, dim, generator=generator)
    return state


def blob_image(height: int = 96, width: int = 128, seed: int = 0) -> np.ndarray:
    """A uint8 RGB test image: two flat rectangles on a noisy background.

    Parameters
    ----------
    height : int, default 96
        The image height.
    width : int, default 128
        The image width.
    seed : int, default 0
        Seeds the background noise.

    Returns
    -------
    numpy.ndarray of uint8, shape (height, width, 3)
        The image.
    """
    rng = np.random.default_rng(seed)
    image = rng.integers(0, 40, (height, width, 3)).astype(np.uint8)
    image[height // 6: height // 2, width // 8: width // 2] = (200, 60, 40)
    image[height // 2: 5 * height // 6, width // 2: 7 * width // 8] = (30, 160, 220)
    return image
