"""Cluster runs: the shards of a reproduction as one SLURM job array, through ``submitit``.

``python -m zisvfm_lite reproduce ... --launcher slurm --shards N --out OUT`` submits N
array tasks; task i runs :func:`~zisvfm_lite.reproduce.runner.run_reproduction` with shard
i/N into ``OUT/shard-i-of-N/`` (the runner's resumable, crash-safe folder). submitit (the
launcher of the DINOv2 and SAM research code) writes the sbatch script, pickles the call and
collects each task's result and logs in ``OUT/submitit/``. Layout::

    OUT/launch.json         what was launched (the run's identity, N, every submission's job ids)
    OUT/shard-0-of-N/ ...   one run folder per shard (run.json, frames.jsonl, pred/, ...)
    OUT/submitit/           sbatch scripts, pickles, stdout/stderr of every task
    OUT/workers/            the process id and host of each shard's latest attempt
    OUT/summary.json ...    the merged result, once every shard is complete

The command waits for the array (``--wait``) and merges, or returns at once; ``merge OUT``
merges later. Running the same command again submits only the shards that are neither
complete nor queued or running: a failed or killed shard is resubmitted, and the frames it
had recorded are kept (the runner skips them). A task that reaches its time limit is
requeued by submitit (:meth:`ShardJob.checkpoint`) and resumes the same way.
"""
from __future__ import annotations

import dataclasses
import importlib
import math
import os
import re
import shutil
import socket
import time
from pathlib import Path

from ..validation import check_choice, check_int, import_extra
from ..config import PipelineConfig
from ..scenes.datasets import open_dataset
from .summary import merge_runs
from .runner import method_config, run_identity, run_reproduction
from .records import FRAMES_FILE, FrameLog, RUN_FILE, atomic_write_json, read_json, run_lock
from .run_checks import RunMismatchError, frame_indices, identity_differences
from .sweep import parse_taus

LAUNCH_FILE = "launch.json"
SUBMITIT_DIR = "submitit"
WORKERS_DIR = "workers"
LAUNCH_FORMAT = 1
CLUSTERS = ("slurm", "local")
#: SLURM job states in which a task will still run (or is running): its shard is not resubmitted.
ACTIVE_STATES = ("PENDING", "RUNNING", "REQUEUED", "CONFIGURING", "COMPLETING", "RESIZING", "SUSPENDED",
                 "REQUEUE_HOLD", "REQUEUE_FED", "PREEMPTED")


@dataclasses.dataclass
class ClusterOptions:
    """What each array task asks SLURM for (``gpus_per_task`` also sets the local executor's GPUs).

    time_limit_min: the task's wall-clock limit; at the limit submitit requeues the task and
    it resumes (at most 3 times). array_parallelism: at most this many tasks run at once
    (``--array=0-N%P``). slurm_params: any other ``submitit.SlurmExecutor`` parameter
    (account, qos, constraint, ...); setup: shell lines run before each task (module load,
    conda activate).
    """

    partition: str | None = None
    gpus_per_task: int = 1
    cpus_per_task: int | None = None
    mem_gb: float | None = None
    time_limit_min: int = 120
    array_parallelism: int | None = None
    job_name: str = "zisvfm-reproduce"
    slurm_params: dict = dataclasses.field(default_factory=dict)
    setup: list = dataclasses.field(default_factory=list)

    def __post_init__(self):
        for name in ("gpus_per_task", "time_limit_min", "cpus_per_task", "array_parallelism"):
            if getattr(self, name) is not None:
                check_int(getattr(self, name), name, minimum=0 if name == "gpus_per_task" else 1)


def parse_time_limit(text) -> int:
    """``90`` (minutes), ``H:MM``, ``H:MM:SS`` or ``D-HH:MM:SS`` (SLURM's forms) -> whole minutes.

    Parameters
    ----------
    text : str or int

    Returns
    -------
    int
        Minutes, rounded up, at least 1.
    """
    match = re.fullmatch(r"(?:(\d+)-)?(\d+)(?::(\d{1,2}))?(?::(\d{1,2}))?", str(text).strip())
    if not match:
        raise ValueError(f"--time-limit: expected minutes or [D-]H:MM[:SS], got {text!r}")
    days, first, second, third = (int(g or 0) for g in match.groups())
    plain = match[1] is None and match[3] is None  # "90": minutes; otherwise hours first
    minutes = 1440 * days + (first if plain else 60 * first + second + third / 60)
    if minutes <= 0:
        raise ValueError(f"--time-limit: expected a positive duration, got {text!r}")
    return math.ceil(minutes)


def shard_folder(out, i: int, n: int) -> Path:
    """``OUT/shard-i-of-N`` (i zero-padded to N's width, so the folders sort).

    Parameters
    ----------
    out : str or pathlib.Path
        The launch folder.
    i, n : int
        Shard i (in [0, n)) of n.

    Returns
    -------
    pathlib.Path
    """
    return Path(out) / f"shard-{int(i):0{len(str(n))}d}-of-{int(n)}"


def is_launch_folder(path) -> bool:
    """True when ``path`` holds a cluster launch (``launch.json``).

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    bool
    """
    return (Path(path) / LAUNCH_FILE).is_file()


def load_factory(spec: str | None):
    """``MODULE:FUNCTION`` -> the function (None stays None).

    Parameters
    ----------
    spec : str or None
        ``MODULE:FUNCTION`` (else ValueError); the function receives the PipelineConfig, returns Backends.

    Returns
    -------
    callable or None
    """
    if not spec:
        return None
    module, _, name = str(spec).partition(":")
    if not module or not name:
        raise ValueError(f"backends_factory: expected MODULE:FUNCTION, got {spec!r}")
    return getattr(importlib.import_module(module), name)


# ----------------------------------------------------------------------------------------------
# One array task
# ----------------------------------------------------------------------------------------------

@dataclasses.dataclass
class ShardJob:
    """The callable one array task runs: one shard of the run, resumable. Pickled by submitit."""

    dataset: str
    root: str | None
    method: str
    out: str
    config: dict
    limit: int | None
    shard: tuple
    backends_factory: str | None = None
    workers_dir: str | None = None
    on_error: str = "stop"
    allow_software_change: bool = False

    def __call__(self) -> dict:
        self._record_worker()
        summary = run_reproduction(self.dataset, self.root, self.method, self.out,
                                   config=PipelineConfig.from_dict(self.config), limit=self.limit,
                                   shard=tuple(self.shard), backends_factory=load_factory(self.backends_factory),
                                   progress=False, plots=False, verbose=True, on_error=self.on_error,
                                   allow_software_change=self.allow_software_change)
        return {"shard": list(self.shard), "n_recorded": summary["n_recorded"], "n_expected": summary["n_expected"],
                "complete": bool(summary["complete"])}

    def checkpoint(self, *args, **kwargs):
        """Called by submitit at the time limit or on preemption: requeue the shard, which resumes.

        Parameters
        ----------
        *args, **kwargs
            Unused.

        Returns
        -------
        submitit.helpers.DelayedSubmission
            This same job again; the runner resumes after the frames already recorded.
        """
        from submitit.helpers import DelayedSubmission

        return DelayedSubmission(self)

    def _record_worker(self) -> None:
        if not self.workers_dir:
            return
        try:
            import submitit

            job_id = submitit.JobEnvironment().job_id
        except Exception:  # not inside a submitit task (a direct call): no job id to record
            job_id = None
        i, n = self.shard
        info = {"pid": os.getpid(), "host": socket.gethostname(), "job_id": job_id, "shard": [i, n],
                "started": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
        atomic_write_json(Path(self.workers_dir) / f"shard-{i}.json", info)


# ----------------------------------------------------------------------------------------------
# The executor
# ----------------------------------------------------------------------------------------------

def make_executor(folder, cluster: str = "slurm", options: ClusterOptions | None = None):
    """A ``submitit.AutoExecutor`` for ``cluster`` ("slurm", or "local": real subprocesses here).

    Parameters
    ----------
    folder : str or Path
        Where submitit keeps scripts, pickles and logs (on a shared file system for SLURM).
    cluster : {"slurm", "local"}
    options : ClusterOptions, optional

    Returns
    -------
    submitit.AutoExecutor
    """
    check_choice(cluster, "cluster", CLUSTERS)
    submitit = import_extra("submitit", "cluster")
    options = options or ClusterOptions()
    if cluster == "slurm" and (shutil.which("sbatch") is None or shutil.which("srun") is None):
        raise RuntimeError("--launcher slurm: SLURM's sbatch / srun are not on PATH; run this on the cluster's login "
                           "node (or use --launcher local, the default, to run here)")
    executor = submitit.AutoExecutor(folder=str(folder), cluster=cluster)
    params = {"timeout_min": int(options.time_limit_min), "name": options.job_name, "nodes": 1,
              "tasks_per_node": 1, "cpus_per_task": options.cpus_per_task, "mem_gb": options.mem_gb}
    if cluster == "slurm":
        params.update(slurm_partition=options.partition, slurm_gpus_per_task=int(options.gpus_per_task) or None,
                      slurm_array_parallelism=options.array_parallelism, slurm_setup=list(options.setup) or None)
        params.update({f"slurm_{k}": v for k, v in options.slurm_params.items()})
    else:
        params.update(gpus_per_node=int(options.gpus_per_task))
    executor.update_parameters(**{k: v for k, v in params.items() if v is not None})
    return executor


# ----------------------------------------------------------------------------------------------
# What each shard has
# ----------------------------------------------------------------------------------------------

def _locked(folder: Path) -> bool:
    """True while a process holds the runner's lock on ``folder`` (a shard running right now)."""
    try:
        with run_lock(folder):
            return False
    except RuntimeError:
        return True


def _job_state(submission: dict | None, position: int, folder: Path) -> str | None:
    """The SLURM state of the latest task submitted for a shard (None when not known)."""
    if not submission or submission.get("cluster") != "slurm":
        return None
    try:
        import submitit

        job = submitit.SlurmJob(folder=str(folder), job_id=str(submission["job_ids"][position]))
        return str(job.state).split()[0].upper()
    except Exception:  # sacct unreachable: the lock check below still prevents a double writer
        return None


def shard_statuses(out, info: dict) -> list[dict]:
    """Per shard: ``state`` (complete / running / queued / stopped / not started) and frame counts.

    Parameters
    ----------
    out : str or Path
        The launch folder.
    info : dict
        Its ``launch.json``.

    Returns
    -------
    list of dict
        ``shard``, ``folder``, ``state``, ``n_recorded``, ``n_expected``, ``job_state``.
    """
    out, n = Path(out), int(info["n_shards"])
    latest = {int(shard): (submission, position) for submission in info.get("submissions", [])
              for position, shard in enumerate(submission["shards"])}  # a shard's latest submission wins
    statuses = []
    for i in range(n):
        folder = shard_folder(out, i, n)
        expected = set(frame_indices(int(info["dataset_size"]), info.get("limit"), (i, n)))
        has_run = (folder / RUN_FILE).is_file()
        recorded = {r["index"] for r in FrameLog(folder / FRAMES_FILE).load()[0]} & expected if has_run else set()
        job_state = _job_state(*latest.get(i, (None, 0)), out / SUBMITIT_DIR)
        if recorded == expected and has_run:
            state = "complete"
        elif folder.is_dir() and _locked(folder):
            state = "running"
        elif job_state in ACTIVE_STATES:
            state = "queued" if job_state == "PENDING" else "running"
        else:
            state = "stopped" if folder.is_dir() else "not started"
        statuses.append({"shard": i, "folder": str(folder), "state": state, "n_recorded": len(recorded),
                         "n_expected": len(expected), "job_state": job_state})
    return statuses


def expand_launch_folders(runs, out=None) -> tuple[list, object]:
    """For ``merge``: a launch folder stands for its shard folders, and is the default ``--out``.

    Raises ValueError naming the shards that are not complete yet (and how to finish them).

    Parameters
    ----------
    runs : sequence of str or pathlib.Path
        The folders given to ``merge``.
    out : str or pathlib.Path, optional
        The ``--out`` given to ``merge``.

    Returns
    -------
    runs : list of pathlib.Path
        The shard folders (``runs`` unchanged unless it is one launch folder).
    out : str, pathlib.Path or None
        Where the merge is written: ``out``, or the launch folder when ``out`` is None.
    """
    runs = [Path(r) for r in runs]
    if len(runs) != 1 or not is_launch_folder(runs[0]):
        return runs, out
    info = read_json(runs[0] / LAUNCH_FILE)
    statuses = shard_statuses(runs[0], info)
    unfinished = [s for s in statuses if s["state"] != "complete"]
    if unfinished:
        raise ValueError(f"{runs[0]}: not every shard is complete:\n" + _status_lines(unfinished, info["n_shards"])
                         + "\nwait for the running ones; rerun the same `reproduce --launcher slurm` command to "
                         "resubmit the stopped ones")
    return [Path(s["folder"]) for s in statuses], (runs[0] if out is None else out)


# ----------------------------------------------------------------------------------------------
# Launching
# ----------------------------------------------------------------------------------------------

def _launch_info(out: Path, identity: dict, n_shards: int, size: int, limit, backends_factory, config) -> dict:
    """The stored ``launch.json`` (checked against this command) or a new one."""
    current = {"format": LAUNCH_FORMAT, "identity": identity, "n_shards": int(n_shards), "dataset_size": int(size),
               "limit": limit, "backends_factory": backends_factory, "config": config.to_dict(), "submissions": [],
               "created": time.strftime("%Y-%m-%dT%H:%M:%S%z")}
    path = out / LAUNCH_FILE
    if not path.is_file():
        if (out / RUN_FILE).is_file():
            raise RunMismatchError(f"{out}: holds a run made without --launcher slurm (run.json); use another --out")
        return current
    stored = read_json(path)
    diffs = identity_differences(stored["identity"], identity)
    for key in ("n_shards", "dataset_size", "limit", "backends_factory"):
        extends = key == "limit" and (limit is None or (stored[key] is not None and limit >= stored[key]))
        if stored.get(key) != current[key] and not extends:
            diffs.append(f"{key}: {stored.get(key)!r} (stored) vs {current[key]!r} (now)")
    if diffs:
        raise RunMismatchError(f"{out}: this folder holds a different cluster launch; refusing to mix results. "
                               "Differences:\n  " + "\n  ".join(diffs) + "\nUse another --out, or repeat the stored "
                               "settings.")
    stored["limit"] = limit  # a larger --limit (or none) extends the run, as the runner allows
    return stored


def _status_lines(statuses, n: int) -> str:
    return "\n".join(f"  shard {s['shard']}/{n}: {s['state']} ({s['n_recorded']} of {s['n_expected']} frames"
                     + (f", SLURM: {s['job_state']})" if s["job_state"] else ")") for s in statuses)


def _wait_for(jobs, shards, n: int, poll_s: float) -> None:
    """Block until every job is done; print each one's outcome as it ends."""
    from submitit.helpers import as_completed

    for job in as_completed(jobs, poll_frequency=poll_s):
        problem = job.exception()
        first = str(problem).strip().splitlines()[0] if str(problem).strip() else type(problem).__name__
        print(f"  shard {shards[jobs.index(job)]}/{n}: job {job.job_id} "
              + ("finished" if problem is None else f"FAILED: {first}\n    log: {job.paths.stderr}"))


def launch_shards(dataset, root, method: str, out, n_shards: int, config: PipelineConfig | None = None,
                  limit: int | None = None, backends_factory: str | None = None, cluster: str = "slurm",
                  options: ClusterOptions | None = None, wait: bool = False, plots: bool = True, tau_sweep=None,
                  poll_s: float = 2.0, executor=None, on_error: str = "stop",
                  allow_software_change: bool = False) -> dict:
    """Submit the shards of a run that still need work as one job array; wait and merge, or return.

    Parameters
    ----------
    dataset, root, method, config, limit, on_error, allow_software_change
        As for :func:`~zisvfm_lite.reproduce.runner.run_reproduction`, for every shard.
    out : str or Path
        The launch folder (see the module docstring).
    n_shards : int
        N: the array has one task per shard i/N.
    backends_factory : str, optional
        ``MODULE:FUNCTION`` importable by the tasks (a string: it is imported there).
    cluster : {"slurm", "local"}
        submitit's SLURM executor, or its local executor (real subprocesses on this machine).
    options : ClusterOptions, optional
    wait, poll_s, plots, tau_sweep
        Wait for the array (checking every ``poll_s`` seconds), then merge with ``plots`` and
        ``tau_sweep`` when every shard is complete.
    executor : submitit executor, optional
        Use this one instead of :func:`make_executor`'s.

    Returns
    -------
    dict
        ``statuses`` (per shard, after waiting), ``submitted`` (shard numbers), ``jobs`` (the
        submitit jobs), ``job_ids``, ``complete`` and ``summary`` (the merge's, or None).
    """
    n = check_int(n_shards, "n_shards", minimum=1)
    config = PipelineConfig() if config is None else config
    tau_sweep = None if tau_sweep is None else parse_taus(tau_sweep)  # a bad sweep fails now, not after the array
    size = len(open_dataset(dataset, root))  # fail here, not in N tasks, when the dataset is not there
    root_text = None if root is None else str(Path(root).expanduser().resolve())
    identity = run_identity(method, method_config(method, config), dataset, root_text)
    out = Path(out)
    with run_lock(out):
        info = _launch_info(out, identity, n, size, limit, backends_factory, config)
        statuses = shard_statuses(out, info)  # launch.json is written once a submission succeeds (_submit)
        todo = [s["shard"] for s in statuses if s["state"] in ("stopped", "not started")]
        print(f"{out}: {n} shard(s) of {method} on {dataset}; {n - len(todo)} complete or queued/running, "
              f"{len(todo)} to submit")
        print(_status_lines([s for s in statuses if s["shard"] not in todo], n))
        call = dict(dataset=dataset, root=root_text, method=method, config=config.to_dict(), limit=limit,
                    backends_factory=backends_factory, workers_dir=str(out / WORKERS_DIR), on_error=on_error,
                    allow_software_change=allow_software_change)
        calls = [ShardJob(out=str(shard_folder(out, i, n)), shard=(i, n), **call) for i in todo]
        jobs = _submit(out, info, calls, executor or make_executor(out / SUBMITIT_DIR, cluster, options), cluster,
                       options) if calls else []
    if wait and jobs:
        _wait_for(jobs, todo, n, poll_s)
        statuses = shard_statuses(out, info)
    summary = _merge_if_complete(out, statuses, n, plots, tau_sweep, waited=wait or not jobs)
    return {"statuses": statuses, "submitted": todo, "jobs": jobs, "job_ids": [str(j.job_id) for j in jobs],
            "complete": summary is not None, "summary": summary}


def _submit(out: Path, info: dict, calls, executor, cluster: str, options) -> list:
    """Submit the shard calls as one array and record the job ids in launch.json."""
    jobs = executor.submit_array(calls)
    info["submissions"].append({"time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "cluster": cluster,
                                "shards": [int(c.shard[0]) for c in calls], "job_ids": [str(j.job_id) for j in jobs],
                                "options": dataclasses.asdict(options or ClusterOptions())})
    atomic_write_json(out / LAUNCH_FILE, info)
    print(f"submitted shard(s) {[int(c.shard[0]) for c in calls]} as job(s) {', '.join(str(j.job_id) for j in jobs)} "
          f"(logs in {out / SUBMITIT_DIR})")
    return jobs


def _merge_if_complete(out: Path, statuses, n: int, plots: bool, tau_sweep, waited: bool):
    """Merge into ``out`` when every shard is complete (returns the summary), else say what is left (None)."""
    if all(s["state"] == "complete" for s in statuses):
        summary = merge_runs([s["folder"] for s in statuses], out=out, plots=plots, taus=tau_sweep,
                             progress=False)
        print(f"merged {n} shard(s): {summary['n_recorded']} frames in {out} (summary.json, summary.csv/.md/.tex)")
        return summary
    if waited:
        print("not complete yet:")
        print(_status_lines([s for s in statuses if s["state"] != "complete"], n))
        print("rerun the same command to resubmit stopped shards (recorded frames are kept)")
    else:
        print(f"when they are done: python -m zisvfm_lite merge {out}  (or rerun this command with --wait)")
    return None
