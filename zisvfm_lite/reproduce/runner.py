"""The reproduction runner: a method over a whole dataset, one crash-safe record per frame.

``run_reproduction`` evaluates one of the paper's methods (Sec. IV-C):

* ``zisvfm``    the full method (stages 1-3, point prompts of ``config.prompt_type``);
* ``zisvfm-``   without point prompts (stage 3 off): Table I/II "ZISVFM-", Table IV, Fig. 9;
* ``sam-rgb``   the baseline: the stage-1 proposal generator (SAM's automatic mask generator)
                on the RGB image;
* ``sam-depth`` the same on the colorized depth image.

The baselines' masks become a label map with the Sec. IV-C-1 comparison rules (masks under
500 pixels or over 80 % of the image are background, :data:`BASELINE_MIN_AREA`); so do
ZISVFM's segments ("both methods") unless ``PipelineConfig.comparison_area_rule`` is False.

Everything a frame produces is stored as it is produced (:mod:`.records`); re-running the
same command resumes, and a run whose identity (method + pipeline configuration + dataset +
root, and the folder the reader opened with a digest of its frame list) differs from the one
in the folder is refused, and so is adding frames with other package
versions or another version of the code (run.json's ``versions`` and ``code_digest``; pass
``allow_software_change`` to continue anyway, which run.json records). :func:`.merge.merge_runs` combines the
shards of a run and checks that every frame is there exactly once.

A run is a few named steps with their state passed explicitly: :class:`RunRequest` (the
checked arguments), :func:`plan_run` (:class:`RunPlan`: the dataset, the shard's frames, the
identity), then, holding the folder's lock, :func:`open_session` (:class:`RunSession`: the
models, run.json, the log), :func:`pending_frames`, :func:`run_frames` and :func:`finish_run`.
The methods and one frame of each are :mod:`.methods`; reading shards back is :mod:`.shards`,
merging them :mod:`.merge`, the summary :mod:`.summary`, the tau sweep :mod:`.sweep`.
"""
from __future__ import annotations

import hashlib
import time
import uuid
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from ..config import PipelineConfig
from ..evaluation import METRIC_KEYS, evaluate_frame
from ..pipeline import ZISVFM
from ..scenes.datasets import open_dataset
from .methods import STAGE2_METHODS, method_config, predict_frame
from .records import (FRAMES_FILE, FrameLog, PRED_DIR, PROPOSALS_DIR, RUN_FILE, RunWriteError, atomic_write_json, dumps,
                      proposals_to_label_map, run_lock, safe_name, write_errors, write_label_png)
from .run_checks import (RunMismatchError, check_records, check_same_software, check_stored, code_digest,
                         drop_records_without_files, failed_record, load_log, package_versions)
from .shards import frame_indices
from .summary import summarize_records, write_outputs
from .sweep import parse_taus, save_tau_sweep, tau_sweep

RUN_FORMAT = 1
#: What a frame that raises does: stop the run, or be recorded as failed (with the reason).
ON_ERROR = ("stop", "skip")


# ----------------------------------------------------------------------------------------------
# What a run is
# ----------------------------------------------------------------------------------------------

def parse_shard(shard) -> tuple[int, int]:
    """Read a shard given as ``(i, n)`` or ``"i/n"`` (shards are numbered from 0).

    Parameters
    ----------
    shard : tuple or str or None
        ``(i, n)``, ``"i/n"``, or None for the whole dataset.

    Returns
    -------
    (int, int)
        (i, n) with 0 <= i < n.
    """
    if shard is None:
        return 0, 1
    if isinstance(shard, str):
        parts = shard.split("/")
        try:
            i, n = (int(p) for p in parts)
        except ValueError:
            raise ValueError(f"shard: expected 'I/N' with whole numbers (e.g. 0/4), got {shard!r}") from None
    else:
        try:
            i, n = shard
        except (TypeError, ValueError):
            raise ValueError(f"shard: expected (i, n) or 'i/n', got {shard!r}") from None
    if isinstance(i, bool) or isinstance(n, bool) or int(i) != i or int(n) != n:
        raise ValueError(f"shard: expected whole numbers, got {shard!r}")
    if not (int(n) >= 1 and 0 <= int(i) < int(n)):
        raise ValueError(f"shard: expected 0 <= i < n (shards count from 0), got {int(i)}/{int(n)}")
    return int(i), int(n)


def _root_string(reader, root) -> str | None:
    """The resolved root; None stays None for a named dataset that needs none (bundled), so
    such a run does not depend on where the checkout lives. An injected reader lends its own."""
    root = getattr(reader, "root", None) if root is None and reader is not None else root
    return None if root is None else str(Path(root).expanduser().resolve())


def run_identity(method: str, config: PipelineConfig, dataset: str, root, reader=None) -> dict:
    """What must agree between a run folder and a command that continues it.

    Parameters
    ----------
    method : str
        The method.
    config : PipelineConfig
        Its configuration (``device`` and ``amg_impl`` are left out: they do not change results).
    dataset : str
        The dataset's name.
    root : str or None
        The resolved dataset root.
    reader : DatasetReader, optional
        The opened dataset: its folder (``data_root``, also for the bundled scenes, whose
        ``root`` is None) and a digest of its frame list (``frames_digest``) pin the run to
        these files.

    Returns
    -------
    dict
        ``method``, ``config``, ``config_hash``, ``dataset``, ``root``, ``identity_hash`` (and,
        with ``reader``, ``data_root`` and ``frames_digest``).
    """
    settings = config.to_dict()
    for name in ("device", "amg_impl"):  # neither changes results (PipelineConfig.hash agrees)
        settings.pop(name, None)
    identity = {"method": method, "config": settings, "config_hash": config.hash(), "dataset": str(dataset),
                "root": root}
    if reader is not None:
        ids = reader.frame_ids() if hasattr(reader, "frame_ids") else [
            str(reader.frame_id(i)) if hasattr(reader, "frame_id") else str(i) for i in range(len(reader))]
        identity["frames_digest"] = hashlib.sha256("\n".join(map(str, ids)).encode()).hexdigest()[:16]
        if getattr(reader, "root", None) is not None:
            identity["data_root"] = str(Path(reader.root).expanduser().resolve())
    identity["identity_hash"] = identity_hash(identity)
    return identity


def identity_hash(identity: dict) -> str:
    """sha256 of method + pipeline configuration hash + dataset + root.

    Parameters
    ----------
    identity : dict
        As :func:`run_identity` builds it.

    Returns
    -------
    str
        16 hex digits.
    """
    core = {k: identity[k] for k in ("method", "config_hash", "dataset", "root")}
    return hashlib.sha256(dumps(core).encode()).hexdigest()[:16]


def _frame_record(index, frame_id, scene, labels, extras, names, identity, session, is_standin) -> dict:
    record = {"frame_id": frame_id, "index": int(index), "name": getattr(scene, "name", str(frame_id)),
              "method": identity["method"], "identity_hash": identity["identity_hash"],
              "config_hash": identity["config_hash"], "is_standin": bool(is_standin), "session": session,
              "prediction": names["prediction"], "counts": extras.get("counts", {}),
              "timings": extras["timings"], "time": time.time()}
    if "scores" in extras:
        record.update(proposals=names["proposals"], scores=extras["scores"], keep=extras["keep"])
    if scene.labels is None:
        record["metrics"] = None
    else:
        t = time.perf_counter()
        result = evaluate_frame(labels, scene.labels)
        record["timings"]["evaluate"] = time.perf_counter() - t
        record["metrics"] = {k: float(result[k]) for k in METRIC_KEYS}
        record["n_pred"], record["n_gt"] = int(result["n_pred"]), int(result["n_gt"])
    return record


# ----------------------------------------------------------------------------------------------
# The run: a request, a plan, a session, the frames, the outputs
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class RunRequest:
    """Everything a caller asks of one run (checked): see :func:`run_reproduction`."""

    dataset: str
    root: object
    method: str
    out: Path
    config: PipelineConfig
    limit: int | None = None
    shard: tuple[int, int] = (0, 1)
    reader: object = None
    progress: bool = True
    plots: bool = True
    verbose: bool = True
    taus: object = None
    on_error: str = "stop"
    allow_software_change: bool = False

    @classmethod
    def checked(cls, dataset, root, method: str, out, config=None, limit=None, shard=(0, 1), reader=None,
                progress: bool = True, plots: bool = True, verbose: bool | None = None, taus=None,
                on_error: str = "stop", allow_software_change: bool = False) -> "RunRequest":
        """A request with the method's configuration, the parsed shard and every argument checked.

        Parameters
        ----------
        dataset, root, method, out, config, limit, shard, reader, progress, plots, verbose, taus, on_error,
        allow_software_change
            As for :func:`run_reproduction` (``verbose`` None: as ``progress``).

        Returns
        -------
        RunRequest
            The checked request.
        """
        config = method_config(method, config)
        if on_error not in ON_ERROR:
            raise ValueError(f"on_error: expected one of {ON_ERROR}, got {on_error!r}")
        if taus is not None and method != "zisvfm-":
            raise ValueError(f"taus: the Fig. 9 sweep recomputes stage 2 only, which is the final output of "
                             f"'zisvfm-' alone, not of {method!r}")
        taus = None if taus is None else parse_taus(taus)  # a bad sweep fails now, not after the last frame
        if not isinstance(allow_software_change, bool):
            raise TypeError(f"allow_software_change: expected True or False, got {allow_software_change!r}")
        return cls(dataset, root, method, Path(out), config, limit, parse_shard(shard), reader, progress, plots,
                   progress if verbose is None else verbose, taus, on_error, allow_software_change)


@dataclass(frozen=True)
class RunPlan:
    """What the request covers: the opened dataset, the shard's frames and the run's identity."""

    reader: object
    size: int
    indices: list
    frame_ids: dict
    identity: dict


@dataclass
class RunSession:
    """One command's hold on a run folder: its models, run.json, the log and the records so far."""

    model: ZISVFM
    info: dict
    log: FrameLog
    records: list

    @property
    def session(self) -> str:
        """The id of this command's entry in run.json's ``sessions``."""
        return self.info["sessions"][-1]["session"]


def _open_reader(dataset, root, reader):
    if reader is not None:
        return reader
    return open_dataset(dataset, root)


def plan_run(request: RunRequest) -> RunPlan:
    """Open the dataset and list the frames of the request's shard (their ids must be unique).

    Parameters
    ----------
    request : RunRequest
        The checked request.

    Returns
    -------
    RunPlan
        The reader, dataset size, frame indices, ``{index: frame id}`` and the run identity.
    """
    reader = _open_reader(request.dataset, request.root, request.reader)
    size = len(reader)
    indices = frame_indices(size, request.limit, request.shard)
    identity = run_identity(request.method, request.config, request.dataset,
                            _root_string(request.reader, request.root), reader)
    frame_ids = {i: str(reader.frame_id(i)) if hasattr(reader, "frame_id") else str(i) for i in indices}
    repeated = [f for f, c in Counter(frame_ids.values()).items() if c > 1]
    if repeated:
        raise ValueError(f"dataset: frame ids must be unique, {repeated[:5]} occur more than once")
    return RunPlan(reader, size, indices, frame_ids, identity)


def _run_info(identity, shard, size, limit, model, stored, recreated: bool, software, software_changes=()) -> dict:
    """What run.json holds for this session (the earlier sessions' entries kept; the top-level
    ``versions`` and ``code_digest`` are the latest session's, each session keeps its own).
    ``software`` is this command's (package versions, code digest)."""
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    versions, digest = software
    session = {"session": uuid.uuid4().hex[:12], "started": now, "limit": limit, "versions": versions,
               "code_digest": digest}
    if software_changes:
        session["software_changes"] = list(software_changes)
    info = {"format": RUN_FORMAT, "identity": identity, "shard": list(shard), "dataset_size": size,
            "limit": limit, "backend": model.backends.label(), "is_standin": bool(model.is_standin),
            "created": stored["created"] if stored else now, "versions": versions, "code_digest": digest,
            "sessions": (stored.get("sessions", []) if stored else []) + [session]}
    if recreated:
        info["recreated"] = now
    return info


def _check_models_match(out: Path, stored, records, model: ZISVFM) -> None:
    """Refuse to add frames made with other models to a folder's stored ones."""
    backend_text = model.backends.label()
    if stored is not None and stored.get("backend") not in (None, backend_text):
        raise RunMismatchError(f"{out}: the stored frames were made with\n{stored['backend']}\nbut this command "
                               f"uses\n{backend_text}\nrefusing to mix models in one run")
    if stored is None and any(r.get("is_standin") != model.is_standin for r in records):
        raise RunMismatchError(f"{out}: {RUN_FILE} is missing and the recorded frames were made with "
                               f"{'other' if model.is_standin else 'stand-in'} models; use another --out")


def open_session(request: RunRequest, plan: RunPlan, backends=None, backends_factory=None) -> RunSession:
    """Check the folder's stored run against the plan, build the models and write run.json.

    Call it holding the folder's lock (:func:`~.records.run_lock`).

    Parameters
    ----------
    request : RunRequest
        The checked request.
    plan : RunPlan
        Its plan.
    backends, backends_factory : Backends or callable or None
        Injected model roles, or ``f(config) -> Backends``; default: those ``config.backend`` names.

    Returns
    -------
    RunSession
        The models, run.json's content, the frame log and the records whose files still exist.
    """
    out = request.out
    log = FrameLog(out / FRAMES_FILE)
    records = load_log(log, request.verbose)
    stored = check_stored(out, records, plan.identity, request.shard, plan.size, request.limit, plan.indices)
    check_records(records, plan.identity, plan.frame_ids, log.path, out)
    software = (package_versions(), code_digest())
    changes = check_same_software(stored if records else None, *software, out, request.allow_software_change)
    if changes:
        warnings.warn(f"{out}: continuing with other software (allow_software_change); recorded in {RUN_FILE}:"
                      "\n  " + "\n  ".join(changes), UserWarning, stacklevel=3)
    if backends is None and backends_factory is not None:
        backends = backends_factory(request.config)
    model = ZISVFM(request.config, backends=backends, verbose=request.verbose)
    _check_models_match(out, stored, records, model)
    info = _run_info(plan.identity, request.shard, plan.size, request.limit, model, stored,
                     recreated=stored is None and bool(records), software=software, software_changes=changes)
    atomic_write_json(out / RUN_FILE, info)
    return RunSession(model, info, log, drop_records_without_files(records, log, out))


def pending_frames(request: RunRequest, plan: RunPlan, session: RunSession) -> list[int]:
    """The plan's frames not recorded yet (a rerun resumes); makes the output folders.

    Parameters
    ----------
    request, plan, session
        The run's request, plan and open session.

    Returns
    -------
    list of int
        The indices still to do, in order.
    """
    done = {r["frame_id"] for r in session.records}
    todo = [i for i in plan.indices if plan.frame_ids[i] not in done]
    if request.verbose and len(todo) < len(plan.indices):
        print(f"resuming {request.out}: {len(plan.indices) - len(todo)} of {len(plan.indices)} frames already "
              "recorded")
    with write_errors(request.out):
        (request.out / PRED_DIR).mkdir(exist_ok=True)
        if request.method in STAGE2_METHODS:
            (request.out / PROPOSALS_DIR).mkdir(exist_ok=True)
    return todo


def _process_frame(request: RunRequest, plan: RunPlan, session: RunSession, index: int) -> dict:
    """Load, predict, store the PNGs of one frame; returns its record (not yet appended)."""
    model, out, frame_id = session.model, request.out, plan.frame_ids[index]
    frame_start = time.perf_counter()
    t = time.perf_counter()
    scene = plan.reader[index]
    load_time = time.perf_counter() - t
    labels, extras = predict_frame(model, request.method, scene)
    extras["timings"]["load"] = load_time
    stem = safe_name(index, frame_id)
    names = {"prediction": f"{PRED_DIR}/{stem}.png", "proposals": f"{PROPOSALS_DIR}/{stem}.png"}
    t = time.perf_counter()
    write_label_png(out / names["prediction"], labels)
    if "proposals" in extras:
        write_label_png(out / names["proposals"], proposals_to_label_map(extras["proposals"]))
    extras["timings"]["save"] = time.perf_counter() - t
    record = _frame_record(index, frame_id, scene, labels, extras, names, plan.identity, session.session,
                           model.is_standin)
    record["timings"]["frame_total"] = time.perf_counter() - frame_start
    return record


def _frame_or_failure(request: RunRequest, plan: RunPlan, session: RunSession, index: int) -> dict:
    """The frame's record, or (``on_error="skip"``) a failed record with the reason."""
    start = time.perf_counter()
    try:
        return _process_frame(request, plan, session, index)
    except RunWriteError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of one frame, recorded with its reason
        if request.on_error != "skip":
            raise
        frame_id = plan.frame_ids[index]
        record = failed_record(index, frame_id, exc, plan.identity, session.session, session.model.is_standin,
                               {"frame_total": time.perf_counter() - start})
        print(f"frame {index} ({frame_id!r}) failed and is recorded as failed: {record['error']}")
        return record


def run_frames(request: RunRequest, plan: RunPlan, session: RunSession, todo) -> None:
    """Predict, store and log every frame of ``todo`` (each appended as it is done), with a progress bar.

    Parameters
    ----------
    request, plan, session
        The run's request, plan and open session (``session.records`` grows).
    todo : list of int
        The frame indices to do.
    """
    from tqdm.auto import tqdm

    shard = request.shard
    with tqdm(total=len(plan.indices), initial=len(plan.indices) - len(todo), disable=not request.progress,
              unit="frame", desc=f"{request.method} {request.dataset} {shard[0]}/{shard[1]}", dynamic_ncols=True,
              smoothing=0.1) as bar:
        for index in todo:
            record = _frame_or_failure(request, plan, session, index)
            session.log.append(record)  # the commit point of the frame
            session.records.append(record)
            if record.get("metrics") is not None:
                bar.set_postfix(last_overlap_f=f"{record['metrics']['overlap_f']:.3f}", refresh=False)
            bar.update(1)


def finish_run(request: RunRequest, plan: RunPlan, session: RunSession) -> dict:
    """The summary, tables and plots of one run folder (and its tau sweep when asked).

    Parameters
    ----------
    request, plan, session
        The run's request, plan and session (all frames done).

    Returns
    -------
    dict
        The run's summary (as ``summary.json``).
    """
    out, shard = request.out, list(request.shard)
    summary = summarize_records(session.records, plan.indices, session.info)
    summary["shards"] = [shard]
    summary["run_dirs"] = [str(out)]
    write_outputs(out, summary, session.records, request.plots, reader=plan.reader, run_dirs=[out],
                   verbose=request.verbose)
    if request.taus is not None:
        if shard[1] > 1 and request.verbose:
            print("note: the tau sweep of one shard covers that shard only; `merge --tau-sweep` covers all")
        save_tau_sweep(tau_sweep([out], request.taus, reader=plan.reader, progress=request.progress), out)
    return summary


def run_reproduction(dataset, root, method: str, out, config: PipelineConfig | None = None,
                     limit: int | None = None, shard=(0, 1), backends=None, backends_factory=None,
                     progress: bool = True, plots: bool = True, reader=None, verbose: bool | None = None,
                     taus=None, on_error: str = "stop", allow_software_change: bool = False) -> dict:
    """Run ``method`` over a dataset into the folder ``out``; resumable.

    Frames already recorded in ``out/frames.jsonl`` are skipped; records whose PNGs were
    deleted are redone (the steps are named in the module docstring).

    Parameters
    ----------
    dataset, root : str, path
        As for :func:`zisvfm_lite.scenes.datasets.open_dataset` ("ocid", "osd", "hiod",
        "folder", "bundled"); with ``reader``, ``dataset`` just names it.
    method : str
        One of :data:`METHODS`.
    out : path
        The run folder.
    config : PipelineConfig or None
        The pipeline configuration (``point_prompts`` is set by the method).
    limit : int or None
        Only the first ``limit`` frames of the dataset (before sharding); a rerun may raise
        it (the run is extended), not lower it.
    shard : (int, int) or str
        (i, n) or "i/n": this process does frames i, i+n, i+2n, ... (numbered from 0).
    backends, backends_factory : Backends or callable or None
        Injected model roles (or ``f(config) -> Backends``) instead of ``config.backend``'s.
    progress, plots, verbose : bool
        A progress bar; the plots; printing (None: as ``progress``).
    reader : DatasetReader or None
        An opened dataset (``len``, ``reader[i] -> Scene``, ``reader.frame_id(i)``).
    taus : str or sequence of float or None
        For ZISVFM-: also compute the Fig. 9 sweep from the stored scores at these taus
        (:func:`.sweep.parse_taus`).
    on_error : str
        "stop" (a frame that raises stops the run) or "skip" (it is recorded as failed, with
        the reason, counted in the summary's ``n_failed`` and left out of the means).
    allow_software_change : bool
        Continue a run whose frames were made by other package versions or code (recorded in run.json).

    Returns
    -------
    dict
        The run's summary.

    Raises
    ------
    RunMismatchError
        When ``out`` holds a run of another identity, or frames made by other software
        (without ``allow_software_change``).
    RunWriteError
        When the disk is full.
    """
    request = RunRequest.checked(dataset, root, method, out, config, limit, shard, reader, progress, plots,
                                 verbose, taus, on_error, allow_software_change)
    plan = plan_run(request)
    with run_lock(request.out):
        session = open_session(request, plan, backends, backends_factory)
        run_frames(request, plan, session, pending_frames(request, plan, session))
        return finish_run(request, plan, session)
