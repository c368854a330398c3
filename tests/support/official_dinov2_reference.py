"""The official DINOv2 forward, written for the tests from the published source, and random
checkpoints in the official hub format.

Reference: facebookresearch/dinov2, ``dinov2/models/vision_transformer.py``
(``DinoVisionTransformer.prepare_tokens_with_masks`` and ``interpolate_pos_encoding``),
``dinov2/layers/block.py``, ``attention.py``, ``mlp.py``, ``swiglu_ffn.py``,
``layer_scale.py`` and the hub builders ``dinov2/hub/backbones.py``. This is an
independent functional re-implementation (plain torch on the state dict, float64), not the
kit's timm path, so the two can be compared:

* tokens: a 14 x 14 stride-14 convolution, the CLS token in front, then
  ``interpolate_pos_encoding`` added to [CLS, patches], then the registers inserted after
  the CLS token (they get no position);
* block: ``x + ls1 * attn(norm1(x))`` then ``x + ls2 * ffn(norm2(x))``, LayerNorm eps 1e-6,
  ``attn = softmax(q * d^-0.5 @ k^T)``, ffn = fc2(GELU(fc1)) or, for ViT-g,
  SwiGLU ``w3(silu(x1) * x2)`` with ``x1, x2 = w12(x).chunk(2)``.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F

#: Tiny stand-ins of every DINOv2 variant: the real number of heads, 4 dimensions per head,
#: two blocks; ViT-g keeps its SwiGLU feed-forward. ``_reg`` variants add 4 registers.
TINY_VARIANTS = {
    "vits14": dict(num_heads=6, ffn="mlp"),
    "vitb14": dict(num_heads=12, ffn="mlp"),
    "vitl14": dict(num_heads=16, ffn="mlp"),
    "vitg14": dict(num_heads=24, ffn="swiglu"),
}
HEAD_DIM = 4
DEPTH = 2
PATCH = 14
OFFICIAL_GRID = 37  # the 518 px position table of every official checkpoint

#: (antialias, interpolate_offset) of the hub builders: without registers the defaults of
#: ``_make_dinov2_model``; the ``dinov2_*_reg`` builders pass antialias=True, offset=0.0.
HUB_INTERPOLATION = {False: (False, 0.1), True: (True, 0.0)}
#: The authors' ``model/dinov2.py`` (Yinmlmaoliang/zisvfm): ``w0 + 0.1``, no antialias, always.
RELEASED_INTERPOLATION = (False, 0.1)


def tiny_config(variant: str) -> dict:
    """embed_dim, num_heads, depth, ffn, registers of the tiny model of ``variant``."""
    base = TINY_VARIANTS[variant.removesuffix("_reg")]
    return dict(embed_dim=base["num_heads"] * HEAD_DIM, num_heads=base["num_heads"], depth=DEPTH,
                ffn=base["ffn"], registers=4 if variant.endswith("_reg") else 0)


def swiglu_hidden(embed_dim: int) -> int:
    """Hidden width of the official ``SwiGLUFFNFused`` for mlp_ratio 4 (a multiple of 8)."""
    return (int(4 * embed_dim * 2 / 3) + 7) // 8 * 8


def official_state_dict(variant: str, seed: int = 0, embed_dim: int | None = None, num_heads: int | None = None,
                        depth: int | None = None, qk_gain: float = 1.7) -> dict:
    """A random state dict with the keys and shapes of an official hub file of ``variant``.

    ``cls_token`` (1, 1, D), ``pos_embed`` (1, 1 + 37 * 37, D), ``mask_token`` (1, D),
    ``register_tokens`` (1, 4, D) for ``_reg``, ``patch_embed.proj``, ``blocks.N.{norm1,
    attn.qkv, attn.proj, ls1.gamma, norm2, mlp.fc1/fc2 or mlp.w12/w3, ls2.gamma}``, ``norm``.
    The q/k weights are scaled by ``qk_gain`` so the attention is far from uniform, and the
    position table is large next to the patch embedding, so resampling it matters.
    Sizes default to :func:`tiny_config`.
    """
    cfg = tiny_config(variant)
    dim = embed_dim or cfg["embed_dim"]
    depth = depth or cfg["depth"]
    g = torch.Generator().manual_seed(seed)

    def rand(*shape, std=1.0, mean=0.0):
        return torch.randn(*shape, generator=g) * std + mean

    state = {"cls_token": rand(1, 1, dim), "pos_embed": rand(1, 1 + OFFICIAL_GRID ** 2, dim),
             "mask_token": rand(1, dim), "patch_embed.proj.weight": rand(dim, 3, PATCH, PATCH, std=0.05),
             "patch_embed.proj.bias": rand(dim, std=0.1)}
    if cfg["registers"]:
        state["register_tokens"] = rand(1, cfg["registers"], dim)
    def linear(name, out_features, in_features, gain=1.0):
        state[name + ".weight"] = rand(out_features, in_features, std=gain / math.sqrt(in_features))
        state[name + ".bias"] = rand(out_features, std=0.1)

    for i in range(depth):
        p = f"blocks.{i}."
        for norm in ("norm1", "norm2"):
            state[p + norm + ".weight"], state[p + norm + ".bias"] = rand(dim, std=0.1, mean=1.0), rand(dim, std=0.1)
        linear(p + "attn.qkv", 3 * dim, dim)
        state[p + "attn.qkv.weight"][: 2 * dim] *= qk_gain
        linear(p + "attn.proj", dim, dim)
        state[p + "ls1.gamma"], state[p + "ls2.gamma"] = rand(dim, std=0.2, mean=0.5), rand(dim, std=0.2, mean=0.5)
        if cfg["ffn"] == "swiglu":
            hidden = swiglu_hidden(dim)
            linear(p + "mlp.w12", 2 * hidden, dim)
            linear(p + "mlp.w3", dim, hidden)
        else:
            linear(p + "mlp.fc1", 4 * dim, dim)
            linear(p + "mlp.fc2", dim, 4 * dim)
    state["norm.weight"], state["norm.bias"] = rand(dim, std=0.1, mean=1.0), rand(dim, std=0.1)
    return state


def official_interpolate_pos_encoding(pos_embed, n_patch_tokens: int, pixel_hw, patch_size: int,
                                      antialias: bool, offset: float):
    """``interpolate_pos_encoding``: (1, 1 + M*M, D) -> (1, 1 + h*w, D) for an image of pixel_hw."""
    n = pos_embed.shape[1] - 1
    height, width = pixel_hw  # the source calls them (w, h): B, nc, w, h = x.shape
    if n_patch_tokens == n and height == width:
        return pos_embed
    dim = pos_embed.shape[-1]
    rows, cols = height // patch_size, width // patch_size
    side = int(math.sqrt(n))
    assert side * side == n
    grid = pos_embed[:, 1:].reshape(1, side, side, dim).permute(0, 3, 1, 2)
    if offset:  # the source's "historical kludge": a scale factor, used for the sampling positions too
        kwargs = {"scale_factor": (float(rows + offset) / side, float(cols + offset) / side)}
    else:
        kwargs = {"size": (rows, cols)}
    grid = F.interpolate(grid, mode="bicubic", antialias=antialias, **kwargs)
    assert tuple(grid.shape[-2:]) == (rows, cols)
    grid = grid.permute(0, 2, 3, 1).reshape(1, -1, dim)
    return torch.cat([pos_embed[:, :1], grid], dim=1)


def _ffn(state, prefix, x):
    if prefix + "mlp.w12.weight" in state:
        x1, x2 = F.linear(x, state[prefix + "mlp.w12.weight"], state[prefix + "mlp.w12.bias"]).chunk(2, dim=-1)
        return F.linear(F.silu(x1) * x2, state[prefix + "mlp.w3.weight"], state[prefix + "mlp.w3.bias"])
    hidden = F.gelu(F.linear(x, state[prefix + "mlp.fc1.weight"], state[prefix + "mlp.fc1.bias"]))
    return F.linear(hidden, state[prefix + "mlp.fc2.weight"], state[prefix + "mlp.fc2.bias"])


def official_last_block(state: dict, image: torch.Tensor, num_heads: int, antialias: bool, offset: float):
    """The official model's last-block attention for ``image`` (1, 3, H, W), H, W multiples of 14.

    Returns (cls_row, keys, n_prefix) in float64: ``cls_row`` (N_h, N) the CLS query's row of
    each head's softmax attention over all N tokens [CLS, registers..., patches...],
    ``keys`` (N_h, N, d) the keys of the last block, ``n_prefix`` = 1 + registers.
    """
    s = {k: v.double() for k, v in state.items()}
    dim = s["cls_token"].shape[-1]
    depth = 1 + max(int(k.split(".")[1]) for k in s if k.startswith("blocks."))
    x = F.conv2d(image.double(), s["patch_embed.proj.weight"], s["patch_embed.proj.bias"], stride=PATCH)
    x = torch.cat([s["cls_token"], x.flatten(2).transpose(1, 2)], dim=1)
    x = x + official_interpolate_pos_encoding(s["pos_embed"], x.shape[1] - 1, image.shape[-2:], PATCH,
                                              antialias, offset)
    if "register_tokens" in s:
        x = torch.cat([x[:, :1], s["register_tokens"], x[:, 1:]], dim=1)
    n_prefix = 1 + (s["register_tokens"].shape[1] if "register_tokens" in s else 0)
    head_dim = dim // num_heads
    for i in range(depth):
        p = f"blocks.{i}."
        y = F.layer_norm(x, (dim,), s[p + "norm1.weight"], s[p + "norm1.bias"], eps=1e-6)
        qkv = F.linear(y, s[p + "attn.qkv.weight"], s[p + "attn.qkv.bias"])
        q, k, v = qkv[0].reshape(-1, 3, num_heads, head_dim).permute(1, 2, 0, 3)  # (N_h, N, d) each
        if i == depth - 1:
            row = ((q[:, :1] * head_dim ** -0.5) @ k.transpose(-2, -1)).softmax(dim=-1)[:, 0]
            return row, k, n_prefix
        heads = [((q[h] * head_dim ** -0.5) @ k[h].T).softmax(dim=-1) @ v[h] for h in range(num_heads)]
        out = torch.cat(heads, dim=-1)[None]  # (1, N, D): heads side by side, as transpose(1, 2).reshape
        x = x + s[p + "ls1.gamma"] * F.linear(out, s[p + "attn.proj.weight"], s[p + "attn.proj.bias"])
        y = F.layer_norm(x, (dim,), s[p + "norm2.weight"], s[p + "norm2.bias"], eps=1e-6)
        x = x + s[p + "ls2.gamma"] * _ffn(s, p, y)
    raise ValueError("state: no blocks")
