"""Bad input, damaged runs and damaged downloads (issue 12): each ends in a correct result or a
one-sentence error that names the input and the fix.

The tables below are (case, input, expected error text); the README's "Troubleshooting" section
lists the same cases. Runs use the tiny deterministic fake roles of test_reproduce.py.
"""
from __future__ import annotations

import errno
import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from test_reproduce import N_FRAMES, fake_backends, make_scene

from zisvfm_lite import ZISVFM, PipelineConfig
from zisvfm_lite.evaluation.metrics import evaluate_frame
from zisvfm_lite.models import checkpoints as ck
from zisvfm_lite.models import fetch
from zisvfm_lite.models.interfaces import Backends
from zisvfm_lite.pipeline import BACKENDS
from zisvfm_lite.reproduce import RunMismatchError, merge_runs, run_reproduction
from zisvfm_lite.reproduce import records as rec
from zisvfm_lite.reproduce.cli import reproduce_main
from zisvfm_lite.reproduce.records import FrameLog, RunWriteError
from zisvfm_lite.scenes.scene import Scene, read_depth, read_rgb, save_scene

# ------------------------------------------------------------------------------------------------
# PipelineConfig: every field checked at construction (type and range), for every backend
# ------------------------------------------------------------------------------------------------

CONFIG_CASES = [
    ("tau as text", dict(tau="0.5"), TypeError, r"tau: expected a number in \[-2, 2\].*got str '0.5'"),
    ("tau None", dict(tau=None), TypeError, "tau: expected a number"),
    ("tau far below", dict(tau=-5), ValueError, r"tau: expected a number in \[-2, 2\].*got -5"),
    ("tau far above", dict(tau=7), ValueError, r"tau: .*got 7"),
    ("noise filter negative", dict(noise_filter_mm=-1), ValueError, "noise_filter_mm: expected"),
    ("noise filter NaN", dict(noise_filter_mm=float("nan")), ValueError, "noise_filter_mm: expected"),
    ("noise filter zero", dict(noise_filter_mm=0), ValueError, "noise_filter_mm: expected a distance > 0"),
    ("seed as text", dict(seed="a"), TypeError, "seed: expected a whole number >= 0, got str 'a'"),
    ("seed negative", dict(seed=-1), ValueError, "seed: expected a whole number >= 0"),
    ("seed fractional", dict(seed=1.5), TypeError, "seed: expected a whole number"),
    ("unknown colormap", dict(colormap="viridiss"), ValueError, "colormap: expected a matplotlib colormap name"),
    ("unknown SAM type", dict(sam_model_type="vit_x"), ValueError,
     r"sam_model_type: expected one of \('vit_h', 'vit_l', 'vit_b'.*\), got 'vit_x'"),
    ("SAM type not a string", dict(sam_model_type=3), ValueError, "sam_model_type: expected one of"),
    ("unknown DINOv2 variant", dict(dinov2_variant="vitb14_regx"), ValueError, "dinov2_variant: expected one of"),
    ("switch as text", dict(entropy_weighting="no"), TypeError, "entropy_weighting: expected True or False"),
    ("threshold as text", dict(iou_threshold="0.8"), ValueError, r"iou_threshold: expected a number in \[0.0, 1.0\]"),
    ("max_side too small", dict(max_side=8), ValueError, "max_side: expected a whole number >= 32"),
    ("amg settings not a dict", dict(amg_settings=[("points_per_side", 8)]), TypeError,
     "amg_settings: expected a dict"),
    ("SAM setting typo", dict(amg_settings={"points_per_sid": 16}), ValueError,
     r"unknown setting\(s\) \['points_per_sid'\] \(did you mean 'points_per_side'\?\)"),
    ("points_per_side 0", dict(amg_settings={"points_per_side": 0}), ValueError,
     "amg_settings.points_per_side: expected a whole number >= 1, got 0"),
    ("pred_iou_thresh 2", dict(amg_settings={"pred_iou_thresh": 2}), ValueError,
     r"amg_settings.pred_iou_thresh: expected a number in \[0, 1\], got 2"),
    ("stability as text", dict(amg_settings={"stability_score_thresh": "high"}), TypeError,
     "amg_settings.stability_score_thresh: expected a number"),
    ("crop overlap 1", dict(amg_settings={"crop_overlap_ratio": 1.0}), ValueError,
     r"amg_settings.crop_overlap_ratio: expected a number in \[0, 1\)"),
    ("RLE output", dict(amg_settings={"output_mode": "coco_rle"}), ValueError,
     "amg_settings.output_mode: expected 'binary_mask'"),
    ("grids and points", dict(amg_settings={"point_grids": [[[0.5, 0.5]]]}), ValueError,
     "set points_per_side to None when giving point_grids"),
    ("neither grids nor points", dict(amg_settings={"points_per_side": None}), ValueError,
     "points_per_side and point_grids are both None"),
]


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("case, settings, error, text", CONFIG_CASES, ids=[c[0] for c in CONFIG_CASES])
def test_bad_pipeline_config(case, settings, error, text, backend):
    with pytest.raises(error, match=text):
        PipelineConfig(backend=backend, **settings)


def test_sam_setting_names_are_the_generators_own():
    import inspect

    from segment_anything import SamAutomaticMaskGenerator

    from zisvfm_lite.models.sam import PAPER_AMG_SETTINGS, amg_accepted_settings

    names = set(inspect.signature(SamAutomaticMaskGenerator.__init__).parameters) - {"self", "model"}
    assert set(amg_accepted_settings()) == names == set(PAPER_AMG_SETTINGS)
    good = PipelineConfig(backend="standin", amg_settings={"points_per_side": 16, "point_grids": None})
    assert good.amg_settings["points_per_side"] == 16
    grids = PipelineConfig(amg_settings={"points_per_side": None, "point_grids": [[[0.5, 0.5], [0.1, 0.9]]]})
    assert grids.hash() != PipelineConfig().hash()


def test_new_field_keeps_old_hashes():
    """max_side at its default is left out of to_dict, so runs recorded before it existed still match."""
    assert "max_side" not in PipelineConfig().to_dict()
    assert PipelineConfig(max_side=640).to_dict()["max_side"] == 640
    assert PipelineConfig(max_side=640).hash() != PipelineConfig().hash()


# ------------------------------------------------------------------------------------------------
# Frames: depth units, 8-bit depth, image size (Scene and segment share one rule)
# ------------------------------------------------------------------------------------------------

class _Proposals:
    name, is_standin = "fake: one mask per depth level", True

    def generate(self, colorized_depth, depth_mm=None):
        return [{"segmentation": depth_mm == v, "area": int((depth_mm == v).sum())} for v in np.unique(depth_mm)
                if 0 < (depth_mm == v).sum() < depth_mm.size]


class _Descriptor:
    name, is_standin, patch_size = "fake: every patch alike", True, 8

    def describe(self, rgb):
        from zisvfm_lite.models.interfaces import PatchFeatures

        h, w = -(-rgb.shape[0] // 8), -(-rgb.shape[1] // 8)
        attention = np.full((1, h * w), 1.0 / (h * w))
        keys = np.tile(np.eye(1, 2), (1, h * w, 1))  # (heads, patches, 2)
        return PatchFeatures(attention, keys, (h, w), 8, (h * 8, w * 8))


class _Segmenter:
    name, is_standin = "fake: proposals returned", True

    def set_image(self, rgb):
        pass

    def segment(self, points=None, boxes=None, proposals=None):
        return proposals


def _model(**settings) -> ZISVFM:
    return ZISVFM(PipelineConfig(backend="standin", tau=2.0, **settings),
                  backends=Backends(_Proposals(), _Descriptor(), _Segmenter()), verbose=False)


def _frame(h=60, w=80, near=800.0, far=1000.0):
    depth = np.full((h, w), far)
    depth[h // 4: h // 2, w // 4: w // 2] = near
    return np.full((h, w, 3), 128, np.uint8), depth


FRAME_CASES = [
    ("depth in metres", lambda: (_frame()[0], _frame()[1] / 1000.0),
     r"depth: the measured depths have median 1, implausible in millimetres \(metres\?\).*multiply metres by 1000"),
    ("depth in 0.1 mm", lambda: (_frame()[0], _frame()[1] * 10 * 3),
     r"median 30000 mm \(30 m\).*depth_scale=0.1"),
    ("8-bit depth", lambda: (_frame()[0], np.full((60, 80), 100, np.uint8)),
     r"depth: expected 16-bit integer or floating-point depth in millimetres, got dtype uint8"),
    ("negative depth", lambda: (_frame()[0], -_frame()[1]), "depth: expected depth >= 0 millimetres"),
    ("tiny image", lambda: _frame(8, 8), "rgb: the image is 8x8 pixels, below the minimum of 32 pixels per side"),
    ("one-row image", lambda: _frame(1, 100), "rgb: the image is 100x1 pixels, below the minimum of 32"),
    ("16-bit RGB array", lambda: (_frame()[0].astype(np.uint16), _frame()[1]), "rgb: expected dtype uint8"),
]


@pytest.mark.parametrize("case, make, text", FRAME_CASES, ids=[c[0] for c in FRAME_CASES])
def test_bad_frame_for_segment(case, make, text):
    rgb, depth = make()
    with pytest.raises(ValueError, match=text):
        _model().segment(rgb, depth)


SCENE_CASES = [
    ("depth in metres", lambda: _frame()[1] / 1000.0, "depth of scene 'bad': the measured depths have median 1"),
    ("8-bit depth", lambda: np.full((60, 80), 100, np.uint8), "depth of scene 'bad': expected 16-bit integer"),
]


@pytest.mark.parametrize("case, make, text", SCENE_CASES, ids=[c[0] for c in SCENE_CASES])
def test_scene_applies_the_same_depth_rule(case, make, text):
    with pytest.raises(ValueError, match=text):
        Scene(rgb=_frame()[0], depth=make(), name="bad")
    with pytest.raises(ValueError, match=text.replace("depth of scene 'bad'", "depth")):
        _model().segment(_frame()[0], make())


def test_depth_scale_turns_metres_into_millimetres(tmp_path):
    metres = _frame()[1] / 1000.0
    np.save(tmp_path / "d.npy", metres.astype(np.float32))
    with pytest.raises(ValueError, match="depth_scale=1000"):
        read_depth(tmp_path / "d.npy")
    depth = read_depth(tmp_path / "d.npy", depth_scale=1000)
    assert np.allclose(depth, _frame()[1]) and depth.dtype == np.float32
    with pytest.raises(ValueError, match="depth_scale: expected millimetres per stored unit"):
        read_depth(tmp_path / "d.npy", depth_scale=-1)


def test_released_noise_filter_keeps_objects_in_millimetres():
    """The failure the issue saw: metres read as mm make the 200 mm filter drop everything; now
    metres are refused and millimetres keep both objects."""
    rgb, depth = _frame()
    result = _model(noise_filter_mm=200.0).segment(rgb, depth)
    assert len(result.filtered_proposals) == 2


def test_max_side_downscales_and_labels_come_back_full_size(capsys, monkeypatch):
    rgb, depth = _frame(120, 160)
    full = _model().segment(rgb, depth)
    small = _model(max_side=80).segment(rgb, depth)
    assert small.labels.shape == full.labels.shape == (120, 160)
    assert small.colorized_depth.shape[:2] == (60, 80)  # the stages ran at half size
    assert np.array_equal(small.labels > 0, full.labels > 0)  # the box edges fall on even pixels
    import zisvfm_lite.pipeline as pipeline

    monkeypatch.setattr(pipeline, "MAX_TESTED_SIDE", 100)
    model = _model()
    model.verbose = True
    model.segment(rgb, depth)
    printed = capsys.readouterr().out
    assert "a 160x120 frame is above the tested 100 px per side" in printed and "max_side" in printed
    assert "segment: stage 1/3" in printed and "segment: stage 2/3" in printed


# ------------------------------------------------------------------------------------------------
# Files: 16-bit RGB, huge label ids
# ------------------------------------------------------------------------------------------------

def _png_with_sbit(path: Path, array16: np.ndarray, bits: int | None) -> None:
    cv2.imwrite(str(path), cv2.cvtColor(array16, cv2.COLOR_RGB2BGR))
    if bits is None:
        return
    data = path.read_bytes()
    end_of_ihdr = 8 + 8 + 13 + 4
    body = bytes([bits] * 3)
    chunk = struct.pack(">I", 3) + b"sBIT" + body + struct.pack(">I", zlib.crc32(b"sBIT" + body))
    path.write_bytes(data[:end_of_ihdr] + chunk + data[end_of_ihdr:])


def test_16_bit_rgb_png_is_scaled_by_the_bits_it_uses(tmp_path):
    image = np.zeros((4, 5, 3), np.uint16)
    image[0, 0] = (4095, 2048, 0)  # 12-bit camera data
    _png_with_sbit(tmp_path / "sbit.png", image, 12)
    rgb = read_rgb(tmp_path / "sbit.png")
    assert rgb.dtype == np.uint8 and rgb[0, 0].tolist() == [255, 128, 0]
    _png_with_sbit(tmp_path / "plain.png", image, None)
    with pytest.warns(UserWarning, match="read as 12-bit data"):
        assert read_rgb(tmp_path / "plain.png")[0, 0].tolist() == [255, 128, 0]
    assert read_rgb(tmp_path / "plain.png", bits=16)[0, 0].tolist() == [16, 8, 0]  # 4095 * 255 / 65535
    full = image * 16 + 15
    _png_with_sbit(tmp_path / "full.png", full, None)
    assert read_rgb(tmp_path / "full.png")[0, 0].tolist() == [255, 128, 0]


def test_huge_label_ids_are_evaluated_correctly():
    small = np.zeros((20, 20), np.int64)
    small[2:8, 2:8], small[10:15, 10:18] = 1, 2
    huge = small.astype(np.uint64)
    huge[small == 1] = np.iinfo(np.uint64).max
    huge[small == 2] = 2 ** 63 + 5
    gt = small.copy()
    gt[10:16, 10:18] = 2
    assert evaluate_frame(huge, gt) == evaluate_frame(small, gt)
    assert evaluate_frame(huge, huge)["overlap_f"] == 1.0


# ------------------------------------------------------------------------------------------------
# Checkpoints already present
# ------------------------------------------------------------------------------------------------

def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


CHECKPOINT_CASES = [
    ("zero bytes", ck.SAM_CHECKPOINTS["vit_b"], b"", False, r"is empty \(0 bytes\)"),
    ("truncated SAM", ck.SAM_CHECKPOINTS["vit_b"], b"x" * 1000, False,
     r"is 1000 bytes, expected 375042383 \(an interrupted download or another file\)"),
    ("truncated DINOv2", ck.DINOV2_CHECKPOINTS["vits14"], b"PK\x03\x04" + b"x" * 100, False,
     "is not a complete torch checkpoint archive"),
    ("SAM of the right size, wrong bytes", ck.CheckpointSpec("sam", "vit_b", "s.pth", "", sha256="0" * 64, size=10),
     b"0123456789", True, r"has SHA-256 84d89877f0d4041e\.\.\., expected 0000000000000000\.\.\. \(damaged\)"),
]


@pytest.mark.parametrize("case, spec, data, full, text", CHECKPOINT_CASES, ids=[c[0] for c in CHECKPOINT_CASES])
def test_damaged_checkpoint_file(tmp_path, case, spec, data, full, text):
    import re

    problem = fetch.checkpoint_problem(spec, _write(tmp_path / spec.filename, data), full=full)
    assert problem is not None and re.search(text, problem), problem


def test_list_marks_damaged_files(tmp_path, capsys):
    _write(tmp_path / ck.SAM_CHECKPOINTS["vit_b"].filename, b"")
    assert fetch.fetch_main(["--list", "--cache-dir", str(tmp_path)]) == 1
    line = next(x for x in capsys.readouterr().out.splitlines() if "--sam vit_b" in x)
    assert "DAMAGED" in line and "is empty (0 bytes)" in line
    assert "fetch-models --sam vit_b" in line and "--force" in line


# ------------------------------------------------------------------------------------------------
# Damaged runs
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def root(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("scenes")
    for i in range(N_FRAMES):
        save_scene(make_scene(i), folder, name=f"frame{i:02d}")
    return folder


def _run(root, out, **kwargs):
    kwargs.setdefault("config", PipelineConfig())
    return run_reproduction("folder", root, "zisvfm-", out, backends_factory=fake_backends, progress=False,
                            plots=False, **kwargs)


@pytest.fixture(scope="module")
def reference(root, tmp_path_factory) -> dict:
    return _run(root, tmp_path_factory.mktemp("reference") / "run")


def _append_line(text):
    def damage(out):
        with open(out / "frames.jsonl", "a") as handle:
            handle.write(text + "\n")
    return damage


def _repeat_line(changed: bool):
    def damage(out):
        line = (out / "frames.jsonl").read_text().splitlines()[1]
        if changed:
            record = json.loads(line)
            record["session"] = "someone-else"
            line = json.dumps(record)
        _append_line(line)(out)
    return damage


def _delete_run_json_and_reshard(out):
    (out / "run.json").unlink()


def _stored_by_other_code(out):
    info = json.loads((out / "run.json").read_text())
    info["code_digest"] = "0" * 16          # as if the frames were made before a `git pull`
    (out / "run.json").write_text(json.dumps(info))


RUN_ERROR_CASES = [
    ("last line {}", _append_line("{}"), {}, ValueError,
     r"line 6 is damaged \('\{\}' lacks frame_id, index, identity_hash.*delete that line"),
    ("line of another shape", _append_line('{"index": 3}'), {}, ValueError, "line 6 is damaged.*lacks frame_id"),
    ("one frame recorded twice, differently", _repeat_line(True), {}, ValueError,
     "frame 'frame01' \\(index 1\\) is recorded twice with different content.*delete one of its lines"),
    ("smaller --limit", lambda out: None, {"limit": 3}, RunMismatchError,
     r"covers the first 5 frames \(no --limit\) and --limit 3 would shrink it to 3; repeat no --limit"),
    ("run.json deleted, another shard asked", _delete_run_json_and_reshard, {"shard": (1, 2)}, RunMismatchError,
     r"run.json is missing \(deleted\?\).*outside shard 1/2.*restore run.json"),
    ("rerun after a code change", _stored_by_other_code, {}, RunMismatchError,
     r"made by other software; continuing would mix[\s\S]*code_digest\): 0{16} \(stored\) vs [0-9a-f]{16} "
     r"\(now\)[\s\S]*--allow-software-change"),
]


@pytest.mark.parametrize("case, damage, kwargs, error, text", RUN_ERROR_CASES, ids=[c[0] for c in RUN_ERROR_CASES])
def test_damaged_run_is_refused_and_nothing_is_lost(root, tmp_path, case, damage, kwargs, error, text):
    out = tmp_path / "run"
    _run(root, out)
    damage(out)
    before = (out / "frames.jsonl").read_bytes()
    with pytest.raises(error, match=text):
        _run(root, out, **kwargs)
    assert (out / "frames.jsonl").read_bytes() == before


def test_exact_duplicate_line_is_counted_once(root, tmp_path, reference, capsys):
    out = tmp_path / "run"
    _run(root, out)
    _repeat_line(False)(out)
    summary = _run(root, out)
    assert "1 repeated record line(s) removed" in capsys.readouterr().out
    assert summary["n_recorded"] == N_FRAMES and summary["metrics"] == reference["metrics"]
    assert len(FrameLog(out / "frames.jsonl").load()[0]) == N_FRAMES
    # a merge of a folder with a repeated line counts it once as well
    _repeat_line(False)(out)
    assert merge_runs([out], verbose=False)["metrics"] == reference["metrics"]


def test_larger_limit_extends_and_is_recorded(root, tmp_path):
    out = tmp_path / "run"
    assert _run(root, out, limit=2)["n_recorded"] == 2
    assert _run(root, out, limit=4)["n_recorded"] == 4
    assert json.loads((out / "run.json").read_text())["limit"] == 4
    with pytest.raises(RunMismatchError, match="--limit 2 would shrink it to 2; repeat --limit 4"):
        _run(root, out, limit=2)
    assert merge_runs([out], verbose=False)["n_recorded"] == 4


def test_deleted_prediction_png_is_redone(root, tmp_path, reference, capsys):
    out = tmp_path / "run"
    _run(root, out)
    record = FrameLog(out / "frames.jsonl").load()[0][2]
    (out / record["prediction"]).unlink()
    missing = rf"1 recorded PNG file\(s\) are missing \(e.g. {record['prediction']}\)"
    with pytest.raises(FileNotFoundError, match=missing):
        merge_runs([out], verbose=False)
    summary = _run(root, out)
    assert "1 recorded frame(s) lost their PNG files" in capsys.readouterr().out
    assert (out / record["prediction"]).is_file() and summary["metrics"] == reference["metrics"]
    assert json.loads((out / "frames.dropped.jsonl").read_text())["frame_id"] == record["frame_id"]
    assert len(FrameLog(out / "frames.jsonl").load()[0]) == N_FRAMES


def test_deleted_run_json_is_recreated_with_a_warning(root, tmp_path, reference, capsys):
    out = tmp_path / "run"
    _run(root, out)
    (out / "run.json").unlink()
    summary = _run(root, out)
    assert "run.json is missing (deleted?); it is recreated" in capsys.readouterr().out
    assert "recreated" in json.loads((out / "run.json").read_text())
    assert summary["metrics"] == reference["metrics"]


def test_disk_full_gives_one_sentence_and_the_rerun_completes(root, tmp_path, reference, monkeypatch, capsys):
    out = tmp_path / "run"
    real = rec._write_durably
    calls = {"n": 0}

    def fill_up(handle, data):
        calls["n"] += 1
        if calls["n"] > 6:  # run.json, then a few frames' PNGs and records
            handle.write(data[: len(data) // 2])  # a torn write, as a full disk leaves it
            raise OSError(errno.ENOSPC, "No space left on device")
        real(handle, data)

    monkeypatch.setattr(rec, "_write_durably", fill_up)
    with pytest.raises(RunWriteError, match="the disk is full"):
        _run(root, out)
    argv = ["--dataset", "folder", "--root", str(root), "--method", "zisvfm-", "--out", str(out), "--no-progress",
            "--no-plots", "--backends-factory", "test_reproduce:fake_backends"]
    assert reproduce_main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "the disk is full (no space left on device); the frames recorded so far " \
        "are safe: free some space" in err and "Traceback" not in err
    monkeypatch.setattr(rec, "_write_durably", real)
    assert _run(root, out)["metrics"] == reference["metrics"]


def test_on_error_skip_records_the_failed_frame(root, tmp_path, capsys):
    broken = tmp_path / "scenes"
    broken.mkdir()
    for path in root.iterdir():
        (broken / path.name).write_bytes(path.read_bytes())
    (broken / "frame02_rgb.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="frame02_rgb.png"):
        _run(broken, tmp_path / "stop")
    summary = _run(broken, tmp_path / "skip", on_error="skip")
    assert summary["n_failed"] == 1 and summary["n_recorded"] == N_FRAMES and summary["n_evaluated"] == N_FRAMES - 1
    assert summary["failed"][0]["index"] == 2 and "frame02_rgb.png" in summary["failed"][0]["error"]
    assert summary["complete"]
    records = FrameLog(tmp_path / "skip" / "frames.jsonl").load()[0]
    assert [r.get("failed", False) for r in records] == [False, False, True, False, False]
    argv = ["--dataset", "folder", "--root", str(broken), "--method", "zisvfm-", "--out", str(tmp_path / "cli"),
            "--no-progress", "--no-plots", "--on-error", "skip", "--backends-factory", "test_reproduce:fake_backends"]
    capsys.readouterr()
    assert reproduce_main(argv) == 0
    printed = capsys.readouterr().out
    assert "5 of 5 frames recorded, 1 of them failed" in printed and "1 of 5 frames failed" in printed
