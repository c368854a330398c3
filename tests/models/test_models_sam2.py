"""SAM 2.1 in stages 1 and 3 (official ``sam2`` package) with a tiny random model of the real
architecture and checkpoints in the official layout written here; no weights are downloaded."""
from __future__ import annotations

import inspect

import numpy as np
import pytest
import torch

pytest.importorskip("sam2")

from tests.support.tiny_models import blob_image, tiny_dinov2, tiny_sam_official  # noqa: E402
from tests.support.tiny_sam2_dinov3 import TINY_SAM2_OVERRIDES, sam2_official_checkpoint, tiny_sam2  # noqa: E402

from zisvfm_lite.models import checkpoints as ck  # noqa: E402
from zisvfm_lite.models import fetch  # noqa: E402
from zisvfm_lite.models import sam2 as s2  # noqa: E402
from zisvfm_lite.models.interfaces import PromptedSegmenter, ProposalGenerator  # noqa: E402
from zisvfm_lite.models.checkpoints import SAM2_CHECKPOINTS, SAM2_URL  # noqa: E402
from zisvfm_lite.models.sam import PAPER_AMG_SETTINGS  # noqa: E402

# No quality thresholds and a coarse grid, so the random model yields records quickly.
TEST_AMG = {"points_per_side": 4, "pred_iou_thresh": 0.0, "stability_score_thresh": 0.0}


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(2)
    return tiny_sam2(seed=0)


@pytest.fixture(scope="module")
def image():
    return blob_image(48, 64, seed=3)


pytestmark = pytest.mark.usefixtures("isolated_checkpoint_cache")  # tests/conftest.py: no real cache, no proxy


# ----------------------------------------------------------------------------- registry and settings

def test_registry_names_the_official_files_and_configs():
    from sam2.build_sam import HF_MODEL_ID_TO_FILENAMES

    official = {f"sam2.1_hiera_{name.rsplit('-', 2)[-1].replace('base-plus', 'base_plus')}": v
                for name, v in HF_MODEL_ID_TO_FILENAMES.items() if name.startswith("facebook/sam2.1-")}
    official = {k.replace("hiera_plus", "hiera_base_plus"): v for k, v in official.items()}
    assert sorted(official) == sorted(SAM2_CHECKPOINTS) == sorted(s2.SAM2_CONFIGS)
    for key, (config, filename) in official.items():
        spec = ck.checkpoint_spec("sam", key)
        assert spec is SAM2_CHECKPOINTS[key] and spec.filename == filename
        assert spec.url == SAM2_URL + filename and spec.url.startswith("https://dl.fbaipublicfiles.com/")
        assert s2.SAM2_CONFIGS[key] == config and spec.access is None and spec.label == f"SAM 2.1 {key}"
        assert spec.fetch_command() == f"python -m zisvfm_lite fetch-models --sam {key}"


def test_fetch_models_lists_sam2(capsys):
    assert fetch.fetch_main(["--list"]) == 0
    listing = capsys.readouterr().out
    for spec in SAM2_CHECKPOINTS.values():
        assert f"--sam {spec.model_type}" in listing and spec.filename in listing


def test_paper_settings_map_one_to_one():
    from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator

    accepted = inspect.signature(SAM2AutomaticMaskGenerator.__init__).parameters
    # every SAM 2 argument, as PipelineConfig checks amg_settings against these names
    assert set(s2.SAM2_PAPER_AMG_SETTINGS) == set(accepted) - {"self", "model", "kwargs"}
    assert {k: s2.SAM2_PAPER_AMG_SETTINGS[k] for k in PAPER_AMG_SETTINGS} == PAPER_AMG_SETTINGS
    extra = {k: v for k, v in s2.SAM2_PAPER_AMG_SETTINGS.items() if k not in PAPER_AMG_SETTINGS}
    assert extra == {"mask_threshold": 0.0, "use_m2m": False, "multimask_output": True}
    # SAM 2's own defaults differ from the paper's where the kit had to set them
    assert accepted["pred_iou_thresh"].default != PAPER_AMG_SETTINGS["pred_iou_thresh"]
    assert set(s2.SAM2_DIFFERENCES) == {"input resize", "predicted_iou", "min_mask_region_area",
                                        "stage 3 single mask"}


def test_generator_builds_the_official_amg_with_paper_settings(model):
    gen = s2.Sam2ProposalGenerator(model, device="cpu")
    assert isinstance(gen, ProposalGenerator) and not gen.is_standin and "SAM 2.1" in gen.name
    g = gen.generator
    assert (g.pred_iou_thresh, g.box_nms_thresh, g.crop_overlap_ratio, g.stability_score_thresh) == (0.88, 0.5, 0.0,
                                                                                                     0.95)
    assert g.use_m2m is False and g.multimask_output is True and gen.changed_settings() == {}
    assert s2.Sam2ProposalGenerator(model, device="cpu", points_per_side=8).changed_settings() == {"points_per_side": 8}
    with pytest.raises(ValueError, match="unknown"):
        s2.Sam2ProposalGenerator(model, device="cpu", points_per_sid=8)


def test_generate_returns_the_official_generators_records(model, image):
    from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator

    records = s2.Sam2ProposalGenerator(model, device="cpu", **TEST_AMG).generate(image)
    with torch.inference_mode():
        settings = s2.paper_amg_settings(s2.SAM2_PAPER_AMG_SETTINGS, **TEST_AMG)
        direct = SAM2AutomaticMaskGenerator(model, **settings).generate(image)
    assert len(records) == len(direct) > 0
    for a, b in zip(records, direct):
        assert a["segmentation"].shape == image.shape[:2] and a["segmentation"].dtype == bool
        np.testing.assert_array_equal(a["segmentation"], b["segmentation"])
        assert a["area"] == int(a["segmentation"].sum()) and a["bbox"] == b["bbox"]
    with pytest.raises(ValueError, match="colorized_depth"):
        s2.Sam2ProposalGenerator(model, device="cpu", **TEST_AMG).generate(image.astype(np.float32))


# ----------------------------------------------------------------------------- stage 3

def _point_sets():
    return [np.array([[10.0, 10.0], [20.0, 15.0], [12.0, 30.0]]), np.array([[30.0, 30.0]] * 3),
            np.array([[5.0, 40.0], [50.0, 40.0]])]


def test_batched_prompts_equal_one_predict_call_per_object(model, image):
    seg = s2.Sam2PromptedSegmenter(model, device="cpu", batch_size=2)
    assert isinstance(seg, PromptedSegmenter) and not seg.is_standin and "SAM 2.1" in seg.name
    seg.set_image(image)
    masks = seg.segment(points=_point_sets())
    assert masks.shape == (3, 48, 64) and masks.dtype == bool
    for i, points in enumerate(_point_sets()):
        distinct = np.unique(points, axis=0)
        multi = len(distinct) == 1  # the single-click case: best of three
        prompt = distinct if multi else np.resize(points, (3, 2))  # padded like the longest multi-point set
        with torch.inference_mode():
            out, iou, _ = seg.predictor.predict(point_coords=prompt, point_labels=np.ones(len(prompt)),
                                                multimask_output=multi)
        np.testing.assert_array_equal(masks[i], out[int(np.argmax(iou))] > 0.5)
        assert seg.last_scores[i] == pytest.approx(float(iou.max()), abs=1e-5)


def test_box_prompts_equal_one_call_per_box(model, image):
    seg = s2.Sam2PromptedSegmenter(model, device="cpu")
    seg.set_image(image)
    boxes = np.array([[0, 0, 20, 20], [10, 10, 60, 40]])
    masks = seg.segment(boxes=boxes)
    for i, box in enumerate(boxes):
        with torch.inference_mode():
            out, _, _ = seg.predictor.predict(box=box, multimask_output=False)
        np.testing.assert_array_equal(masks[i], out[0] > 0.5)


def test_segment_input_errors(model, image):
    seg = s2.Sam2PromptedSegmenter(model, device="cpu")
    with pytest.raises(RuntimeError, match="set_image"):
        seg.segment(points=_point_sets())
    seg.set_image(image)
    with pytest.raises(ValueError, match="columns swapped"):
        seg.segment(points=[np.array([[10.0, 60.0]])])  # y = 60 is outside the 48-row image
    assert seg.segment(points=[]).shape == (0, 48, 64)
    with pytest.raises(ValueError, match="multimask_output"):
        s2.Sam2PromptedSegmenter(model, device="cpu", multimask_output="yes")
    with pytest.raises(ValueError, match="SAM2Base"):
        s2.Sam2PromptedSegmenter(tiny_sam_official(), device="cpu")


# ----------------------------------------------------------------------------- checkpoints

def test_round_trip_of_the_official_file_layout(tmp_path, model):
    path = tmp_path / "sam2.1_hiera_tiny.pt"
    torch.save(sam2_official_checkpoint(model), path)
    loaded = s2.load_sam2("sam2.1_hiera_tiny", tmp_path, device="cpu", hydra_overrides=TINY_SAM2_OVERRIDES)
    assert loaded is not model
    for key, value in model.state_dict().items():
        torch.testing.assert_close(loaded.state_dict()[key], value, rtol=0, atol=0, msg=key)


def test_wrong_type_damaged_and_missing_files(tmp_path, model):
    path = tmp_path / "sam2.1_hiera_large.pt"
    fake_tiny = {"image_encoder.trunk.patch_embed.proj.weight": torch.zeros(96, 3, 7, 7),
                 **{f"image_encoder.trunk.blocks.{i}.norm1.weight": torch.zeros(96) for i in range(12)}}
    torch.save({"model": fake_tiny}, path)
    with pytest.raises(ValueError, match=r"holds SAM 2.1 sam2.1_hiera_tiny weights \(trunk 96x12\), not the expected"):
        s2.load_sam2("sam2.1_hiera_large", path, device="cpu")
    torch.save(tiny_sam_official().state_dict(), path)  # a SAM v1 file under a SAM 2.1 name
    with pytest.raises(ValueError, match="not a SAM 2.1 checkpoint"):
        s2.load_sam2("sam2.1_hiera_large", path, device="cpu")
    torch.save(sam2_official_checkpoint(model), path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError, match="could not be read"):
        s2.load_sam2("sam2.1_hiera_large", path, device="cpu")
    with pytest.raises(FileNotFoundError, match=r"sam2\.1_hiera_large\.pt.*fetch-models --sam sam2\.1_hiera_large"):
        s2.load_sam2("sam2.1_hiera_large", device="cpu")
    with pytest.raises(ValueError, match=r"sam_model: expected one of \('sam2.1_hiera_tiny'"):
        s2.load_sam2("vit_b", path, device="cpu")


# ----------------------------------------------------------------------------- the pipeline

def test_pipeline_config_selects_sam2_and_loads_it(tmp_path, model, monkeypatch):
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM

    torch.save(sam2_official_checkpoint(model), tmp_path / "sam2.1_hiera_tiny.pt")
    # the registry type builds the tiny trunk here: same code path, small model
    monkeypatch.setitem(s2.SAM2_TRUNKS, "sam2.1_hiera_tiny", s2._sam2_signature(model.state_dict()))
    real_create = s2.create_sam2_model
    monkeypatch.setattr(s2, "create_sam2_model", lambda t, d="cpu", o=None: real_create(t, d, TINY_SAM2_OVERRIDES))
    config = PipelineConfig(backend="foundation", sam_model="sam2.1_hiera_tiny", device="cpu",
                            sam_checkpoint=str(tmp_path / "sam2.1_hiera_tiny.pt"), amg_settings=TEST_AMG, tau=2.0)
    zisvfm = ZISVFM(config, vit=tiny_dinov2(), verbose=False)
    assert isinstance(zisvfm.backends.proposals, s2.Sam2ProposalGenerator)
    assert zisvfm.backends.proposals.sam is zisvfm.backends.segmenter.sam  # one model for stages 1 and 3
    assert any("SAM 2.1 differs" in note for note in zisvfm.backends.notes)
    rgb = blob_image(64, 80, seed=1)
    depth = np.full((64, 80), 900.0)
    depth[10:40, 10:50] = 700.0
    result = zisvfm.segment(rgb, depth)
    assert len(result.raw_proposals) > 0 and result.features.patch_size == 14
    assert result.final_masks.shape == (len(result.kept_proposals), 64, 80)
    assert result.labels.shape == (64, 80) and "SAM 2.1" in result.backend
    with pytest.raises(ValueError, match="sam_model"):
        PipelineConfig(sam_model="sam2.1_hiera_huge")


def test_foundation_backends_pair_sam2_with_dinov3_objects(model):
    from tests.support.tiny_sam2_dinov3 import tiny_dinov3

    from zisvfm_lite.models.dinov3 import DinoV3Descriptor
    from zisvfm_lite.models import build_foundation_backends

    backends = build_foundation_backends(sam=model, vit=tiny_dinov3(), device="cpu",
                                         amg_settings={"points_per_side": 2, "use_m2m": True})
    assert isinstance(backends.proposals, s2.Sam2ProposalGenerator)
    assert isinstance(backends.segmenter, s2.Sam2PromptedSegmenter)
    assert isinstance(backends.descriptor, DinoV3Descriptor)
    assert backends.proposals.generator.use_m2m is True and not backends.is_standin
    assert any("use_m2m" in note for note in backends.notes)
    assert "SAM 2.1" in backends.label() and "DINOv3" in backends.label()


def test_a_mixed_pair_keeps_the_dinov2_interpolation_setting(model):
    """SAM 2.1 with DINOv2: the descriptor resamples its position table as the config says, as with SAM v1."""
    from zisvfm_lite.models.dinov2 import DinoV2Descriptor
    from zisvfm_lite.pipeline import PipelineConfig, ZISVFM

    config = PipelineConfig(backend="foundation", device="cpu", dinov2_interpolation="official")
    zisvfm = ZISVFM(config, sam=model, vit=tiny_dinov2(), verbose=False)
    assert isinstance(zisvfm.backends.proposals, s2.Sam2ProposalGenerator)
    assert isinstance(zisvfm.backends.descriptor, DinoV2Descriptor)
    assert zisvfm.backends.descriptor.pos_embed_interpolation == "official"
    default = ZISVFM(PipelineConfig(backend="foundation", device="cpu"), sam=model, vit=tiny_dinov2(),
                     verbose=False)
    assert default.backends.descriptor.pos_embed_interpolation == "released"


def test_full_size_benchmark_plan_and_per_frame_total(capsys):
    from tests.benchmarks import full_size as fs

    assert fs.main(["--list", "--devices", "cpu"]) == 0
    plan = capsys.readouterr().out
    assert all(f"{m}@cpu" in plan for m in fs.DEFAULT_MODELS) and set(fs.DEFAULT_MODELS) <= set(fs.MODELS)
    rows = [{"stage": "encoder (x2 per frame: depth, RGB)", "seconds": 2.0, "peak_mib": 1, "count": 2},
            {"stage": "prompted", "seconds": 0.5, "peak_mib": 1},
            {"stage": "generator", "seconds": 1.0, "peak_mib": 1, "seconds_32": 16.0},
            {"stage": "generator, thresholds 0", "seconds": 3.0, "peak_mib": 1, "seconds_32": 48.0, "count": 0}]
    lines = fs.format_rows({"model": "m", "device": "cpu", "threads": 1, "params_m": 1.0, "weights_mib": 4.0,
                            "rows": rows})
    assert len(lines) == 5 and "**20.50**" in lines[-1]  # 2 x 2.0 + 0.5 + 16.0; the upper bound is left out
    with pytest.raises(SystemExit):
        fs.main(["--threads", "0", "--list"])
