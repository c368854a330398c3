"""Cluster runs: ``reproduce --launcher slurm`` through submitit.

The array is run for real with submitit's local executor (one subprocess per shard, the
stand-in backend on small synthetic scenes): one shard is SIGKILLed after its first frame,
the rerun resubmits only that shard, keeps its recorded frames, and the merge equals one
uninterrupted run. The SLURM path itself runs against fake ``sbatch`` / ``srun`` / ``sacct``
scripts, which record the sbatch file and report job states, so the job array, its options
and the resubmission rules are checked without a cluster.
"""
from __future__ import annotations

import json
import os
import pickle
import signal
import stat
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("submitit")

from zisvfm_lite.pipeline import PipelineConfig, resolve_backends  # noqa: E402
from zisvfm_lite.reproduce import run_reproduction  # noqa: E402
from zisvfm_lite.reproduce.cli import merge_main, reproduce_main  # noqa: E402
from zisvfm_lite.reproduce.launcher import (ClusterOptions, ShardJob, launch_shards, parse_time_limit,  # noqa: E402
                                            shard_folder, shard_statuses)
from zisvfm_lite.reproduce.records import FrameLog, read_json  # noqa: E402
from zisvfm_lite.scenes import generate_scene, save_scene  # noqa: E402

REPO = Path(__file__).resolve().parents[2]   # the submitit tasks import tests.reproduce.test_launcher from here
SLEEP_ENV = "ZISVFM_TEST_LAUNCHER_SLEEP"
N_FRAMES = 6
FACTORY = "tests.reproduce.test_launcher:slow_standin"


def slow_standin(config):
    """The stand-in backend, with ``$ZISVFM_TEST_LAUNCHER_SLEEP`` seconds per frame (so a shard
    can be killed mid-run). Imported by the submitit subprocesses as ``tests.reproduce.test_launcher:slow_standin``."""
    backends = resolve_backends(config, verbose=False)
    generate = backends.proposals.generate

    def slow(colorized, *args, **kwargs):
        time.sleep(float(os.environ.get(SLEEP_ENV, "0")))
        return generate(colorized, *args, **kwargs)

    backends.proposals.generate = slow
    return backends


@pytest.fixture(scope="module")
def scenes_root(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("scenes")
    for i in range(N_FRAMES):
        recipe = ("tabletop_stacked", "floor_clutter")[i % 2]
        save_scene(generate_scene(recipe, seed=i, size=(240, 180)), root, name=f"frame{i:02d}")
    return root


def test_time_limits_and_options():
    assert parse_time_limit("90") == 90 and parse_time_limit("1:30") == 90 and parse_time_limit("1:30:01") == 91
    assert parse_time_limit("1-00:00:00") == 1440 and parse_time_limit(45) == 45
    for bad in ("", "1h", "0", "1:2:3:4"):
        with pytest.raises(ValueError, match="time-limit"):
            parse_time_limit(bad)
    with pytest.raises(ValueError, match="gpus_per_task"):
        ClusterOptions(gpus_per_task=-1)
    with pytest.raises(ValueError, match="array_parallelism"):
        ClusterOptions(array_parallelism=0)


def test_shard_job_runs_pickles_and_checkpoints_itself(scenes_root, tmp_path):
    job = ShardJob(dataset="folder", root=str(scenes_root), method="zisvfm-", out=str(tmp_path / "s"),
                   config=PipelineConfig(backend="standin").to_dict(), limit=4, shard=(1, 2),
                   workers_dir=str(tmp_path / "workers"))
    again = pickle.loads(pickle.dumps(job))
    assert again == job
    result = job()
    assert result == {"shard": [1, 2], "n_recorded": 2, "n_expected": 2, "complete": True}
    worker = read_json(tmp_path / "workers" / "shard-1.json")
    assert worker["pid"] == os.getpid() and worker["job_id"] is None
    assert job.checkpoint().function is job  # requeued at the time limit with the same shard


def test_a_requeued_shard_after_a_code_change_is_refused_unless_allowed(scenes_root, tmp_path, monkeypatch):
    """A shard task that resumes after the code changed (a requeue after a `git pull`) stops with the
    runner's refusal; launched with allow_software_change it continues and records the change."""
    from zisvfm_lite.reproduce import runner
    from zisvfm_lite.reproduce.run_checks import RunMismatchError

    fields = dict(dataset="folder", root=str(scenes_root), method="zisvfm-", out=str(tmp_path / "s"),
                  config=PipelineConfig(backend="standin").to_dict(), shard=(0, 1))
    ShardJob(limit=1, **fields)()
    monkeypatch.setattr(runner, "code_digest", lambda: "f" * 16)
    with pytest.raises(RunMismatchError, match="made by other software"):
        ShardJob(limit=2, **fields)()
    with pytest.warns(UserWarning, match="continuing with other software"):
        assert ShardJob(limit=2, allow_software_change=True, **fields)()["n_recorded"] == 2
    assert read_json(tmp_path / "s" / "run.json")["sessions"][-1]["software_changes"]


def _wait_for_first_frame(folder: Path, jobs, timeout_s: float = 120.0) -> None:
    log = folder / "frames.jsonl"
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if log.exists() and log.read_bytes().count(b"\n") >= 1:
            return
        if all(j.done() for j in jobs):
            break
        time.sleep(0.05)
    raise AssertionError(f"no frame recorded in {folder}: " + "\n".join(str(j.stderr()) for j in jobs))


def _wait(jobs, timeout_s: float = 180.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not all(j.done() for j in jobs):
        assert time.monotonic() < deadline, "the local submitit jobs did not finish"
        time.sleep(0.1)


def test_local_array_with_a_killed_shard_resumes_and_merges(scenes_root, tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(REPO), os.environ.get("PYTHONPATH", "")]))
    monkeypatch.setenv(SLEEP_ENV, "0.6")
    out = tmp_path / "launch"
    config = PipelineConfig(backend="standin")
    kwargs = dict(config=config, backends_factory=FACTORY, cluster="local", plots=False, poll_s=0.2,
                  options=ClusterOptions(gpus_per_task=0, time_limit_min=10))
    first = launch_shards("folder", scenes_root, "zisvfm-", out, 2, **kwargs)
    assert first["submitted"] == [0, 1] and len(first["jobs"]) == 2 and not first["complete"]
    shard0, shard1 = shard_folder(out, 0, 2), shard_folder(out, 1, 2)
    _wait_for_first_frame(shard0, first["jobs"])
    worker = read_json(out / "workers" / "shard-0.json")
    assert worker["job_id"] == first["jobs"][0].job_id  # the task knows its submitit job
    os.kill(worker["pid"], signal.SIGKILL)  # the shard's process dies mid-run
    _wait(first["jobs"])
    assert first["jobs"][0].exception() is not None and first["jobs"][1].exception() is None

    killed, _ = FrameLog(shard0 / "frames.jsonl").load()
    assert 1 <= len(killed) < N_FRAMES // 2
    states = {s["shard"]: s["state"] for s in shard_statuses(out, read_json(out / "launch.json"))}
    assert states == {0: "stopped", 1: "complete"}
    capsys.readouterr()
    assert merge_main([str(out), "--no-progress", "--no-plots"]) == 2
    assert "shard 0/2: stopped" in capsys.readouterr().err

    monkeypatch.setenv(SLEEP_ENV, "0")
    shard1_log = (shard1 / "frames.jsonl").read_bytes()
    second = launch_shards("folder", scenes_root, "zisvfm-", out, 2, wait=True, **kwargs)
    assert second["submitted"] == [0] and second["complete"]  # only the stopped shard went again
    assert (shard1 / "frames.jsonl").read_bytes() == shard1_log
    records, torn = FrameLog(shard0 / "frames.jsonl").load()
    assert not torn and len(records) == N_FRAMES // 2
    assert [r["session"] for r in records[: len(killed)]] == [r["session"] for r in killed]  # kept, not redone
    launch = read_json(out / "launch.json")
    assert [s["shards"] for s in launch["submissions"]] == [[0, 1], [0]]

    reference = run_reproduction("folder", scenes_root, "zisvfm-", tmp_path / "one-process", config=config,
                                 backends_factory=slow_standin, progress=False, plots=False, verbose=False)
    merged = read_json(out / "summary.json")
    assert merged["n_recorded"] == N_FRAMES and merged["metrics"] == reference["metrics"]
    assert second["summary"]["metrics"] == reference["metrics"]
    # Nothing left to do: a third call submits nothing and merges again; `merge OUT` agrees.
    third = launch_shards("folder", scenes_root, "zisvfm-", out, 2, **kwargs)
    assert third["submitted"] == [] and third["complete"]
    assert merge_main([str(out), "--no-progress", "--no-plots"]) == 0


# ------------------------------------------------------------------------------------------------
# The SLURM path against fake sbatch / srun / sacct
# ------------------------------------------------------------------------------------------------

def _script(path: Path, text: str) -> None:
    path.write_text("#!/bin/bash\n" + text)
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


@pytest.fixture()
def fake_slurm(tmp_path, monkeypatch):
    """sbatch saves its script and answers with a fresh job id; sacct prints $FAKE/states."""
    fake = tmp_path / "fake-slurm"
    fake.mkdir()
    first_id = 10_000 + (os.getpid() * 97 + int(time.time() * 1000)) % 80_000  # unique across tests
    (fake / "next_id").write_text(str(first_id))
    (fake / "states").write_text("")
    _script(fake / "sbatch", f'id=$(cat "{fake}/next_id"); cp "$1" "{fake}/sbatch-$id.sh"; '
                             f'echo $((id + 1)) > "{fake}/next_id"; echo "Submitted batch job $id"\n')
    _script(fake / "srun", 'exec "$@"\n')
    _script(fake / "sacct", f'echo "JobID|State|NodeList"; cat "{fake}/states"\n')
    monkeypatch.setenv("PATH", os.pathsep.join([str(fake), os.environ["PATH"]]))
    return fake


def _slurm_args(root, out, *extra):
    return ["--dataset", "folder", "--root", str(root), "--method", "zisvfm-", "--backend", "standin",
            "--out", str(out), "--launcher", "slurm", "--no-progress", "--no-plots", *extra]


def test_slurm_array_options_and_resubmission(scenes_root, tmp_path, fake_slurm, capsys):
    out = tmp_path / "cluster"
    options = ["--shards", "3", "--partition", "gpu", "--gpus-per-task", "1", "--time-limit", "1:30:00",
               "--array-parallelism", "2", "--slurm-param", "account=lab", "--slurm-setup", "module load cuda"]
    assert reproduce_main(_slurm_args(scenes_root, out, *options)) == 0, capsys.readouterr().err
    scripts = sorted(fake_slurm.glob("sbatch-*.sh"))
    assert len(scripts) == 1
    text = scripts[0].read_text()
    for line in ("#SBATCH --partition=gpu", "#SBATCH --gpus-per-task=1", "#SBATCH --time=90",
                 "#SBATCH --array=0-2%2", "#SBATCH --account=lab", "#SBATCH --job-name=zisvfm-reproduce",
                 "module load cuda", "submitit.core._submit"):
        assert line in text, line
    job = scripts[0].stem.split("-")[1]
    launch = read_json(out / "launch.json")
    assert launch["submissions"][0]["job_ids"] == [f"{job}_0", f"{job}_1", f"{job}_2"]
    assert launch["n_shards"] == 3 and launch["identity"]["method"] == "zisvfm-"
    assert "merge" in capsys.readouterr().out

    # Task 0 waits in the queue, task 1 runs, task 2 failed: only shard 2 is submitted again
    # (one task, so submitit sends a plain job instead of an array).
    (fake_slurm / "states").write_text(f"{job}_0|PENDING|\n{job}_1|RUNNING|node1\n{job}_2|FAILED|node2\n")
    assert reproduce_main(_slurm_args(scenes_root, out)) == 0  # --shards comes from launch.json
    text = capsys.readouterr().out
    assert "shard 0/3: queued" in text and "shard 1/3: running" in text
    launch = read_json(out / "launch.json")
    assert launch["submissions"][1]["shards"] == [2] and len(sorted(fake_slurm.glob("sbatch-*.sh"))) == 2
    assert merge_main([str(out), "--no-progress"]) == 2
    assert "shard 0/3: queued" in capsys.readouterr().err


def test_slurm_launch_refusals(scenes_root, tmp_path, fake_slurm, capsys, monkeypatch):
    out = tmp_path / "cluster"
    assert reproduce_main(_slurm_args(scenes_root, out)) == 2
    assert "--shards" in capsys.readouterr().err
    assert reproduce_main(_slurm_args(scenes_root, out, "--shards", "2", "--shard", "1/2")) == 2
    assert "--shard" in capsys.readouterr().err
    assert reproduce_main(_slurm_args(scenes_root, out, "--shards", "2")) == 0
    capsys.readouterr()
    assert reproduce_main(_slurm_args(scenes_root, out, "--shards", "2", "--tau", "0.3")) == 2
    assert "config.tau: 0.47 (stored) vs 0.3 (now)" in capsys.readouterr().err
    assert reproduce_main(_slurm_args(scenes_root, out, "--shards", "4")) == 2
    assert "n_shards: 2 (stored) vs 4 (now)" in capsys.readouterr().err
    assert reproduce_main(_slurm_args(scenes_root, out, "--limit", "3")) == 2  # fewer frames than launched: no
    assert "limit: None (stored) vs 3 (now)" in capsys.readouterr().err
    limited = tmp_path / "limited"
    assert reproduce_main(_slurm_args(scenes_root, limited, "--shards", "2", "--limit", "3")) == 0
    assert reproduce_main(_slurm_args(scenes_root, limited, "--limit", "5")) == 0  # more frames: extends the run
    assert read_json(limited / "launch.json")["limit"] == 5
    capsys.readouterr()
    local = [a for a in _slurm_args(scenes_root, out) if a not in ("--launcher", "slurm")]
    assert reproduce_main(local) == 2  # a launch folder is not continued in-process
    assert "holds a cluster launch" in capsys.readouterr().err
    monkeypatch.setenv("PATH", str(Path(sys.executable).parent))  # no sbatch / srun
    assert reproduce_main(_slurm_args(scenes_root, tmp_path / "elsewhere", "--shards", "2")) == 2
    assert "not on PATH" in capsys.readouterr().err
    assert json.loads((out / "launch.json").read_text())["n_shards"] == 2
