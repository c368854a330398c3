"""Bad input, damaged runs and damaged downloads (issue 12): each ends in a correct result or a
one-sentence error that names the input and the fix.

The tables below are (case, input, expected error text); the README's "Troubleshooting" section
lists the common ones and points here. Runs use the tiny deterministic fake roles of test_reproduce.py.
"""
from __future__ import annotations

import dataclasses
import errno
import json
import struct
import zlib
from pathlib import Path

import cv2
import numpy as np
import pytest

from tests.reproduce.test_reproduce import N_FRAMES, fake_backends, make_scene

from zisvfm_lite import ZISVFM, PipelineConfig
from zisvfm_lite.evaluation import evaluate_frame
from zisvfm_lite.models import checkpoints as ck
from zisvfm_lite.models import fetch
from zisvfm_lite.models.interfaces import Backends
from zisvfm_lite.config import BACKENDS
from zisvfm_lite.reproduce import RunMismatchError, merge_runs, run_reproduction
from zisvfm_lite.reproduce import records as rec
from zisvfm_lite.reproduce.cli import merge_main, reproduce_main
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
    ("noise filter zero", dict(noise_filter_mm=0), ValueError, r"noise_filter_mm: expected a number in \(0, inf\]"),
    ("seed as text", dict(seed="a"), TypeError, "seed: expected a whole number >= 0, got str 'a'"),
    ("seed negative", dict(seed=-1), ValueError, "seed: expected a whole number >= 0"),
    ("seed fractional", dict(seed=1.5), TypeError, "seed: expected a whole number"),
    ("unknown colormap", dict(colormap="viridiss"), ValueError, r"colormap: expected one of \('viridis', 'inferno'\)"),
    ("other colormap", dict(colormap="turbo"), ValueError, "colormap: expected one of"),  # neither paper nor released
    ("unknown SAM type", dict(sam_model="vit_x"), ValueError,
     r"sam_model: expected one of \('vit_h', 'vit_l', 'vit_b'.*\), got 'vit_x'"),
    ("SAM type not a string", dict(sam_model=3), TypeError, "sam_model: expected one of"),
    ("unknown DINOv2 variant", dict(vit_model="vitb14_regx"), ValueError, "vit_model: expected one of"),
    ("switch as text", dict(entropy_weighting="no"), TypeError, "entropy_weighting: expected True or False"),
    ("threshold as text", dict(iou_threshold="0.8"), TypeError, r"iou_threshold: expected a number in \(0, 1\]"),
    # refused when the configuration is made, as Algorithm 1 itself would refuse it (issue 26)
    ("theta of zero", dict(iou_threshold=0), ValueError, r"iou_threshold: expected a number in \(0, 1\], got 0"),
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

    from zisvfm_lite.constants import PAPER_AMG_SETTINGS

    # PipelineConfig checks amg_settings against these names, so they must be every argument the generator takes
    names = set(inspect.signature(SamAutomaticMaskGenerator.__init__).parameters) - {"self", "model"}
    assert names == set(PAPER_AMG_SETTINGS)
    good = PipelineConfig(backend="standin", amg_settings={"points_per_side": 16, "point_grids": None})
    assert good.amg_settings["points_per_side"] == 16
    grids = PipelineConfig(amg_settings={"points_per_side": None, "point_grids": [[[0.5, 0.5], [0.1, 0.9]]]})
    assert grids.hash() != PipelineConfig().hash()


def test_every_field_is_stored_and_hashed():
    """to_dict holds every field (no field is left out at its default any more: the compatibility shims for
    runs recorded before a field existed are gone, issue 26), and the hash is pinned to it. Re-pinned by
    issue 26, when ``sam_model_type`` / ``dinov2_variant`` became ``sam_model`` / ``vit_model`` and
    ``max_side`` / ``amg_impl`` entered to_dict at their defaults: the hashes of earlier runs changed."""
    assert set(PipelineConfig().to_dict()) == {f.name for f in dataclasses.fields(PipelineConfig)}
    assert PipelineConfig().hash() == "e6a89eb57482bc32"
    assert PipelineConfig(max_side=640).to_dict()["max_side"] == 640
    assert PipelineConfig(max_side=640).hash() != PipelineConfig().hash()
    assert PipelineConfig(amg_impl="official", device="cpu").hash() == PipelineConfig().hash()
    with pytest.raises(ValueError, match=r"unknown keys \['patch_size'\]"):  # retired settings are refused
        PipelineConfig.from_dict({**PipelineConfig().to_dict(), "patch_size": 14})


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
            "--no-plots", "--backends-factory", "tests.reproduce.test_reproduce:fake_backends"]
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
            "--no-progress", "--no-plots", "--on-error", "skip", "--backends-factory",
            "tests.reproduce.test_reproduce:fake_backends"]
    capsys.readouterr()
    assert reproduce_main(argv) == 0
    printed = capsys.readouterr().out
    assert "5 of 5 frames recorded, 1 of them failed" in printed and "1 of 5 frames failed" in printed


# ------------------------------------------------------------------------------------------------
# Issue 27: runs, merges and exports refuse what would crash, lose or mislead
# ------------------------------------------------------------------------------------------------

def _cli_args(root, out, *extra):
    return ["--dataset", "folder", "--root", str(root), "--method", "zisvfm-", "--out", str(out), "--no-progress",
            "--no-plots", "--backends-factory", "tests.reproduce.test_reproduce:fake_backends", *extra]


def _edit_record(line: int, **changes):
    def damage(out):
        lines = (out / "frames.jsonl").read_text().splitlines()
        lines[line - 1] = json.dumps(dict(json.loads(lines[line - 1]), **changes))
        (out / "frames.jsonl").write_text("\n".join(lines) + "\n")
    return damage


def _foreign_record(out):
    """A record of a frame that is not in the dataset (copied in from a larger run)."""
    first = json.loads((out / "frames.jsonl").read_text().splitlines()[0])
    _append_line(json.dumps(dict(first, index=7, frame_id="frame07", name="frame07")))(out)


def _write_run_json(text):
    def damage(out):
        (out / "run.json").write_text(text)
    return damage


RECORD_CASES = [
    ("index as text", _edit_record(2, index="1"), ValueError,
     r"line 2 is damaged .*has a field of the wrong type, index: expected a whole number >= 0, got str '1'.*"
     "delete that line"),
    ("index negative", _edit_record(2, index=-1), ValueError, "index: expected a whole number >= 0, got -1"),
    ("index a bool", _edit_record(1, index=True), ValueError, "index: expected a whole number >= 0, got bool"),
    ("metrics not a dict", _edit_record(3, metrics=[0.5]), ValueError, "metrics: expected dict or null, got list"),
    ("frame id a number", _edit_record(3, frame_id=3), ValueError, "frame_id: expected str, got int"),
    ("a frame not in the dataset", _foreign_record, RunMismatchError,
     r"1 record\(s\) \(e.g. frame 'frame07', index 7\) are not among the 5 frames this run covers.*delete their "
     "lines"),
    ("run.json without its keys", _write_run_json('{"format": 1}'), ValueError,
     r"run.json: identity, shard, dataset_size missing or of the wrong type \(damaged\?\); restore it from a "
     "backup, or delete it and run the same command again"),
    ("run.json without identity keys", _write_run_json('{"identity": {}, "shard": [0, 1], "dataset_size": 5}'),
     ValueError, "identity.method, identity.config, .* missing or of the wrong type"),
    ("run.json not JSON", _write_run_json('{"identity": '), ValueError,
     r"run.json: not valid JSON .*; restore it from a backup, or delete it and run the same command again"),
]


@pytest.mark.parametrize("case, damage, error, text", RECORD_CASES, ids=[c[0] for c in RECORD_CASES])
def test_records_and_run_json_are_checked_when_read(root, tmp_path, capsys, case, damage, error, text):
    out = tmp_path / "run"
    _run(root, out)
    damage(out)
    before = (out / "frames.jsonl").read_bytes()
    with pytest.raises(error, match=text):
        _run(root, out)
    assert (out / "frames.jsonl").read_bytes() == before
    capsys.readouterr()
    assert reproduce_main(_cli_args(root, out)) == 2  # the same sentence, no traceback
    assert "Traceback" not in capsys.readouterr().err
    if "run.json" in case:  # the fix the message gives works
        (out / "run.json").unlink()
        assert _run(root, out)["n_recorded"] == N_FRAMES


def test_merge_refuses_records_of_frames_outside_the_run(root, tmp_path, capsys):
    out = tmp_path / "run"
    _run(root, out)
    _foreign_record(out)
    with pytest.raises(ValueError, match=r"\(e.g. frame 'frame07', index 7\) are not frames of shard 0/1 of this "
                                         r"run \(5 frames, no --limit\); delete their lines"):
        merge_runs([out], verbose=False)
    assert merge_main([str(out), "--out", str(tmp_path / "merged"), "--no-plots"]) == 2
    assert "none missing or twice" not in capsys.readouterr().out and not (tmp_path / "merged").exists()


def test_merge_refuses_an_output_folder_that_is_or_is_inside_an_input(root, tmp_path, capsys):
    shards = [tmp_path / "shard0", tmp_path / "shard1"]
    for i, folder in enumerate(shards):
        _run(root, folder, shard=(i, 2))
    before = [(f / "frames.jsonl").read_bytes() for f in shards]
    with pytest.raises(ValueError, match=r"--out .*shard1: is the input run folder .*shard1; merging there would "
                                         "overwrite that shard's frames.jsonl"):
        merge_runs(shards, out=shards[1], verbose=False)
    assert merge_main([str(s) for s in shards] + ["--out", str(shards[0] / "merged"), "--no-plots"]) == 2
    assert "is inside the input run folder" in capsys.readouterr().err
    assert [(f / "frames.jsonl").read_bytes() for f in shards] == before
    assert merge_main([str(s) for s in shards] + ["--out", str(tmp_path / "merged"), "--no-plots"]) == 0
    assert merge_runs(shards, verbose=False)["n_recorded"] == N_FRAMES  # the shards still merge


def test_a_bundled_run_is_pinned_to_its_data_root(root, tmp_path, monkeypatch):
    """ZISVFM_DATA_DIR pointed at other scene files with the same names: resuming is refused by name."""
    from zisvfm_lite.scenes import datasets

    other = tmp_path / "other-data"
    other.mkdir()
    for i in range(N_FRAMES):
        save_scene(make_scene(N_FRAMES - 1 - i), other, name=f"frame{i:02d}")  # same names, other pixels
    out = tmp_path / "run"
    monkeypatch.setattr(datasets, "BUNDLED_DIR", root)
    run_reproduction("bundled", None, "zisvfm-", out, config=PipelineConfig(), backends_factory=fake_backends,
                     progress=False, plots=False, limit=3)
    identity = json.loads((out / "run.json").read_text())["identity"]
    assert identity["root"] is None and identity["data_root"] == str(root.resolve())
    monkeypatch.setattr(datasets, "BUNDLED_DIR", other)
    with pytest.raises(RunMismatchError, match=rf"data_root: '{root.resolve()}' \(stored\) vs '{other.resolve()}'"):
        run_reproduction("bundled", None, "zisvfm-", out, config=PipelineConfig(), backends_factory=fake_backends,
                         progress=False, plots=False)


def test_a_run_is_pinned_to_its_frame_list(root, tmp_path):
    """A frame renamed beyond the recorded ones (same count): the frame-list digest differs."""
    data = tmp_path / "data"
    data.mkdir()
    for path in root.iterdir():
        (data / path.name.replace("frame04", "frame09")).write_bytes(path.read_bytes())
    out = tmp_path / "run"
    _run(data, out, limit=2)
    (data / "frame09_rgb.png").rename(data / "frame08_rgb.png")
    for kind in ("depth", "label"):
        (data / f"frame09_{kind}.png").rename(data / f"frame08_{kind}.png")
    with pytest.raises(RunMismatchError, match=r"frames_digest: '[0-9a-f]{16}' \(stored\) vs '[0-9a-f]{16}' \(now\)"):
        _run(data, out, limit=2)


def test_grasp_export_refuses_a_principal_point_outside_the_image(root, capsys):
    from zisvfm_lite.robot.cli import export_main

    base = ["--rgb", str(root / "frame00_rgb.png"), "--depth", str(root / "frame00_depth.png"), "--backend",
            "standin", "--out", str(root.parent / "grasp.npy")]
    assert export_main(base + ["--K", "570,570,5000,240"]) == 2
    err = capsys.readouterr().err
    assert "principal point (cx, cy) = (5000, 240) lies outside the 128x96 image" in err
    assert not (root.parent / "grasp.npy").exists()
    # --K starting with a negative number reaches the intrinsics check, not argparse's "expected one argument"
    assert export_main(base + ["--K", "-570,570,64,48"]) == 2
    err = capsys.readouterr().err
    assert "--K: intrinsics.fx: expected a focal length > 0 in pixels, got -570.0" in err and "expected one" not in err


def test_k_read_from_a_file_is_checked_for_shape(tmp_path):
    from zisvfm_lite.camera import parse_intrinsics

    np.save(tmp_path / "k.npy", np.array([[570.0, 570.0], [320.0, 240.0]]))
    with pytest.raises(ValueError, match=r"--K file .*k.npy: expected 4 numbers fx,fy,cx,cy, the 9 numbers of K or "
                                         r"a 3x3 K, got 4 number\(s\) of shape \(2, 2\)"):
        parse_intrinsics(str(tmp_path / "k.npy"))
    np.save(tmp_path / "k4.npy", np.array([570.0, 570.0, 320.0, 240.0]))
    assert parse_intrinsics(str(tmp_path / "k4.npy")).cx == 320.0


def _read_only(monkeypatch, folder: Path):
    """Make writes under ``folder`` fail as on a read-only file system (root ignores chmod)."""
    real_mkdir, real_open = Path.mkdir, open

    def mkdir(self, *args, **kwargs):
        if str(self).startswith(str(folder)) and not self.is_dir():
            raise OSError(errno.EROFS, "Read-only file system", str(self))
        return real_mkdir(self, *args, **kwargs)

    def opener(path, mode="r", *args, **kwargs):
        if str(path).startswith(str(folder)) and any(m in mode for m in "wax+"):
            raise OSError(errno.EROFS, "Read-only file system", str(path))
        return real_open(path, mode, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", mkdir)
    monkeypatch.setattr(rec, "open", opener, raising=False)


@pytest.mark.parametrize("finished", [False, True], ids=["new run", "rerun of a finished run"])
def test_out_on_a_read_only_file_system(root, tmp_path, monkeypatch, capsys, finished):
    out = tmp_path / "ro" / "run"
    if finished:
        _run(root, out)
    _read_only(monkeypatch, tmp_path / "ro")
    assert reproduce_main(_cli_args(root, out)) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "Traceback" not in err
    assert "could not be written (Read-only file system); check that the folder is writable" in err


def test_out_naming_a_file_or_a_records_folder(root, tmp_path, capsys):
    target = tmp_path / "notes.txt"
    target.write_text("my notes")
    assert reproduce_main(_cli_args(root, target)) == 2
    assert "--out " + str(target) + ": is a file, not a folder" in capsys.readouterr().err
    assert target.read_text() == "my notes"
    out = tmp_path / "run"
    _run(root, out)
    assert merge_main([str(out), "--out", str(target), "--no-plots"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err and target.read_text() == "my notes"
    folder_log = tmp_path / "odd"
    (folder_log / "frames.jsonl").mkdir(parents=True)
    with pytest.raises(ValueError, match=r"frames.jsonl: is a folder, not a file; move it out of the way"):
        _run(root, folder_log)
    assert reproduce_main(_cli_args(root, folder_log)) == 2 and "Traceback" not in capsys.readouterr().err


_INTERRUPT = {"calls": 0}


def interrupting_backends(config=None):
    """The fake roles, with Ctrl-C arriving during the third frame."""
    backends = fake_backends(config)
    generate = backends.proposals.generate

    def generate_or_interrupt(*args, **kwargs):
        _INTERRUPT["calls"] += 1
        if _INTERRUPT["calls"] == 3:
            raise KeyboardInterrupt
        return generate(*args, **kwargs)

    backends.proposals.generate = generate_or_interrupt
    return backends


def test_ctrl_c_gives_a_resume_hint_and_the_rerun_resumes(root, tmp_path, capsys, reference):
    out = tmp_path / "run"
    argv = _cli_args(root, out)
    argv[argv.index("tests.reproduce.test_reproduce:fake_backends")] = "tests.test_bad_inputs:interrupting_backends"
    _INTERRUPT["calls"] = 0
    try:
        status = reproduce_main(argv)
    except KeyboardInterrupt:
        pytest.fail("Ctrl-C left reproduce_main as a KeyboardInterrupt traceback")
    assert status == 130
    err = capsys.readouterr().err
    assert f"interrupted: the frames recorded so far in {out} are kept; run the same command again to resume" in err
    assert "Traceback" not in err and len(FrameLog(out / "frames.jsonl").load()[0]) == 2
    assert reproduce_main(argv) == 0
    assert "2 of 5 frames already recorded" in capsys.readouterr().out
    assert _run(root, out)["metrics"] == reference["metrics"]


def test_cluster_options_are_refused_for_a_local_run(root, tmp_path, capsys):
    out = tmp_path / "run"
    assert reproduce_main(_cli_args(root, out, "--shards", "4")) == 2
    assert "--shards: only with --launcher slurm" in capsys.readouterr().err and not (out / "frames.jsonl").exists()
    assert reproduce_main(_cli_args(root, out, "--wait")) == 2
    assert "--wait: only with --launcher slurm" in capsys.readouterr().err


def test_a_failed_slurm_submission_leaves_no_launch_behind(root, tmp_path, monkeypatch, capsys):
    import sys

    pytest.importorskip("submitit")
    out = tmp_path / "run"
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent))  # no sbatch / srun
    assert reproduce_main(_cli_args(root, out, "--launcher", "slurm", "--shards", "2")) == 2
    assert "use --launcher local" in capsys.readouterr().err
    assert not (out / "launch.json").exists()
    assert reproduce_main(_cli_args(root, out)) == 0  # the local run the message advises


SET_CASES = [
    ("backend", ["--set", "backend=standin"], "--set backend=standin: backend is set by --backend; use that option"),
    ("tau", ["--set", "tau=0.3"], "tau is set by --tau"),
    ("point prompts", ["--set", "point_prompts=false"], r"point_prompts is set by --method \(zisvfm: with point"),
    ("entropy weighting", ["--set", "entropy_weighting=false"], "is set by --no-entropy-weighting"),
    ("retired patch size", ["--set", "patch_size=14"], r"--set: expected KEY=VALUE with KEY a PipelineConfig field"),
    ("not JSON", ["--set", "amg_settings={points_per_side: 16}"],
     r"amg_settings: expected a dict.*VALUE is read as JSON and this is not valid JSON \(e.g. --set "
     r"'amg_settings=\{\"points_per_side\": 16\}'"),
]


@pytest.mark.parametrize("case, extra, text", SET_CASES, ids=[c[0] for c in SET_CASES])
def test_set_refuses_what_the_command_line_owns_and_says_why(root, tmp_path, capsys, case, extra, text):
    import re

    from zisvfm_lite.reproduce.cli import config_from_args, reproduce_parser

    with pytest.raises(ValueError, match=text):
        config_from_args(reproduce_parser().parse_args(_cli_args(root, tmp_path / "run", *extra)))
    assert reproduce_main(_cli_args(root, tmp_path / "run", *extra)) == 2
    assert re.search(text, capsys.readouterr().err) and not (tmp_path / "run").exists()  # before the first frame


def test_set_of_text_values():
    from zisvfm_lite.reproduce.cli import config_from_args, reproduce_parser

    def config(*extra):
        return config_from_args(reproduce_parser().parse_args(_cli_args("r", "o", *extra)))

    assert config("--set", "colormap=inferno").colormap == "inferno"  # text needs no JSON quotes


def test_a_bad_tau_sweep_is_refused_before_the_first_frame(root, tmp_path, capsys):
    out = tmp_path / "run"
    with pytest.raises(ValueError, match=r"taus: expected 'START:STOP:STEP' \(STEP > 0\) or 'a,b,c', got '1:0:0.1'"):
        _run(root, out, taus="1:0:0.1")
    assert not (out / "frames.jsonl").exists()
    assert reproduce_main(_cli_args(root, out, "--tau-sweep", "0:1:0")) == 2 and not (out / "frames.jsonl").exists()
    _run(root, out)
    assert merge_main([str(out), "--out", str(tmp_path / "m"), "--tau-sweep", "x:y", "--no-plots"]) == 2
    assert "taus: expected" in capsys.readouterr().err and not (tmp_path / "m").exists()


def test_every_frame_failing_under_skip_exits_non_zero(root, tmp_path, capsys):
    broken = tmp_path / "scenes"
    broken.mkdir()
    for path in root.iterdir():
        (broken / path.name).write_bytes(b"not a png" if path.name.endswith("_rgb.png") else path.read_bytes())
    out = tmp_path / "run"
    assert reproduce_main(_cli_args(broken, out, "--on-error", "skip")) == 1
    captured = capsys.readouterr()
    assert "error: all 5 recorded frames of" in captured.err and "no table was written" in captured.err
    assert "summary.csv" not in captured.out and not (out / "summary.csv").exists()
    assert merge_main([str(out), "--out", str(tmp_path / "merged"), "--no-plots"]) == 1  # a merge of it: the same
    assert "error: all 5 frames of the shards failed" in capsys.readouterr().err


def test_grasp_export_from_a_run_with_a_damaged_run_json(root, tmp_path, capsys):
    from zisvfm_lite.robot.cli import export_main

    out = tmp_path / "run"
    _run(root, out)
    (out / "run.json").write_text('{"format": 1}')
    argv = ["--run", str(out), "--frame", "0", "--K", "100,100,64,48", "--out", str(tmp_path / "g.npy")]
    assert export_main(argv) == 2
    assert "run.json: identity, shard, dataset_size missing or of the wrong type (damaged?)" in capsys.readouterr().err


@pytest.mark.parametrize("kind", ["ocid", "osd", "hiod", "folder"])
def test_root_naming_a_file_says_so(tmp_path, kind):
    from zisvfm_lite.scenes.datasets import open_dataset

    (tmp_path / "archive.zip").write_bytes(b"PK")
    with pytest.raises(FileNotFoundError, match=rf"{kind} dataset: expected a folder at .*archive.zip .*but it is a "
                                                r"file; give the dataset's folder \(--root\)"):
        open_dataset(kind, tmp_path / "archive.zip")


def test_a_checkpoint_name_taken_by_a_folder(tmp_path, capsys):
    spec = ck.SAM_CHECKPOINTS["vit_b"]
    (tmp_path / spec.filename).mkdir()
    assert fetch.fetch_main(["--list", "--cache-dir", str(tmp_path)]) == 1
    line = next(x for x in capsys.readouterr().out.splitlines() if "--sam vit_b" in x)
    assert "BLOCKED" in line and "is a folder, not a checkpoint file" in line and "missing" not in line
    with pytest.raises(ck.CheckpointDownloadError, match="is a folder, not a checkpoint file, so nothing can be "
                                                         "downloaded under that name; move it away"):
        fetch.download_checkpoint(spec, cache_dir=tmp_path, progress=False)


def test_environment_variables_naming_a_file_are_named(tmp_path, monkeypatch, capsys):
    from zisvfm_lite.scenes import datasets

    not_a_folder = tmp_path / "file"
    not_a_folder.write_text("x")
    monkeypatch.setenv(ck.ENV_VAR, str(not_a_folder))
    with pytest.raises(ValueError, match=rf"\$ZISVFM_CHECKPOINTS = {not_a_folder}: is a file, not a folder of "
                                         "checkpoints; point \\$ZISVFM_CHECKPOINTS at a folder"):
        ck.checkpoint_dirs()
    assert fetch.fetch_main(["--list"]) == 1
    assert "$ZISVFM_CHECKPOINTS" in capsys.readouterr().err
    monkeypatch.setenv("ZISVFM_DATA_DIR", str(not_a_folder))
    monkeypatch.setattr(datasets, "BUNDLED_DIR", not_a_folder)
    with pytest.raises(FileNotFoundError, match=r"\(named by \$ZISVFM_DATA_DIR\), which is a file; point "
                                                r"\$ZISVFM_DATA_DIR at the folder of the bundled scenes"):
        datasets.BundledDataset()


def test_run_notebooks_checks_parameters_before_the_first_notebook(tmp_path, capsys):
    pytest.importorskip("papermill")
    from zisvfm_lite.notebook_runner import NOTEBOOK_DIR, check_parameters, main

    lesson = sorted(NOTEBOOK_DIR.glob("02_*.ipynb"))
    with pytest.raises(SystemExit) as stop:
        main(["--out", str(tmp_path / "nb"), "--only", "02_", "-p", "tau=abc"])
    assert stop.value.code == 2 and not (tmp_path / "nb").exists()
    err = capsys.readouterr().err
    assert "-p tau='abc': 02_stage2_background_removal.ipynb expects float, got str" in err and "Traceback" not in err
    with pytest.raises(ValueError, match=r"-p tau=7: tau: expected a number in \[-2, 2\]"):
        check_parameters({"tau": 7}, lesson)
    with pytest.raises(ValueError, match="-p taus: no notebook to run has this parameter"):
        check_parameters({"taus": 0.5}, lesson)
    check_parameters({"tau": 0.3, "backend": "standin", "device": None}, lesson)


def _osd_root(folder: Path, n: int) -> Path:
    for sub in ("image_color", "disparity", "annotation"):
        (folder / sub).mkdir(parents=True)
    for i in range(n):
        scene = make_scene(i)
        cv2.imwrite(str(folder / "image_color" / f"learn{i}.png"), cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(folder / "disparity" / f"learn{i}.png"), scene.depth.astype(np.uint16))
        cv2.imwrite(str(folder / "annotation" / f"learn{i}.png"), scene.labels.astype(np.uint8))
    return folder


def test_an_incomplete_dataset_is_found_and_marked_beside_the_published_numbers(tmp_path, capsys):
    from zisvfm_lite.cli import main
    from zisvfm_lite.scenes.cli import check_dataset_root

    osd = _osd_root(tmp_path / "OSD", 3)
    ok, report = check_dataset_root(osd)
    assert not ok and "osd dataset at" in report and "3 frames in the reader's layout, the paper used 111: " \
        "INCOMPLETE (108 frames missing" in report
    assert main(["scenes", "--check", str(osd)]) == 1 and "INCOMPLETE" in capsys.readouterr().err
    assert main(["scenes", "--check", str(tmp_path / "nothing")]) == 1
    assert "not a dataset root the kit can read" in capsys.readouterr().err
    summary = run_reproduction("osd", osd, "zisvfm-", tmp_path / "run", config=PipelineConfig(),
                               backends_factory=fake_backends, progress=False, plots=False, verbose=True)
    assert summary["paper_coverage"] == "3 of the 111 osd frames the paper used (incomplete dataset root)"
    assert "NOT COMPARABLE with the published numbers: this run covers 3 of the 111" in capsys.readouterr().out
    for ext in ("csv", "md", "tex"):
        text = (tmp_path / "run" / f"summary.{ext}").read_text()
        assert "(paper)" in text or "paper" in text
        assert "NOT COMPARABLE" in text and "3 of the 111 osd frames the paper used" in text, ext


def test_a_complete_dataset_and_other_datasets_carry_no_mark(root, reference):
    from zisvfm_lite.scenes.datasets import paper_coverage

    assert paper_coverage("ocid", 2390) is None and paper_coverage("folder", 3) is None
    assert paper_coverage("hiod", 74, 10) == "10 of the 74 hiod frames the paper used (--limit)"
    assert reference["paper_coverage"] is None
