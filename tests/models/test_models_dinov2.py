"""DINOv2 descriptor (stage 2) on tiny random timm ViTs, no weights."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

pytest.importorskip("timm")

from tests.support.official_dinov2_reference import (HUB_INTERPOLATION, RELEASED_INTERPOLATION,  # noqa: E402
                                                     official_interpolate_pos_encoding, official_last_block,
                                                     official_state_dict, tiny_config)
from tests.support.tiny_models import blob_image, tiny_dinov2  # noqa: E402

from zisvfm_lite.models.checkpoints import DINOV2_VARIANTS  # noqa: E402
from zisvfm_lite.models.dinov2 import (POS_EMBED_INTERPOLATIONS, DinoV2Descriptor, cls_patch_attention,  # noqa: E402
                                       create_dinov2_model, interpolate_pos_embed, load_dinov2,
                                       load_dinov2_state_dict)
from zisvfm_lite.models.interfaces import PatchDescriptor  # noqa: E402

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406])
IMAGENET_STD = np.array([0.229, 0.224, 0.225])


@pytest.fixture(scope="module")
def model():
    return tiny_dinov2(reg_tokens=4)


def _last_block_input(model, rgb):
    """Tokens entering the last block during ``describe``, captured by a pre-hook on the block."""
    seen = {}
    handle = model.blocks[-1].register_forward_pre_hook(lambda module, args: seen.__setitem__("x", args[0]))
    try:
        DinoV2Descriptor(model).describe(rgb)
    finally:
        handle.remove()
    return seen["x"][0].double()


def _manual_cls_attention(model, rgb, n_prefix):
    """The last block's attention recomputed by hand from its LayerNorm and qkv weights."""
    with torch.no_grad():
        return _manual(model, rgb, n_prefix)


def _manual(model, rgb, n_prefix):
    tokens = _last_block_input(model, rgb)  # (N, C)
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
    attn, keys, mass = _manual_cls_attention(model, rgb, n_prefix=5)
    np.testing.assert_allclose(feats.attention, attn, rtol=1e-4, atol=1e-7)
    np.testing.assert_allclose(feats.keys, keys, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(feats.attention_mass, mass, rtol=1e-4)
    assert feats.attention.max() > 3 * feats.attention.min()  # a peaked, not uniform, attention
    # dropping only the CLS column would keep 4 register columns and their share of the attention
    wrong, _, wrong_mass = _manual_cls_attention(model, rgb, n_prefix=1)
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
    attn, _, _ = _manual_cls_attention(without, rgb, n_prefix=1)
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


# ----------------------------------------------------------------------------------------------
# The official DINOv2 model on official-format checkpoints (tests/support/official_dinov2_reference.py)
# ----------------------------------------------------------------------------------------------

#: (H, W) of the datasets' frames (OCID, OSD and HIOD are all 480 x 640) and a small frame
#: (downsampling); :func:`test_other_sizes_...` adds the official 518 px square (no
#: resampling) and a portrait frame.
IMAGE_SIZES = [(480, 640), (100, 150)]


def _photo(height, width, seed=0):
    rng = np.random.default_rng(seed)
    image = blob_image(height, width, seed)
    return np.clip(image + rng.integers(0, 60, image.shape), 0, 255).astype(np.uint8)


def _official_model(variant, state):
    cfg = tiny_config(variant)
    model = create_dinov2_model(variant, embed_dim=cfg["embed_dim"], num_heads=cfg["num_heads"], depth=cfg["depth"])
    return load_dinov2_state_dict(model, state, "official test file")


def _reference(state, desc, rgb, variant, settings):
    row, keys, n_prefix = official_last_block(state, desc.preprocess(rgb), tiny_config(variant)["num_heads"],
                                              *settings)
    return row[:, n_prefix:].numpy(), keys[:, n_prefix:].numpy()


def _assert_matches(feats, raw, keys):
    np.testing.assert_allclose(feats.attention * feats.attention_mass[:, None], raw, rtol=2e-4, atol=1e-9)
    np.testing.assert_allclose(feats.attention, raw / raw.sum(axis=1, keepdims=True), rtol=2e-4, atol=1e-9)
    np.testing.assert_allclose(feats.attention_mass, raw.sum(axis=1), rtol=1e-4)
    np.testing.assert_allclose(feats.keys, keys, rtol=1e-4, atol=2e-5 * np.abs(keys).max())


def _relative_gap(a, b):
    return float(np.abs(a - b).max() / np.abs(b).max())


@pytest.mark.parametrize("grid", [(35, 46), (37, 37), (8, 11), (22, 15), (37, 40), (1, 1)])
@pytest.mark.parametrize("settings", [(False, 0.1), (True, 0.0), (False, 0.0)])
def test_interpolate_pos_embed_is_the_official_interpolate_pos_encoding(grid, settings):
    g = torch.Generator().manual_seed(0)
    table = torch.randn(1, 1 + 37 * 37, 8, generator=g)
    pixels = (grid[0] * 14, grid[1] * 14)
    expected = official_interpolate_pos_encoding(table, grid[0] * grid[1], pixels, 14, *settings)
    ours = interpolate_pos_embed(table[:, 1:], grid, *settings)
    assert ours.shape == (1, grid[0] * grid[1], 8)
    np.testing.assert_allclose(ours.numpy(), expected[:, 1:].numpy(), rtol=1e-6, atol=1e-6)
    if grid == (37, 37):
        assert torch.equal(ours, table[:, 1:])  # the table is used as it is at its own size


def test_the_offset_is_a_scale_factor_not_a_size():
    # (35 + 0.1) / 37 as the scale also moves the sampling positions: not the same as size=(35, 46)
    table = torch.randn(1, 37 * 37, 4, generator=torch.Generator().manual_seed(1))
    with_offset = interpolate_pos_embed(table, (35, 46), False, 0.1)
    to_size = interpolate_pos_embed(table, (35, 46), False, 0.0)
    antialiased = interpolate_pos_embed(table, (35, 46), True, 0.0)
    assert _relative_gap(with_offset.numpy(), to_size.numpy()) > 1e-3
    assert _relative_gap(antialiased.numpy(), to_size.numpy()) > 1e-3
    with pytest.raises(ValueError, match="grid_pos"):
        interpolate_pos_embed(torch.zeros(1, 10, 4), (2, 2), False, 0.1)


@pytest.mark.parametrize("variant", sorted(DINOV2_VARIANTS))
def test_official_checkpoint_gives_the_official_models_attention_and_keys(variant):
    state = official_state_dict(variant, seed=3)
    assert state["pos_embed"].shape[1] == 1 + 37 * 37 and "mask_token" in state
    assert ("register_tokens" in state) == variant.endswith("_reg")
    model = _official_model(variant, state)
    desc = DinoV2Descriptor(model, pos_embed_interpolation="official")
    hub = HUB_INTERPOLATION[variant.endswith("_reg")]
    for height, width in IMAGE_SIZES:
        rgb = _photo(height, width, seed=height)
        feats = desc.describe(rgb)
        raw, keys = _reference(state, desc, rgb, variant, hub)
        assert raw.shape == (tiny_config(variant)["num_heads"], -(-height // 14) * -(-width // 14))
        _assert_matches(feats, raw, keys)
        if (height, width) == (480, 640) and variant.endswith("_reg"):  # the two rules differ far off the tolerance
            released = DinoV2Descriptor(model).describe(rgb)
            assert _relative_gap(released.keys, keys) > 1e-2


@pytest.mark.parametrize("variant", ["vitb14_reg", "vitl14"])
def test_other_sizes_give_the_official_models_attention_and_keys(variant):
    state = official_state_dict(variant, seed=5)
    desc = DinoV2Descriptor(_official_model(variant, state), pos_embed_interpolation="official")
    for height, width in [(518, 518), (300, 200)]:
        rgb = _photo(height, width, seed=width)
        _assert_matches(desc.describe(rgb), *_reference(state, desc, rgb, variant,
                                                        HUB_INTERPOLATION[variant.endswith("_reg")]))


@pytest.mark.parametrize("variant", ["vitb14_reg", "vits14"])
def test_released_interpolation_is_the_authors_model(variant):
    # Yinmlmaoliang/zisvfm model/dinov2.py resamples every variant with offset 0.1, no antialias
    state = official_state_dict(variant, seed=4)
    desc = DinoV2Descriptor(_official_model(variant, state))
    assert desc.pos_embed_interpolation == "released"  # the default: the paper is silent, the released code decides
    rgb = _photo(480, 640, seed=5)
    _assert_matches(desc.describe(rgb), *_reference(state, desc, rgb, variant, RELEASED_INTERPOLATION))


def _released_background_patch(raw):
    """Eq. (1)-(3) as the released code computes them on its own model's raw CLS attention (heads, patches)."""
    p = raw / raw.sum(axis=1, keepdims=True)
    entropy = -((p + 1e-10) * np.log2(p + 1e-10)).sum(axis=1)
    weights = np.log(entropy.sum() / entropy)
    return int(np.argmin(weights @ raw))


@pytest.mark.parametrize("variant", ["vits14_reg", "vitb14_reg"])
def test_default_pipeline_gives_the_released_codes_keys_and_background_patch(variant):
    """Issue 25: PipelineConfig() on official-format weights is the released code at 480 x 640."""
    from zisvfm_lite import background_patch_index, cls_softmax_attention, entropy_weights
    from zisvfm_lite.pipeline import ZISVFM, PipelineConfig
    from tests.support.tiny_models import tiny_sam

    state = official_state_dict(variant, seed=11)
    model = _official_model(variant, state)
    desc = ZISVFM(PipelineConfig(backend="foundation", device="cpu"), sam=tiny_sam(), vit=model,
                  verbose=False).backends.descriptor
    official = DinoV2Descriptor(model, pos_embed_interpolation="official")
    same_patch = 0
    for seed in range(8):
        rgb = _photo(480, 640, seed=100 + seed)
        feats = desc.describe(rgb)
        raw, keys = _reference(state, desc, rgb, variant, RELEASED_INTERPOLATION)
        assert _relative_gap(feats.keys, keys) <= 1e-3
        a = cls_softmax_attention(feats.attention, feats.attention_mass)
        patch = background_patch_index(a, entropy_weights(feats.attention))
        same_patch += patch == _released_background_patch(raw)
        if seed == 0:  # the hub's rule is far off the released keys: the test can tell the two apart
            assert _relative_gap(official.describe(rgb).keys, keys) > 1e-2
    assert same_patch == 8


def test_interpolation_choice_is_validated():
    model = tiny_dinov2(reg_tokens=4)
    assert POS_EMBED_INTERPOLATIONS == ("released", "official")
    for retired in ("antialias", "timm"):
        with pytest.raises(ValueError, match="pos_embed_interpolation"):
            DinoV2Descriptor(model, pos_embed_interpolation=retired)
    assert DinoV2Descriptor(model).interpolation_settings() == (False, 0.1)
    assert DinoV2Descriptor(model, pos_embed_interpolation="official").interpolation_settings() == (True, 0.0)
    with pytest.raises(TypeError, match="pos_embed_interpolation"):
        DinoV2Descriptor(model, pos_embed_interpolation=None)
    assert DinoV2Descriptor(tiny_dinov2(reg_tokens=0)).interpolation_settings() == (False, 0.1)


def test_full_size_official_file_through_load_dinov2(tmp_path):
    # a ViT-S/14 checkpoint file of the real size, keys and 37 x 37 table, through the file loader
    state = official_state_dict("vits14", seed=8, embed_dim=384, num_heads=6, depth=12)
    path = tmp_path / "dinov2_vits14_pretrain.pth"
    torch.save(state, path)
    model = load_dinov2("vits14", checkpoint=path, device="cpu")
    desc = DinoV2Descriptor(model)
    rgb = _photo(100, 150, seed=9)
    row, keys, n_prefix = official_last_block(state, desc.preprocess(rgb), 6, *HUB_INTERPOLATION[False])
    _assert_matches(desc.describe(rgb), row[:, n_prefix:].numpy(), keys[:, n_prefix:].numpy())


def test_pipeline_config_chooses_the_descriptors_interpolation():
    from tests.support.tiny_models import tiny_sam

    from zisvfm_lite.config import DINOV2_INTERPOLATIONS
    from zisvfm_lite.pipeline import ZISVFM, PipelineConfig

    assert DINOV2_INTERPOLATIONS == POS_EMBED_INTERPOLATIONS
    sam, dinov2 = tiny_sam(), tiny_dinov2(reg_tokens=4)
    default = ZISVFM(PipelineConfig(backend="foundation", device="cpu"), sam=sam, vit=dinov2, verbose=False)
    assert default.backends.descriptor.interpolation_settings() == RELEASED_INTERPOLATION
    released = ZISVFM(PipelineConfig.released(backend="foundation", device="cpu"), sam=sam, vit=dinov2,
                      verbose=False)
    assert released.backends.descriptor.interpolation_settings() == RELEASED_INTERPOLATION
    hub = ZISVFM(PipelineConfig(backend="foundation", device="cpu", dinov2_interpolation="official"), sam=sam,
                 vit=dinov2, verbose=False)
    assert hub.backends.descriptor.interpolation_settings() == HUB_INTERPOLATION[True]


@pytest.mark.parametrize("reg_tokens, no_embed_class", [(4, True), (0, False), (4, False)])
def test_at_the_tables_own_grid_every_mode_is_timms_forward(reg_tokens, no_embed_class):
    from timm.models.vision_transformer import VisionTransformer

    torch.manual_seed(2)
    model = VisionTransformer(img_size=56, patch_size=14, embed_dim=16, depth=2, num_heads=2, init_values=1.0,
                              reg_tokens=reg_tokens, no_embed_class=no_embed_class, dynamic_img_size=True,
                              num_classes=0).eval()
    with torch.no_grad():
        model.pos_embed.normal_(0, 1)
    rgb = blob_image(56, 56, seed=1)  # a 4 x 4 grid, the table's own: nothing is resampled
    seen = []
    handle = model.blocks[-1].register_forward_pre_hook(lambda m, args: seen.append(args[0][0].double()))
    try:
        with torch.no_grad():
            model.forward_features(DinoV2Descriptor(model).preprocess(rgb))  # timm's own forward
        for mode in POS_EMBED_INTERPOLATIONS:
            DinoV2Descriptor(model, pos_embed_interpolation=mode).describe(rgb)
    finally:
        handle.remove()
    expected = seen.pop(0)
    assert len(seen) == 2 and expected.shape == (1 + reg_tokens + 16, 16)
    for tokens in seen:
        torch.testing.assert_close(tokens, expected, rtol=1e-6, atol=1e-6)
