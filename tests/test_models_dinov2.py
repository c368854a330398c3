"""DINOv2 descriptor (stage 2) on tiny random timm ViTs, no weights."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

pytest.importorskip("timm")

from tiny_models import blob_image, tiny_dinov2  # noqa: E402

from zisvfm_lite.models.dinov2 import DinoV2Descriptor, cls_patch_attention  # noqa: E402
from zisvfm_lite.models.interfaces import PatchDescriptor  # noqa: E402

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406])
IMAGENET_STD = np.array([0.229, 0.224, 0.225])


@pytest.fixture(scope="module")
def model():
    return tiny_dinov2(reg_tokens=4)


def _last_block_input(model, x):
    """Tokens entering the last block, captured by a pre-hook on the block itself."""
    seen = {}
    handle = model.blocks[-1].register_forward_pre_hook(lambda module, args: seen.__setitem__("x", args[0]))
    try:
        with torch.no_grad():
            model.forward_features(x)
    finally:
        handle.remove()
    return seen["x"][0].double()


def _manual_cls_attention(model, x, n_prefix):
    """The last block's attention recomputed by hand from its LayerNorm and qkv weights."""
    with torch.no_grad():
        return _manual(model, x, n_prefix)


def _manual(model, x, n_prefix):
    tokens = _last_block_input(model, x)  # (N, C)
    block = model.blocks[-1]
    h = F.layer_norm(tokens, tokens.shape[-1:], block.norm1.weight.double(), block.norm1.bias.double(),
                     block.norm1.eps)
    qkv = h @ block.attn.qkv.weight.double().T + block.attn.qkv.bias.double()
    n_heads = block.attn.num_heads
    d = tokens.shape[-1] // n_heads
    q, k = qkv[:, :n_heads * d], qkv[:, n_heads * d: 2 * n_heads * d]
    attn, keys, mass = [], [], []
    for head in range(n_heads):
        qh, kh = q[:, head * d:(head + 1) * d], k[:, head * d:(head + 1) * d]
        full = torch.softmax(qh @ kh.T / math.sqrt(d), dim=-1)  # (N, N)
        row = full[0, n_prefix:]
        attn.append(row / row.sum())
        mass.append(row.sum())
        keys.append(kh[n_prefix:])
    return torch.stack(attn).numpy(), torch.stack(keys).numpy(), torch.stack(mass).numpy()


def test_shapes_padding_and_normalisation(model):
    desc = DinoV2Descriptor(model, device="cpu")
    assert isinstance(desc, PatchDescriptor) and not desc.is_standin and desc.patch_size == 14
    rgb = blob_image(100, 150)
    feats = desc.describe(rgb)
    n_p = math.ceil(100 / 14) * math.ceil(150 / 14)
    assert feats.grid_shape == (8, 11) and feats.padded_shape == (112, 154) and n_p == 88
    assert feats.attention.shape == (4, n_p) and feats.keys.shape == (4, n_p, 8)
    np.testing.assert_allclose(feats.attention.sum(axis=1), 1.0, atol=1e-6)
    assert (feats.attention > 0).all()
    assert np.all((feats.attention_mass > 0) & (feats.attention_mass < 1))  # CLS/registers took the rest
    x = desc.preprocess(rgb)[0].numpy()
    expected = (rgb / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
    np.testing.assert_allclose(x[:, :100, :150].transpose(1, 2, 0), expected, atol=1e-5)
    assert not x[:, 100:, :].any() and not x[:, :, 150:].any()  # padded at the bottom and the right only


def test_no_padding_when_already_a_multiple_of_14(model):
    feats = DinoV2Descriptor(model).describe(blob_image(56, 84))
    assert feats.grid_shape == (4, 6) and feats.padded_shape == (56, 84) and feats.attention.shape == (4, 24)


def test_attention_equals_manual_recomputation_without_register_columns(model):
    desc = DinoV2Descriptor(model)
    rgb = blob_image(70, 98, seed=3)
    feats = desc.describe(rgb)
    attn, keys, mass = _manual_cls_attention(model, desc.preprocess(rgb), n_prefix=5)
    np.testing.assert_allclose(feats.attention, attn, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(feats.keys, keys, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(feats.attention_mass, mass, rtol=1e-4)
    assert feats.attention.max() > 3 * feats.attention.min()  # a peaked, not uniform, attention
    # dropping only the CLS column would keep 4 register columns and their share of the attention
    wrong, _, wrong_mass = _manual_cls_attention(model, desc.preprocess(rgb), n_prefix=1)
    assert wrong.shape[1] == feats.attention.shape[1] + 4
    assert np.all(wrong_mass > feats.attention_mass + 1e-3)


def test_attention_equals_timms_own_unfused_attention_matrix(model):
    desc = DinoV2Descriptor(model)
    rgb = blob_image(42, 56, seed=4)
    attn_module = model.blocks[-1].attn
    fused = attn_module.fused_attn
    seen = {}
    handle = attn_module.attn_drop.register_forward_hook(lambda m, args, out: seen.__setitem__("attn", out))
    try:
        attn_module.fused_attn = False  # timm's eager path materialises softmax(q k^T * scale)
        feats_eager = desc.describe(rgb)
        attn_module.fused_attn = True
        feats_fused = desc.describe(rgb)
    finally:
        attn_module.fused_attn = fused
        handle.remove()
    row = seen["attn"][0, :, 0, 5:].numpy()
    np.testing.assert_allclose(feats_eager.attention, row / row.sum(axis=1, keepdims=True), rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(feats_fused.attention, feats_eager.attention, rtol=1e-6)


def test_registers_change_nothing_in_the_shapes():
    with_regs, without = tiny_dinov2(reg_tokens=4), tiny_dinov2(reg_tokens=0)
    assert (with_regs.num_prefix_tokens, without.num_prefix_tokens) == (5, 1)
    rgb = blob_image(60, 90)
    a, b = DinoV2Descriptor(with_regs).describe(rgb), DinoV2Descriptor(without).describe(rgb)
    assert a.attention.shape == b.attention.shape == (4, 5 * 7) and a.keys.shape == b.keys.shape
    attn, _, _ = _manual_cls_attention(without, DinoV2Descriptor(without).preprocess(rgb), n_prefix=1)
    np.testing.assert_allclose(b.attention, attn, rtol=1e-4, atol=1e-7)


def test_cls_patch_attention_hand_computed():
    # one head, d = 1, tokens [CLS, patch, patch]; q_cls = 1, keys 0, ln2, ln3 -> softmax = (1, 2, 3) / 6
    q = torch.tensor([1.0, 0.0, 0.0])
    k = torch.tensor([0.0, math.log(2), math.log(3)])
    qkv = torch.stack([q, k, torch.zeros(3)], dim=1)[None]  # (1, N=3, 3 * 1 * 1)
    attn, keys, mass = cls_patch_attention(qkv, num_heads=1, scale=1.0, num_prefix_tokens=1)
    np.testing.assert_allclose(attn.numpy(), [[0.4, 0.6]], rtol=1e-6)
    np.testing.assert_allclose(mass.numpy(), [5 / 6], rtol=1e-6)
    np.testing.assert_allclose(keys.numpy()[0, :, 0], [math.log(2), math.log(3)], rtol=1e-6)


def test_descriptor_input_errors(model):
    from timm.models.vision_transformer import VisionTransformer

    desc = DinoV2Descriptor(model)
    with pytest.raises(ValueError, match="rgb"):
        desc.describe(np.zeros((20, 20, 3), np.float32))
    with pytest.raises(ValueError, match="model"):
        DinoV2Descriptor(torch.nn.Linear(2, 2))
    fixed = VisionTransformer(img_size=28, patch_size=14, embed_dim=16, depth=1, num_heads=2, num_classes=0)
    assert DinoV2Descriptor(fixed).describe(blob_image(28, 28)).attention.shape == (2, 4)
    with pytest.raises(ValueError, match="dynamic_img_size"):
        DinoV2Descriptor(fixed).describe(blob_image(30, 40))
