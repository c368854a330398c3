"""The reproduction runner: resumable, crash-safe, shardable runs, merges and the tau sweep.

Most tests use tiny deterministic fake model roles (below) on small synthetic scenes written to a
temporary folder, so every figure can be recomputed; one test runs the real stand-in backend on
the bundled scenes. The kill test runs ``python -m zisvfm_lite reproduce`` in a real subprocess
and SIGKILLs it once its first frame is recorded.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from zisvfm_lite.evaluation import METRIC_KEYS, evaluate_frame
from zisvfm_lite.models.interfaces import Backends, PatchFeatures
from zisvfm_lite.pipeline import PipelineConfig
from zisvfm_lite.reproduce import RunMismatchError, merge_runs, run_reproduction, tau_sweep
from zisvfm_lite.reproduce.cli import merge_main, reproduce_main
from zisvfm_lite.reproduce.records import FrameLog, proposals_to_label_map, read_label_png
from zisvfm_lite.reproduce.runner import baseline_labels
from zisvfm_lite.reproduce.runner import parse_shard
from zisvfm_lite.reproduce.run_checks import frame_indices
from zisvfm_lite.scenes.datasets import open_dataset
from zisvfm_lite.scenes.scene import Scene, save_scene

REPO = Path(__file__).resolve().parents[2]
SLEEP_ENV = "ZISVFM_TEST_FRAME_SLEEP"
N_FRAMES = 5


# ------------------------------------------------------------------------------------------------
# Fake model roles: tiny, deterministic, fast (importable by the subprocess as tests.reproduce.test_reproduce:...)
# ------------------------------------------------------------------------------------------------

class FakeProposals:
    """Stage 1: one proposal per connected region of equal depth, plus the union of the two
    nearest objects (a "union mask" for Algorithm 1 to remove). On RGB (no depth given) the
    grey level plays the depth's part. Sleeps ``$ZISVFM_TEST_FRAME_SLEEP`` seconds per call."""

    name = "fake equal-depth components"
    is_standin = True

    def generate(self, colorized_depth, depth_mm=None):
        time.sleep(float(os.environ.get(SLEEP_ENV, "0")))
        surface = depth_mm if depth_mm is not None else np.asarray(colorized_depth).sum(axis=2)
        masks = []
        for value in np.unique(surface):
            components, n = ndimage.label(surface == value)
            masks += [components == k for k in range(1, n + 1)]
        objects = sorted((m for m in masks if m.sum() < 0.5 * m.size), key=lambda m: -m.sum())
        if len(objects) >= 2:
            masks.append(objects[0] | objects[1])
        return [{"segmentation": m, "area": int(m.sum()), "bbox": [0, 0, 1, 1], "predicted_iou": 1.0,
                 "stability_score": 1.0, "point_coords": [[0, 0]]} for m in masks]


class FakeDescriptor:
    """Stage 2: 8-pixel patches; key = (mean colour - 128, 40), so grey background patches are
    alike and a patch's similarity to grey falls with its colour saturation; head 0 attends to
    colourful patches, head 1 almost uniformly."""

    name = "fake colour patches"
    is_standin = True
    patch_size = 8

    def describe(self, rgb):
        k = self.patch_size
        h, w = -(-rgb.shape[0] // k), -(-rgb.shape[1] // k)
        padded = np.full((h * k, w * k, 3), 128.0)
        padded[: rgb.shape[0], : rgb.shape[1]] = rgb
        colour = padded.reshape(h, k, w, k, 3).mean(axis=(1, 3)).reshape(h * w, 3) - 128.0
        key = np.concatenate([colour, np.full((h * w, 1), 40.0)], axis=1)
        saliency = np.linalg.norm(colour, axis=1) + 1.0
        attention = np.stack([saliency / saliency.sum(), np.full(h * w, 1.0 / (h * w)) + 1e-4 * saliency])
        attention /= attention.sum(axis=1, keepdims=True)
        return PatchFeatures(attention=attention, keys=np.stack([key, key * 0.5]), grid_shape=(h, w),
                             patch_size=k, padded_shape=(h * k, w * k))


class FakeSegmenter:
    """Stage 3: the proposal grown by one pixel (so ZISVFM and ZISVFM- differ)."""

    name = "fake dilation"
    is_standin = True

    def set_image(self, rgb):
        self.shape = rgb.shape[:2]

    def segment(self, points=None, boxes=None, proposals=None):
        return np.stack([ndimage.binary_dilation(m) for m in proposals]) if len(proposals) else proposals


def fake_backends(config=None) -> Backends:
    return Backends(FakeProposals(), FakeDescriptor(), FakeSegmenter())


def make_scene(i: int) -> Scene:
    """96x128 grey plane at 1000 mm with three boxes: a saturated one, a pale one and one whose
    saturation changes with i (so stage 2 keeps or drops it depending on tau and frame)."""
    rng = np.random.default_rng(i)
    rgb = np.full((96, 128, 3), 128, np.uint8)
    depth = np.full((96, 128), 1000, np.uint16)
    labels = np.zeros((96, 128), np.int32)
    colours = [(220, 40, 40), (150, 140, 140), (128 + 12 * i, 128, 128 - 10 * i)]
    for k, colour in enumerate(colours):
        y, x = 8 + 30 * k + rng.integers(0, 4), 10 + 36 * k + rng.integers(0, 8)
        height, width = 24 + rng.integers(0, 4), 26 + rng.integers(0, 6)
        rgb[y:y + height, x:x + width] = colour
        depth[y:y + height, x:x + width] = 900 - 40 * k
        labels[y:y + height, x:x + width] = k + 1
    depth[0:3, 0:5] = 0  # a hole
    return Scene(rgb=rgb, depth=depth, labels=labels, name=f"frame{i}")


@pytest.fixture(scope="module")
def scenes_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("scenes")
    for i in range(N_FRAMES):
        save_scene(make_scene(i), root, name=f"frame{i:02d}")
    return root


def run(root, out, method="zisvfm-", **kwargs):
    kwargs.setdefault("config", PipelineConfig())
    kwargs.setdefault("plots", False)
    return run_reproduction("folder", root, method, out, backends_factory=fake_backends, progress=False,
                            **kwargs)


def lines(path) -> list[str]:
    return Path(path).read_text().splitlines()


def frame_metrics(out) -> dict:
    records, torn = FrameLog(Path(out) / "frames.jsonl").load()
    assert not torn
    return {r["frame_id"]: r["metrics"] for r in records}


# ------------------------------------------------------------------------------------------------
# A run and its records
# ------------------------------------------------------------------------------------------------

def test_run_records_every_frame_and_summary_is_the_mean(scenes_root, tmp_path):
    out = tmp_path / "run"
    summary = run(scenes_root, out, plots=True)
    records, torn = FrameLog(out / "frames.jsonl").load()
    assert not torn and len(records) == N_FRAMES == summary["n_evaluated"] and summary["complete"]
    reader = open_dataset("folder", scenes_root)
    for r in records:
        # The stored prediction re-evaluates to the stored metrics, against the dataset's ground truth.
        again = evaluate_frame(read_label_png(out / r["prediction"]), reader[r["index"]].labels)
        assert r["metrics"] == pytest.approx({k: again[k] for k in METRIC_KEYS})
        assert r["config_hash"] == PipelineConfig(point_prompts=False).hash()
        assert len(r["scores"]) == len(r["keep"]) == int(read_label_png(out / r["proposals"]).max())
    for key in METRIC_KEYS:
        assert summary["metrics"][key] == pytest.approx(np.mean([r["metrics"][key] for r in records]))
    info = json.loads((out / "run.json").read_text())
    assert info["identity"]["method"] == "zisvfm-" and info["dataset_size"] == N_FRAMES
    assert info["versions"]["numpy"] == np.__version__
    for name in ("summary.json", "summary.csv", "summary.md", "summary.tex", "f_histograms.png",
                 "worst_frames.png"):
        assert (out / name).stat().st_size > 0, name
    assert "stand-in models" in (out / "summary.md").read_text()
    # The fake's pale box (similarity to grey ~0.8 > tau) is dropped by stage 2 in every frame.
    assert all(not all(r["keep"]) for r in records)


def test_rerun_of_a_finished_run_computes_nothing(scenes_root, tmp_path):
    out = tmp_path / "run"
    first = run(scenes_root, out)
    before = (out / "frames.jsonl").read_bytes()
    second = run(scenes_root, out)
    assert (out / "frames.jsonl").read_bytes() == before
    assert first["metrics"] == second["metrics"]


def test_proposals_png_round_trip_and_overlap_refused():
    masks = np.zeros((3, 5, 6), bool)
    masks[0, :2] = True
    masks[1, 3:, :2] = True
    masks[2, 4, 5] = True
    labels = proposals_to_label_map(masks)
    from zisvfm_lite.reproduce.records import label_map_to_proposals

    assert np.array_equal(label_map_to_proposals(labels, 3), masks)
    masks[1, 0, 0] = True
    with pytest.raises(ValueError, match="disjoint"):
        proposals_to_label_map(masks)


def test_baseline_rules_drop_small_and_huge_masks():
    masks = np.zeros((3, 40, 40), bool)
    masks[0].flat[:499] = True          # under 500 px: background
    masks[1].flat[600:1100] = True      # exactly 500 px: an object
    masks[2].flat[:1281] = True         # 1281 > 0.8 * 1600: background
    labels = baseline_labels(masks)
    assert set(np.unique(labels)) == {0, 2}
    assert (labels == 2).sum() == 500


def test_sam_baselines_run(scenes_root, tmp_path):
    for method in ("sam-depth", "sam-rgb"):
        summary = run(scenes_root, tmp_path / method, method=method, limit=2)
        assert summary["n_evaluated"] == 2
        records, _ = FrameLog(tmp_path / method / "frames.jsonl").load()
        assert "scores" not in records[0]
    # Each box is >= 624 px, so on depth every box survives the 500 px rule; the plane (> 80 %)
    # is dropped, the union of two boxes is an extra mask painted under them.
    reader = open_dataset("folder", scenes_root)
    first = FrameLog(tmp_path / "sam-depth" / "frames.jsonl").load()[0][0]
    pred = read_label_png(tmp_path / "sam-depth" / first["prediction"])
    assert len(np.unique(pred)) - 1 == reader[0].num_objects == 3
    assert first["metrics"]["f_at_075"] == 1.0


# ------------------------------------------------------------------------------------------------
# Crash safety
# ------------------------------------------------------------------------------------------------

def test_sigkilled_subprocess_resumes_to_the_same_summary(scenes_root, tmp_path):
    out = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(REPO), **{SLEEP_ENV: "0.4"})
    command = [sys.executable, "-m", "zisvfm_lite", "reproduce", "--dataset", "folder", "--root", str(scenes_root),
               "--method", "zisvfm-", "--out", str(out), "--backends-factory",
               "tests.reproduce.test_reproduce:fake_backends", "--no-progress", "--no-plots"]
    process = subprocess.Popen(command, cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    try:
        deadline = time.monotonic() + 60
        log = out / "frames.jsonl"
        while time.monotonic() < deadline and process.poll() is None:
            if log.exists() and log.read_bytes().count(b"\n") >= 1:
                break
            time.sleep(0.02)
        assert process.poll() is None, process.communicate()[0].decode()
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == -signal.SIGKILL
    killed_records, _ = FrameLog(log).load()
    assert 1 <= len(killed_records) < N_FRAMES
    killed_session = killed_records[0]["session"]

    resumed = run(scenes_root, out)
    records, torn = FrameLog(log).load()
    assert not torn and len(records) == N_FRAMES
    assert len({r["frame_id"] for r in records}) == N_FRAMES
    # Frames recorded before the kill were kept, not redone.
    assert [r["session"] for r in records[: len(killed_records)]] == [killed_session] * len(killed_records)
    assert {r["session"] for r in records[len(killed_records):]} == {records[-1]["session"]} != {killed_session}

    full = run(scenes_root, tmp_path / "uninterrupted")
    assert resumed["metrics"] == full["metrics"]
    assert frame_metrics(out) == frame_metrics(tmp_path / "uninterrupted")


@pytest.mark.parametrize("tear", ["half a line", "all but the newline"])
def test_torn_last_line_is_redone(scenes_root, tmp_path, tear):
    out = tmp_path / "run"
    full = run(scenes_root, out)
    log = out / "frames.jsonl"
    text = log.read_bytes()
    last_start = text.rstrip(b"\n").rfind(b"\n") + 1
    cut = last_start + (len(text) - last_start) // 2 if tear == "half a line" else len(text) - 1
    log.write_bytes(text[:cut])
    assert FrameLog(log).load()[1] is True  # detected as torn

    resumed = run(scenes_root, out)
    records, torn = FrameLog(log).load()
    assert not torn and len(records) == N_FRAMES
    assert records[-1]["session"] != records[0]["session"]  # the torn frame was redone
    assert resumed["metrics"] == full["metrics"]


def test_unparseable_middle_line_is_an_error(scenes_root, tmp_path):
    out = tmp_path / "run"
    run(scenes_root, out, limit=3)
    text = lines(out / "frames.jsonl")
    text[1] = text[1][:10]
    (out / "frames.jsonl").write_text("\n".join(text) + "\n")
    with pytest.raises(ValueError, match="line 2"):
        run(scenes_root, out, limit=3)


def test_code_digest_follows_the_source_and_is_recorded(scenes_root, tmp_path, monkeypatch):
    from zisvfm_lite import constants
    from zisvfm_lite.reproduce.run_checks import code_digest

    digest = code_digest()
    assert len(digest) == 16 and int(digest, 16) >= 0
    # On a copy of a package: one changed byte, a renamed file or a new module change the digest;
    # files that are not Python source do not.
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "a.py").write_text("x = 1\n")
    (package / "sub" / "b.py").write_text("y = 2\n")
    monkeypatch.setattr(constants, "PACKAGE_DIR", package)
    fresh = code_digest.__wrapped__                      # bypass the per-process cache
    seen = [fresh()]
    (package / "notes.txt").write_text("not code")
    assert fresh() == seen[0]
    (package / "a.py").write_text("x = 2\n")
    seen.append(fresh())
    (package / "sub" / "b.py").rename(package / "sub" / "c.py")
    seen.append(fresh())
    (package / "d.py").write_text("")
    seen.append(fresh())
    assert len(set(seen)) == 4
    monkeypatch.undo()
    run(scenes_root, tmp_path / "run", limit=2)
    info = json.loads((tmp_path / "run" / "run.json").read_text())
    assert info["code_digest"] == digest
    assert info["sessions"][-1]["code_digest"] == digest
    assert info["sessions"][-1]["versions"] == info["versions"]


@pytest.mark.parametrize("change", ["code", "numpy"])
def test_resuming_with_other_software_is_refused_unless_allowed(scenes_root, tmp_path, monkeypatch, change):
    from zisvfm_lite.reproduce import runner

    out = tmp_path / "run"
    run(scenes_root, out, limit=2)
    stored = json.loads((out / "run.json").read_text())
    if change == "code":
        monkeypatch.setattr(runner, "code_digest", lambda: "0123456789abcdef")
        expected = rf"code_digest\): {stored['code_digest']} \(stored\) vs 0123456789abcdef \(now\)"
    else:
        real = runner.package_versions
        monkeypatch.setattr(runner, "package_versions", lambda: {**real(), "numpy": "0.0.1"})
        expected = rf"numpy: '{stored['versions']['numpy']}' \(stored\) vs '0.0.1' \(now\)"
    with pytest.raises(RunMismatchError, match=expected):
        run(scenes_root, out, limit=3)
    assert len(lines(out / "frames.jsonl")) == 2            # nothing was added
    assert json.loads((out / "run.json").read_text()) == stored  # nor rewritten

    with pytest.warns(UserWarning, match="continuing with other software"):
        summary = run(scenes_root, out, limit=3, allow_software_change=True)
    assert summary["n_evaluated"] == 3
    info = json.loads((out / "run.json").read_text())
    assert len(info["sessions"]) == 2
    assert "software_changes" not in info["sessions"][0]
    assert any(change in line for line in info["sessions"][1]["software_changes"])
    # A later session compares with the latest software; the machine may change (not compared).
    now = runner.package_versions
    monkeypatch.setattr(runner, "package_versions", lambda: {**now(), "platform": "another-machine"})
    assert run(scenes_root, out, limit=4)["n_evaluated"] == 4


def test_cli_refuses_other_software_and_names_the_flag(scenes_root, tmp_path, monkeypatch, capsys):
    from zisvfm_lite.reproduce import runner

    out = tmp_path / "run"
    run(scenes_root, out, limit=2)
    monkeypatch.setattr(runner, "code_digest", lambda: "fedcba9876543210")
    argv = ["--dataset", "folder", "--root", str(scenes_root), "--method", "zisvfm-", "--out", str(out),
            "--limit", "3", "--no-progress", "--no-plots", "--backends-factory",
            "tests.reproduce.test_reproduce:fake_backends"]
    assert reproduce_main(argv) == 2
    err = capsys.readouterr().err
    assert "made by other software" in err and "--allow-software-change" in err
    with pytest.warns(UserWarning, match="continuing with other software"):
        assert reproduce_main(argv + ["--allow-software-change"]) == 0
    assert len(lines(out / "frames.jsonl")) == 3


def test_allow_software_change_must_be_a_bool(scenes_root, tmp_path):
    with pytest.raises(TypeError, match="allow_software_change: expected True or False"):
        run(scenes_root, tmp_path / "run", allow_software_change="yes")


def test_changed_configuration_is_refused(scenes_root, tmp_path, capsys):
    out = tmp_path / "run"
    run(scenes_root, out, limit=2)
    with pytest.raises(RunMismatchError, match=r"config\.tau: 0\.47 \(stored\) vs 0\.3 \(now\)"):
        run(scenes_root, out, limit=2, config=PipelineConfig(tau=0.3))
    with pytest.raises(RunMismatchError, match=r"method: 'zisvfm-' \(stored\) vs 'zisvfm' \(now\)"):
        run(scenes_root, out, method="zisvfm", limit=2)
    with pytest.raises(RunMismatchError, match="shard 0/1, not 1/2"):
        run(scenes_root, out, shard=(1, 2))
    # The CLI says the same and exits with 2, touching nothing.
    before = (out / "frames.jsonl").read_bytes()
    code = reproduce_main(["--dataset", "folder", "--root", str(scenes_root), "--method", "zisvfm-",
                           "--out", str(out), "--no-entropy-weighting", "--no-progress",
                           "--backends-factory", "tests.reproduce.test_reproduce:fake_backends"])
    assert code == 2
    assert "config.entropy_weighting: True (stored) vs False (now)" in capsys.readouterr().err
    assert (out / "frames.jsonl").read_bytes() == before
    # A larger --limit on the same identity extends the run.
    assert run(scenes_root, out, limit=4)["n_recorded"] == 4


def test_from_dict_reads_what_to_dict_stores_and_refuses_unknown_keys():
    config = PipelineConfig(tau=0.3, max_side=640)
    assert PipelineConfig.from_dict(json.loads(json.dumps(config.to_dict()))) == config
    with pytest.raises(ValueError, match=r"unknown keys \['no_such_setting'\]"):
        PipelineConfig.from_dict({"no_such_setting": 1})


def test_shard_parsing_and_frame_split():
    assert parse_shard("1/3") == (1, 3) and parse_shard((0, 1)) == (0, 1)
    for bad in ("3/3", "1", "a/b", (-1, 2), "0/0"):
        with pytest.raises(ValueError, match="shard"):
            parse_shard(bad)
    parts = [frame_indices(10, 7, (i, 3)) for i in range(3)]
    assert sorted(sum(parts, [])) == list(range(7)) and parts[1] == [1, 4]


# ------------------------------------------------------------------------------------------------
# Shards and merges
# ------------------------------------------------------------------------------------------------

@pytest.fixture()
def shards(scenes_root, tmp_path):
    dirs = [tmp_path / f"shard{i}" for i in range(2)]
    for i, folder in enumerate(dirs):
        run(scenes_root, folder, shard=(i, 2))
    return dirs


def test_two_shards_merged_equal_one_full_run(scenes_root, tmp_path, shards):
    full = run(scenes_root, tmp_path / "full")
    merged = merge_runs(shards, out=tmp_path / "merged", plots=False, verbose=False)
    assert merged["metrics"] == full["metrics"]  # bit for bit: both sum in frame order
    assert merged["n_recorded"] == N_FRAMES and merged["shards"] == [[0, 2], [1, 2]]
    merged_lines = lines(tmp_path / "merged" / "frames.jsonl")
    assert [json.loads(x)["index"] for x in merged_lines] == list(range(N_FRAMES))
    assert (tmp_path / "merged" / "summary.csv").read_text() == (tmp_path / "full" / "summary.csv").read_text()
    assert merge_main([str(d) for d in shards] + ["--no-plots"]) == 0


def test_merge_detects_missing_shard_frame_and_duplicates(shards, capsys):
    with pytest.raises(ValueError, match=r"missing shard\(s\) 1/2"):
        merge_runs(shards[:1], verbose=False)
    with pytest.raises(ValueError, match=r"shard\(s\) 0/2 given more than once"):
        merge_runs([shards[0], shards[0], shards[1]], verbose=False)
    log1 = shards[1] / "frames.jsonl"
    original = log1.read_text()
    # A frame missing from every shard.
    kept = original.splitlines()[:-1]
    log1.write_text("\n".join(kept) + "\n")
    missing_index = json.loads(original.splitlines()[-1])["index"]
    with pytest.raises(ValueError, match=rf"1 of {N_FRAMES} frames are missing .*\[{missing_index}\]"):
        merge_runs(shards, verbose=False)
    assert merge_main([str(d) for d in shards]) == 2
    assert "missing" in capsys.readouterr().err
    # A frame counted twice (a record of shard 0 copied into shard 1): not a frame of shard 1 (issue 27),
    # and with its index moved into shard 1, still one frame recorded twice.
    log1.write_text(original + lines(shards[0] / "frames.jsonl")[0] + "\n")
    with pytest.raises(ValueError, match=r"\(e.g. frame 'frame00', index 0\) are not frames of shard 1/2"):
        merge_runs(shards, verbose=False)
    copied = dict(json.loads(lines(shards[0] / "frames.jsonl")[0]), index=1)
    log1.write_text(original.replace(lines(shards[1] / "frames.jsonl")[0] + "\n", "") + json.dumps(copied) + "\n")
    with pytest.raises(ValueError, match="recorded more than once"):
        merge_runs(shards, verbose=False)


def test_merge_warns_when_shards_were_made_by_other_software(scenes_root, tmp_path, shards):
    merged = merge_runs(shards, out=tmp_path / "same", plots=False, verbose=False)
    assert merged["software_notes"] == []
    info_path = shards[1] / "run.json"
    info = json.loads(info_path.read_text())
    info["code_digest"] = "0" * 16
    info["versions"] = {**info["versions"], "torch": "0.0.1", "platform": "another-node"}
    info_path.write_text(json.dumps(info))
    with pytest.warns(UserWarning, match="not all made by the same software"):
        merged = merge_runs(shards, out=tmp_path / "mixed", plots=False, verbose=False)
    notes = merged["software_notes"]
    assert len(notes) == 2 and any("torch: " in n for n in notes) and any("code_digest" in n for n in notes)
    assert json.loads((tmp_path / "mixed" / "merge.json").read_text())["software_notes"] == notes


def test_merge_refuses_disagreeing_configurations(scenes_root, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    run(scenes_root, a, shard=(0, 2))
    run(scenes_root, b, shard=(1, 2), config=PipelineConfig(tau=0.5))
    with pytest.raises(RunMismatchError, match=r"config\.tau: 0\.47 \(first\) vs 0\.5 \(this\)"):
        merge_runs([a, b], verbose=False)


# ------------------------------------------------------------------------------------------------
# The tau sweep (Fig. 9) from stored scores
# ------------------------------------------------------------------------------------------------

def test_tau_sweep_equals_full_reruns_at_each_tau(scenes_root, tmp_path):
    out = tmp_path / "base"
    base = run(scenes_root, out)
    taus = [0.1, 0.47, 0.9]
    sweep = tau_sweep([out], taus, progress=False)
    assert sweep["n_frames"] == N_FRAMES
    for i, tau in enumerate(taus):
        rerun = base if tau == 0.47 else run(scenes_root, tmp_path / f"tau{tau}", config=PipelineConfig(tau=tau))
        for key in METRIC_KEYS:
            assert sweep["metrics"][key][i] == pytest.approx(rerun["metrics"][key], abs=1e-12), (tau, key)
    # A higher tau keeps more masks: recall cannot fall.
    assert sweep["metrics"]["overlap_recall"][0] <= sweep["metrics"]["overlap_recall"][2]
    assert sweep["metrics"]["overlap_recall"][0] < sweep["metrics"]["overlap_recall"][2]


def test_tau_sweep_written_and_refused_for_prompted_runs(scenes_root, tmp_path):
    out = tmp_path / "sweep"
    run(scenes_root, out, limit=2, taus="0:1:0.25")
    rows = lines(out / "tau_sweep.csv")
    assert rows[0].startswith("tau,Overlap P") and [r.split(",")[0] for r in rows[1:]] == \
        ["0", "0.25", "0.5", "0.75", "1"]
    assert (out / "tau_sweep.png").stat().st_size > 0
    assert "no numbers" in json.loads((out / "tau_sweep.json").read_text())["note"]
    run(scenes_root, tmp_path / "prompted", method="zisvfm", limit=1)
    with pytest.raises(ValueError, match="zisvfm-"):
        tau_sweep([tmp_path / "prompted"], [0.5], progress=False)


# ------------------------------------------------------------------------------------------------
# The stand-in backend over the bundled scenes
# ------------------------------------------------------------------------------------------------

def test_bundled_scenes_with_the_standin_backend(tmp_path, capsys):
    out = tmp_path / "bundled"
    # Shard 1/5 of the five bundled scenes is one frame (flat_and_thin): quick, and through the CLI.
    code = reproduce_main(["--dataset", "bundled", "--method", "zisvfm-", "--backend", "standin", "--out", str(out),
                           "--shard", "1/5", "--no-progress", "--no-plots"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "stand-in models, not the paper's SAM/DINOv2" in printed and "| ZISVFM- | bundled | 1 |" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["is_standin"] and summary["n_evaluated"] == 1
    assert all(0.0 <= summary["metrics"][k] <= 1.0 for k in METRIC_KEYS)
    record = FrameLog(out / "frames.jsonl").load()[0][0]
    assert record["frame_id"] == open_dataset("bundled").frame_id(1)
    labels = read_label_png(out / record["prediction"])
    assert record["n_pred"] == len(np.unique(labels)) - 1
    again = evaluate_frame(labels, open_dataset("bundled")[1].labels)
    assert record["metrics"] == pytest.approx({k: again[k] for k in METRIC_KEYS})
