"""Tiny random SAM 2.1 and DINOv3 models of the real architectures, and their official file layouts.

* :func:`tiny_sam2` - ``sam2.build_sam.build_sam2`` on the official ``sam2.1_hiera_t.yaml`` with
  hydra overrides that shrink the Hiera trunk (8 wide, 5 blocks) and the neck / decoder
  (32 wide): the module tree and ``state_dict`` layout of the official models.
* :func:`sam2_official_checkpoint` - what the official ``sam2.1_hiera_*.pt`` files hold:
  ``{"model": state_dict}``.
* :func:`tiny_dinov3` - timm's ``vit_small_patch16_dinov3_qkvb`` (patch 16, RoPE, 4 storage
  tokens, layer scale) at width 32 and depth 2, with its q/k projection scaled up so the random
  attention is far from uniform.
* :func:`dinov3_official_state_dict` - its weights written back in the facebookresearch/dinov3
  layout (``storage_tokens``, ``ls1.gamma``, one ``qkv.bias`` with a random k part that the
  official ``bias_mask`` zeroes, ``rope_embed.periods``, ``mask_token``).
"""
from __future__ import annotations

import torch

#: Hydra overrides of the official SAM 2.1 config that make a tiny model of the same architecture.
TINY_SAM2_OVERRIDES = [
    "++model.image_encoder.trunk.embed_dim=8", "++model.image_encoder.trunk.num_heads=1",
    "++model.image_encoder.trunk.stages=[1,1,1,2]", "++model.image_encoder.trunk.global_att_blocks=[4]",
    "++model.image_encoder.neck.backbone_channel_list=[64,32,16,8]", "++model.image_encoder.neck.d_model=32",
    "++model.image_encoder.neck.position_encoding.num_pos_feats=32", "++model.memory_attention.num_layers=1",
]


def tiny_sam2(seed: int = 0):
    """A tiny random SAM 2.1 model built by the official builder (CPU, eval mode).

    Parameters
    ----------
    seed : int, default 0
        The torch seed of the random weights.

    Returns
    -------
    sam2.modeling.sam2_base.SAM2Base
        The model, shrunk by :data:`TINY_SAM2_OVERRIDES`.
    """
    from zisvfm_lite.models.sam2 import create_sam2_model

    torch.manual_seed(seed)
    return create_sam2_model("sam2.1_hiera_tiny", "cpu", TINY_SAM2_OVERRIDES)


def sam2_official_checkpoint(model) -> dict:
    """``model``'s weights as the official SAM 2.1 files store them.

    Parameters
    ----------
    model : torch.nn.Module
        A SAM 2.1 model (e.g. :func:`tiny_sam2`).

    Returns
    -------
    dict
        ``{"model": state_dict}`` (cloned tensors).
    """
    return {"model": {k: v.clone() for k, v in model.state_dict().items()}}


def tiny_dinov3(seed: int = 0, embed_dim: int = 32, depth: int = 2, num_heads: int = 4, qk_gain: float = 8.0,
                variant: str = "dinov3_vits16"):
    """A tiny timm DINOv3 ViT (patch 16, RoPE, 4 registers), random weights, eval mode.

    Parameters
    ----------
    seed : int, default 0
        The torch seed of the random weights.
    embed_dim : int, default 32
        The width.
    depth : int, default 2
        The number of blocks.
    num_heads : int, default 4
        The attention heads.
    qk_gain : float, default 8.0
        The factor the q/k projection weights are scaled by (sharper attention).
    variant : str, default "dinov3_vits16"
        The architecture; ``"dinov3_vits16plus"`` gives the SwiGLU feed-forward of the S+ and H+ models.

    Returns
    -------
    timm.models.eva.Eva
        The model in eval mode, without a classifier head.
    """
    from zisvfm_lite.models.dinov3 import create_dinov3_model

    torch.manual_seed(seed)
    model = create_dinov3_model(variant, embed_dim=embed_dim, depth=depth, num_heads=num_heads)
    with torch.no_grad():  # sharpen the random attention so tests can tell heads and tokens apart
        for block in model.blocks:
            block.attn.qkv.weight[: 2 * embed_dim] *= qk_gain
            block.attn.q_bias.normal_(0, 0.5)
            block.attn.v_bias.normal_(0, 0.5)
        model.cls_token.normal_(0, 1)
        model.reg_token.normal_(0, 1)
    return model.eval()


def dinov3_official_state_dict(model, seed: int = 1) -> dict:
    """``model``'s weights in the facebookresearch/dinov3 checkpoint layout.

    Parameters
    ----------
    model : timm.models.eva.Eva
        A model as :func:`tiny_dinov3` builds it.
    seed : int, default 1
        Seeds the random k bias, ``rope_embed.periods`` and ``mask_token``.

    Returns
    -------
    dict of str to torch.Tensor
        The state dict in the official layout.
    """
    generator = torch.Generator().manual_seed(seed)
    state = {}
    swiglu = any(".mlp.fc1_g." in key for key in model.state_dict())
    for key, value in model.state_dict().items():
        if key.endswith("attn.q_bias") or key.endswith("attn.v_bias"):
            continue
        key = key.replace("reg_token", "storage_tokens").replace("gamma_1", "ls1.gamma").replace("gamma_2", "ls2.gamma")
        if swiglu:  # the official SwiGLU names (S+ and H+)
            key = key.replace("mlp.fc1_g", "mlp.w1").replace("mlp.fc1_x", "mlp.w2").replace("mlp.fc2", "mlp.w3")
        state[key] = value.clone()
    for i, block in enumerate(model.blocks):
        q, v = block.attn.q_bias.detach(), block.attn.v_bias.detach()
        k = torch.randn(q.shape, generator=generator)  # masked out by the official bias_mask
        state[f"blocks.{i}.attn.qkv.bias"] = torch.cat([q, k, v])
        mask = [torch.ones_like(q), torch.zeros_like(k), torch.ones_like(v)]
        state[f"blocks.{i}.attn.qkv.bias_mask"] = torch.cat(mask)
    head_dim = model.embed_dim // model.blocks[0].attn.num_heads
    state["rope_embed.periods"] = torch.rand(head_dim // 4, generator=generator) + 1
    state["mask_token"] = torch.randn(1, model.embed_dim, generator=generator)
    return state
