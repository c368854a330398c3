"""DINOv3 (timm ``vit_*_patch16_dinov3*``) as the stage-2 descriptor, on a tiny random model of the
real architecture and checkpoints in the official facebookresearch/dinov3 layout written here."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

timm = pytest.importorskip("timm")
if not timm.is_model("vit_small_patch16_dinov3_qkvb"):  # timm older than its DINOv3 port
    pytest.skip("this timm has no DINOv3 architectures", allow_module_level=True)

from tests.support.tiny_models import blob_image, dinov2_official_state_dict, tiny_dinov2, tiny_sam  # noqa: E402
from tests.support.tiny_sam2_dinov3 import dinov3_official_state_dict, tiny_dinov3  # noqa: E402

from zisvfm_lite.models import checkpoints as ck  # noqa: E402
from zisvfm_lite.models import fetch  # noqa: E402
from zisvfm_lite.models import dinov3 as d3  # noqa: E402
from zisvfm_lite.models.interfaces import PatchDescriptor  # noqa: E402
from zisvfm_lite.models.checkpoints import DINOV3_CHECKPOINTS, DINOV3_VARIANTS  # noqa: E402

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406])
IMAGENET_STD = np.array([0.229, 0.224, 0.225])
TINY = dict(embed_dim=32, depth=2, num_heads=4)


@pytest.fixture(scope="module")
def model():
    return tiny_dinov3(seed=0)


pytestmark = pytest.mark.usefixtures("isolated_checkpoint_cache")  # tests/conftest.py: no real cache, no proxy


# ----------------------------------------------------------------------------- registry

def test_registry_names_timm_architectures_and_says_the_files_are_gated(capsys):
    for variant, arch in DINOV3_VARIANTS.items():
        assert timm.is_model(arch) and "patch16_dinov3" in arch
        spec = ck.checkpoint_spec("vit", variant)
        assert spec is DINOV3_CHECKPOINTS[variant] and spec.label == f"DINOv3 {variant}"
        assert spec.filename.startswith(variant + "_pretrain_lvd1689m-") and spec.filename.endswith(".pth")
        assert "DINOv3 License" in spec.access and "GATED" in spec.description
        assert "vit_checkpoint=PATH" in spec.fetch_command()
    assert fetch.fetch_main(["--list"]) == 0
    listing = capsys.readouterr().out
    assert all(spec.filename in listing for spec in DINOV3_CHECKPOINTS.values())


def test_fetch_refuses_gated_files_without_contacting_anyone(tmp_path, capsys):
    spec = DINOV3_CHECKPOINTS["dinov3_vits16"]
    with pytest.raises(ck.CheckpointDownloadError, match="gated"):
        fetch.download_checkpoint(spec, tmp_path / "cache", progress=False)
    assert not (tmp_path / "cache").exists()
    assert fetch.fetch_main(["--vit", "dinov3_vits16", "--cache-dir", str(tmp_path / "c2"), "--no-progress"]) == 1
    assert "request the download link" in capsys.readouterr().err
    with pytest.raises(FileNotFoundError, match=r"dinov3_vitb16_pretrain.*no download command.*vit_checkpoint"):
        d3.load_dinov3("dinov3_vitb16", device="cpu")


# ----------------------------------------------------------------------------- the descriptor

def _manual_last_block(model, x):
    """The last block's CLS attention and pre-RoPE patch keys, recomputed from its weights."""
    attn = model.blocks[-1].attn
    seen = {}
    handle = attn.register_forward_pre_hook(lambda m, args, kwargs: seen.update(x=args[0], rope=kwargs.get("rope")),
                                            with_kwargs=True)
    try:
        with torch.no_grad():
            model.forward_features(x)
    finally:
        handle.remove()
    with torch.no_grad():
        return _attention_from_tokens(attn, seen["x"][0].double(), seen["rope"], model.num_prefix_tokens)


def _attention_from_tokens(attn, tokens, rope, npt):
    """softmax(RoPE(q) RoPE(k)^T / sqrt(d)) of the CLS query, in float64, from the block's input tokens."""
    from timm.layers import apply_rot_embed_cat

    bias = torch.cat([attn.q_bias, torch.zeros_like(attn.q_bias), attn.v_bias]).double()
    qkv = tokens @ attn.qkv.weight.double().T + bias
    n_tokens, n_heads = tokens.shape[0], attn.num_heads
    q, k, _ = qkv.reshape(n_tokens, 3, n_heads, -1).permute(1, 2, 0, 3)  # (N_h, N, d) each
    rotate = lambda t: torch.cat([t[:, :npt], apply_rot_embed_cat(t[:, npt:], rope.double(), half=True)], dim=1)
    logits = (rotate(q)[:, :1] @ rotate(k).transpose(1, 2))[:, 0] / math.sqrt(q.shape[-1])
    row = logits.softmax(dim=-1)[:, npt:]
    return (row / row.sum(-1, keepdim=True)).numpy(), k[:, npt:].numpy(), row.sum(-1).numpy()


def test_shapes_padding_patch_16_and_registers(model):
    desc = d3.DinoV3Descriptor(model, device="cpu")
    assert isinstance(desc, PatchDescriptor) and not desc.is_standin and desc.patch_size == 16
    assert desc.num_prefix_tokens == 5 and "4 registers" in desc.name and "DINOv3" in desc.name
    rgb = blob_image(50, 70)
    feats = desc.describe(rgb)
    assert feats.patch_size == 16 and feats.grid_shape == (4, 5) and feats.padded_shape == (64, 80)
    assert feats.attention.shape == (4, 20) and feats.keys.shape == (4, 20, 8)
    np.testing.assert_allclose(feats.attention.sum(axis=1), 1.0, atol=1e-6)
    assert np.all((feats.attention_mass > 0) & (feats.attention_mass < 1))  # CLS/registers took the rest
    x = desc.preprocess(rgb)[0].numpy()
    np.testing.assert_allclose(x[:, :50, :70].transpose(1, 2, 0), (rgb / 255.0 - IMAGENET_MEAN) / IMAGENET_STD,
                               atol=1e-5)
    assert not x[:, 50:, :].any() and not x[:, :, 70:].any()


def test_attention_and_keys_equal_a_hand_computation(model):
    desc = d3.DinoV3Descriptor(model, device="cpu")
    rgb = blob_image(40, 72, seed=2)
    feats = desc.describe(rgb)
    attention, keys, mass = _manual_last_block(model, desc.preprocess(rgb))
    np.testing.assert_allclose(feats.attention, attention, rtol=1e-4, atol=1e-6)
    np.testing.assert_allclose(feats.keys, keys, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(feats.attention_mass, mass, rtol=1e-4)
    assert np.abs(attention - 1 / attention.shape[1]).max() > 1e-2  # far from uniform: the test can fail


def test_reading_the_attention_leaves_the_model_unchanged(model):
    desc = d3.DinoV3Descriptor(model, device="cpu")
    x = desc.preprocess(blob_image(32, 48))
    with torch.no_grad():
        before = model.forward_features(x)
    fused = model.blocks[-1].attn.fused_attn
    desc.describe(blob_image(32, 48))
    assert model.blocks[-1].attn.fused_attn == fused
    with torch.no_grad():
        after = model.forward_features(x)
    torch.testing.assert_close(before, after)
    assert not model.blocks[-1].attn._forward_hooks and not model.blocks[-1].attn.k_norm._forward_hooks


def test_rejects_other_models():
    with pytest.raises(ValueError, match="DINOv3"):
        d3.DinoV3Descriptor(tiny_dinov2(), device="cpu")
    with pytest.raises(ValueError, match="dynamic_img_size"):
        d3.DinoV3Descriptor(d3.create_dinov3_model("dinov3_vits16", dynamic_img_size=False, **TINY), device="cpu")
    with pytest.raises(ValueError, match="vit_model"):
        d3.create_dinov3_model("vitb14_reg")


# ----------------------------------------------------------------------------- checkpoints

@pytest.mark.parametrize("variant", ["dinov3_vits16", "dinov3_vits16plus"])  # plain MLP, SwiGLU
def test_official_layout_round_trip(tmp_path, variant):
    model = tiny_dinov3(seed=3, variant=variant)
    state = dinov3_official_state_dict(model)
    assert "storage_tokens" in state and "blocks.0.ls1.gamma" in state and "blocks.0.attn.qkv.bias_mask" in state
    assert ("blocks.0.mlp.w3.weight" in state) == (variant == "dinov3_vits16plus")
    path = tmp_path / DINOV3_CHECKPOINTS[variant].filename
    torch.save(state, path)
    loaded = d3.load_dinov3(variant, tmp_path, device="cpu", **TINY)
    rgb = blob_image(48, 64, seed=5)
    a = d3.DinoV3Descriptor(model, device="cpu").describe(rgb)
    b = d3.DinoV3Descriptor(loaded, device="cpu").describe(rgb)
    np.testing.assert_array_equal(a.attention, b.attention)
    np.testing.assert_array_equal(a.keys, b.keys)


def test_wrong_variant_damaged_and_dinov2_files(tmp_path, model):
    path = tmp_path / "weights.pth"
    torch.save(dinov3_official_state_dict(model), path)
    with pytest.raises(ValueError, match="not the expected"):
        d3.load_dinov3("dinov3_vits16", path, device="cpu", embed_dim=64, depth=2, num_heads=4)
    torch.save(dinov2_official_state_dict(tiny_dinov2()), path)
    with pytest.raises(ValueError, match=r"\(14, 14\) patches"):
        d3.load_dinov3("dinov3_vits16", path, device="cpu", **TINY)
    torch.save(dinov3_official_state_dict(model), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="could not be read"):
        d3.load_dinov3("dinov3_vits16", path, device="cpu", **TINY)


# ----------------------------------------------------------------------------- the pipeline

def test_pipeline_with_a_loaded_dinov3_follows_patch_16(tmp_path, model, monkeypatch):
    from zisvfm_lite.algorithms.background import mask_background_scores
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM

    path = tmp_path / DINOV3_CHECKPOINTS["dinov3_vits16"].filename
    torch.save(dinov3_official_state_dict(model), path)
    real_create = d3.create_dinov3_model
    monkeypatch.setattr(d3, "create_dinov3_model", lambda variant, **kw: real_create(variant, **{**kw, **TINY}))
    config = PipelineConfig(backend="foundation", vit_model="dinov3_vits16", vit_checkpoint=str(path),
                            device="cpu", tau=2.0, amg_settings={"points_per_side": 4, "pred_iou_thresh": 0.0,
                                                                 "stability_score_thresh": 0.0})
    zisvfm = ZISVFM(config, sam=tiny_sam(), verbose=False)
    assert isinstance(zisvfm.backends.descriptor, d3.DinoV3Descriptor) and "DINOv3" in zisvfm.backends.label()
    rgb = blob_image(64, 90, seed=1)
    depth = np.full((64, 90), 900.0)
    depth[10:40, 10:50] = 700.0
    r = zisvfm.segment(rgb, depth)
    assert r.features.patch_size == 16 and r.features.grid_shape == (4, 6) and r.similarity.shape == (24,)
    expected = mask_background_scores(r.independent_proposals, r.similarity, (4, 6), 16, config.patch_assignment,
                                      config.coverage_threshold)
    np.testing.assert_allclose(r.scores, expected)
    assert r.labels.shape == (64, 90) and len(r.raw_proposals) > 0


def test_model_pair_labels_tell_pairs_apart():
    from zisvfm_lite.constants import PAPER_PAIR
    from zisvfm_lite.models.checkpoints import model_pair_label

    assert model_pair_label(*PAPER_PAIR) == "SAM vit_h + DINOv2 vitb14_reg"
    assert model_pair_label("sam2.1_hiera_large", "dinov3_vitb16") == "SAM 2.1 hiera_large + DINOv3 vitb16"
    labels = {model_pair_label(s, d) for s in ("vit_h", "vit_b", "sam2.1_hiera_tiny")
              for d in ("vitb14_reg", "dinov3_vits16")}
    assert len(labels) == 6
