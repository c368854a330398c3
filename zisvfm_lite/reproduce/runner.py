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
``allow_software_change`` to continue anyway, which run.json records). :func:`.summary.merge_runs` combines the
shards of a run and checks that every frame is there exactly once.

A run is a few named steps with their state passed explicitly: :func:`plan_run` (:class:`RunPlan`:
the checked arguments, the dataset, the shard's frames, the identity), then, holding the folder's
lock, :func:`open_session` (:class:`RunSession`: the models, run.json, the log), :func:`run_frames`
and :func:`finish_run`.
A method's configuration is :func:`method_config`, one frame of it :func:`predict_frame`; reading shards
back is :mod:`.run_checks`, the summary and merging them :mod:`.summary`, the tau sweep :mod:`.sweep`.
"""
from __future__ import annotations

import hashlib
import time
import uuid
import warnings
from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..algorithms.label_maps import masks_to_labels
from ..config import PipelineConfig
from ..constants import BASELINE_MAX_FRACTION, BASELINE_MIN_AREA
from ..evaluation import METRIC_KEYS, evaluate_frame
from ..pipeline import ZISVFM, records_to_masks
from ..scenes.datasets import open_dataset
from ..validation import check_bool, check_choice, check_image_size
from .records import (FRAMES_FILE, FrameLog, PRED_DIR, PROPOSALS_DIR, RUN_FILE, RunWriteError, atomic_write_json, dumps,
                      missing_files, proposals_to_label_map, run_lock, safe_name, write_label_png)
from .run_checks import (RunMismatchError, check_records, check_same_software, check_stored, code_digest,
                         frame_indices, package_versions)
from .summary import summarize_records, write_outputs
from .sweep import parse_taus, tqdm

RUN_FORMAT = 1
#: What a frame that raises does: stop the run, or be recorded as failed (with the reason).
ON_ERROR = ("stop", "skip")
#: Records whose PNG files were deleted are moved here when their frames are redone.
DROPPED_FILE = "frames.dropped.jsonl"
METHODS = ("zisvfm", "zisvfm-", "sam-rgb", "sam-depth")
#: Methods whose records carry stage 2's per-mask scores and the independent proposals.
STAGE2_METHODS = ("zisvfm", "zisvfm-")


def method_config(method: str, config: PipelineConfig | None = None) -> PipelineConfig:
    """The pipeline configuration a method runs with: ZISVFM- is ZISVFM without point prompts.

    Parameters
    ----------
    method : str
        One of :data:`METHODS`.
    config : PipelineConfig or None
        The base configuration (default: the paper's).

    Returns
    -------
    PipelineConfig
        ``config`` with ``point_prompts`` set by the method (the baselines' is unchanged).
    """
    check_choice(method, "method", METHODS)
    config = PipelineConfig() if config is None else config
    if not isinstance(config, PipelineConfig):
        raise TypeError(f"config: expected a PipelineConfig, got {type(config).__name__}")
    if method in STAGE2_METHODS:
        config = replace(config, point_prompts=(method == "zisvfm"))
    return config


def baseline_labels(masks) -> np.ndarray:
    """Sec. IV-C-1: an automatic-mask-generator output as a label map (masks < 500 px or > 80 % dropped).

    Parameters
    ----------
    masks : ndarray (M, H, W) bool
        The masks.

    Returns
    -------
    ndarray (H, W) int32
        The label map (Table I's rule, :data:`~zisvfm_lite.constants.BASELINE_MIN_AREA`).
    """
    return masks_to_labels(masks, min_area=BASELINE_MIN_AREA, max_fraction=BASELINE_MAX_FRACTION)


def predict_frame(model: ZISVFM, method: str, scene) -> tuple[np.ndarray, dict]:
    """Run ``method`` on one scene.

    Parameters
    ----------
    model : ZISVFM
        The pipeline (its configuration is the method's, :func:`method_config`).
    method : str
        One of :data:`METHODS`.
    scene : Scene
        The frame.

    Returns
    -------
    (ndarray, dict)
        The label map (H, W) int32 and the extras for the record (timings, counts; for
        ZISVFM / ZISVFM- also the independent proposals, their scores and keep flags).
    """
    check_image_size(scene.shape, f"rgb of frame {getattr(scene, 'name', '?')!r}")
    if method in STAGE2_METHODS:
        result = model.segment(scene.rgb, scene.depth, scene.intrinsics)
        extras = {"timings": dict(result.timings), "proposals": result.independent_proposals,
                  "scores": [float(s) for s in result.scores], "keep": [bool(k) for k in result.keep],
                  "counts": result.counts()}
        labels = result.labels
        if model.config.comparison_area_rule:  # Table I, "both methods": the baselines' 500 px / 80 % rule
            ids = np.unique(labels[labels > 0])
            labels = baseline_labels(labels[None] == ids[:, None, None])
        return labels, extras
    start = time.perf_counter()
    if method == "sam-rgb":
        # The baseline sees the RGB image only; no metric depth is passed.
        records = model.backends.proposals.generate(scene.rgb, depth_mm=None)
        masks = records_to_masks(records, scene.shape)
    else:
        _, records, masks = model.propose(scene.depth)
    labels = baseline_labels(masks)
    return labels, {"timings": {"stage1_proposals": time.perf_counter() - start},
                    "counts": {"raw": len(masks), "final": len(np.unique(labels)) - 1}}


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
    try:
        i, n = (int(p) for p in shard.split("/")) if isinstance(shard, str) else shard
    except (TypeError, ValueError):
        raise ValueError(f"shard: expected (i, n) or 'I/N' with whole numbers (e.g. 0/4), got {shard!r}") from None
    if isinstance(i, bool) or isinstance(n, bool) or int(i) != i or int(n) != n or not 0 <= i < n:
        raise ValueError(f"shard: expected whole numbers 0 <= i < n (shards count from 0), got {shard!r}")
    return int(i), int(n)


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
    # neither device nor amg_impl changes results (PipelineConfig.hash agrees)
    settings = {k: v for k, v in config.to_dict().items() if k not in ("device", "amg_impl")}
    identity = {"method": method, "config": settings, "config_hash": config.hash(), "dataset": str(dataset),
                "root": root}
    if reader is not None:
        identity["frames_digest"] = hashlib.sha256("\n".join(reader.frame_ids()).encode()).hexdigest()[:16]
        if reader.root is not None:
            identity["data_root"] = str(Path(reader.root).expanduser().resolve())
    core = {k: identity[k] for k in ("method", "config_hash", "dataset", "root")}
    identity["identity_hash"] = hashlib.sha256(dumps(core).encode()).hexdigest()[:16]
    return identity


@dataclass(frozen=True)
class RunPlan:
    """A checked run (:func:`plan_run`): the arguments of :func:`run_reproduction`, the opened dataset,
    its size, the shard's ``{index: frame id}`` and the run's identity."""

    method: str
    dataset: str
    out: Path
    config: PipelineConfig
    limit: int | None
    shard: tuple
    reader: object
    size: int
    frame_ids: dict
    identity: dict
    progress: bool = True
    plots: bool = True
    verbose: bool = True
    taus: object = None
    on_error: str = "stop"
    allow_software_change: bool = False


def plan_run(dataset, root, method: str, out, config=None, limit=None, shard=(0, 1), reader=None, progress=True,
             plots=True, verbose=None, taus=None, on_error="stop", allow_software_change=False) -> RunPlan:
    """Check the arguments, open the dataset and list the frames of the shard (their ids must be unique).

    Parameters
    ----------
    dataset, root, method, out, config, limit, shard, reader, progress, plots, verbose, taus, on_error
        As for :func:`run_reproduction` (``verbose`` None: as ``progress``).
    allow_software_change
        As for :func:`run_reproduction`.

    Returns
    -------
    RunPlan
        The checked run.
    """
    config = method_config(method, config)
    check_choice(on_error, "on_error", ON_ERROR)
    if taus is not None and method != "zisvfm-":
        raise ValueError(f"taus: the Fig. 9 sweep recomputes stage 2 only, which is the final output of "
                         f"'zisvfm-' alone, not of {method!r}")
    taus = None if taus is None else parse_taus(taus)  # a bad sweep fails now, not after the last frame
    check_bool(allow_software_change, "allow_software_change")
    shard = parse_shard(shard)
    # The resolved root; None stays None for a dataset that needs none (bundled), so such a run does not
    # depend on where the checkout lives. An injected reader lends its own.
    root = reader.root if root is None and reader is not None else root
    root = None if root is None else str(Path(root).expanduser().resolve())
    reader = open_dataset(dataset, root) if reader is None else reader
    frame_ids = {i: str(reader.frame_id(i)) for i in frame_indices(len(reader), limit, shard)}
    repeated = [f for f, c in Counter(frame_ids.values()).items() if c > 1]
    if repeated:
        raise ValueError(f"dataset: frame ids must be unique, {repeated[:5]} occur more than once")
    return RunPlan(method, dataset, Path(out), config, limit, shard, reader, len(reader), frame_ids,
                   run_identity(method, config, dataset, root, reader), progress, plots,
                   progress if verbose is None else verbose, taus, on_error, allow_software_change)


@dataclass
class RunSession:
    """One command's hold on a run folder: its models, run.json, the log and the records so far."""

    model: ZISVFM
    info: dict
    log: FrameLog
    records: list


def _run_info(plan: RunPlan, model, stored, recreated: bool, software, software_changes) -> dict:
    """What run.json holds for this session (the earlier sessions' entries kept; the top-level
    ``versions`` and ``code_digest`` are the latest session's, each session keeps its own).
    ``software`` is this command's (package versions, code digest)."""
    now = time.strftime("%Y-%m-%dT%H:%M:%S%z")
    versions, digest = software
    session = {"session": uuid.uuid4().hex[:12], "started": now, "limit": plan.limit, "versions": versions,
               "code_digest": digest}
    if software_changes:
        session["software_changes"] = list(software_changes)
    info = {"format": RUN_FORMAT, "identity": plan.identity, "shard": list(plan.shard), "dataset_size": plan.size,
            "limit": plan.limit, "backend": model.backends.label(), "is_standin": bool(model.is_standin),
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


def open_session(plan: RunPlan, backends=None, backends_factory=None) -> RunSession:
    """Check the folder's stored run against the plan, build the models and write run.json.

    Call it holding the folder's lock (:func:`~.records.run_lock`).

    Parameters
    ----------
    plan : RunPlan
        The checked run.
    backends, backends_factory : Backends or callable or None
        Injected model roles, or ``f(config) -> Backends``; default: those ``config.backend`` names.

    Returns
    -------
    RunSession
        The models, run.json's content, the frame log and the records whose files still exist.
    """
    out = plan.out
    log = FrameLog(out / FRAMES_FILE)
    records = log.frames(repair=True, verbose=plan.verbose)
    stored = check_stored(out, records, plan.identity, plan.shard, plan.size, plan.limit, list(plan.frame_ids))
    check_records(records, plan.identity, plan.frame_ids, log.path, out)
    software = (package_versions(), code_digest())
    changes = check_same_software(stored if records else None, *software, out, plan.allow_software_change)
    if changes:
        warnings.warn(f"{out}: continuing with other software (allow_software_change); recorded in {RUN_FILE}:"
                      "\n  " + "\n  ".join(changes), UserWarning, stacklevel=3)
    if backends is None and backends_factory is not None:
        backends = backends_factory(plan.config)
    model = ZISVFM(plan.config, backends=backends, verbose=plan.verbose)
    _check_models_match(out, stored, records, model)
    info = _run_info(plan, model, stored, stored is None and bool(records), software, changes)
    atomic_write_json(out / RUN_FILE, info)
    return RunSession(model, info, log, drop_records_without_files(records, log, out))


def drop_records_without_files(records: list[dict], log: FrameLog, out) -> list[dict]:
    """Records whose PNGs were deleted move to :data:`DROPPED_FILE` and leave the log (their frames are redone).

    Parameters
    ----------
    records : list of dict
        The recorded frames.
    log : FrameLog
        The frame log (rewritten when records are dropped).
    out : str or pathlib.Path
        The run folder.

    Returns
    -------
    list of dict
        The records whose files all exist.
    """
    out = Path(out)
    lost = [r for r in records if missing_files([r], out)]
    if not lost:
        return records
    for record in lost:
        FrameLog(out / DROPPED_FILE).append(record)
    kept = [r for r in records if r not in lost]
    log.rewrite(kept)
    print(f"{out}: {len(lost)} recorded frame(s) lost their PNG files (e.g. {missing_files(lost, out)[0]}); they "
          f"are computed again (the old records are kept in {DROPPED_FILE})")
    return kept


def _frame_record(plan: RunPlan, session: RunSession, index: int) -> dict:
    """Load, predict, store the PNGs of one frame; returns its record (not yet appended); on
    ``on_error="skip"``, a frame that raises gives a failed record with the reason."""
    start = time.perf_counter()
    frame_id = plan.frame_ids[index]
    base = {"frame_id": frame_id, "index": int(index), "name": frame_id, "method": plan.method,
            "identity_hash": plan.identity["identity_hash"], "config_hash": plan.identity["config_hash"],
            "is_standin": bool(session.model.is_standin), "session": session.info["sessions"][-1]["session"]}
    record = dict(base)
    try:
        scene = plan.reader[index]
        load_time = time.perf_counter() - start
        labels, extras = predict_frame(session.model, plan.method, scene)
        stem = safe_name(index, frame_id)
        names = {"prediction": f"{PRED_DIR}/{stem}.png", "proposals": f"{PROPOSALS_DIR}/{stem}.png"}
        t = time.perf_counter()
        write_label_png(plan.out / names["prediction"], labels)
        if "proposals" in extras:
            write_label_png(plan.out / names["proposals"], proposals_to_label_map(extras["proposals"]))
            record.update(proposals=names["proposals"], scores=extras["scores"], keep=extras["keep"])
        timings = dict(extras["timings"], load=load_time, save=time.perf_counter() - t)
        record.update(name=getattr(scene, "name", frame_id), prediction=names["prediction"],
                      counts=extras.get("counts", {}), timings=timings, metrics=None)
        if scene.labels is not None:
            t = time.perf_counter()
            result = evaluate_frame(labels, scene.labels)
            timings["evaluate"] = time.perf_counter() - t
            record["metrics"] = {k: float(result[k]) for k in METRIC_KEYS}
            record["n_pred"], record["n_gt"] = int(result["n_pred"]), int(result["n_gt"])
    except RunWriteError:
        raise
    except Exception as exc:  # noqa: BLE001 - any failure of one frame, recorded with its reason
        if plan.on_error != "skip":
            raise
        reason = f"{type(exc).__name__}: {exc}"
        record = dict(base, failed=True, error=reason if len(reason) <= 500 else reason[:497] + "...",
                      prediction=None, metrics=None, counts={}, timings={})
        print(f"frame {index} ({frame_id!r}) failed and is recorded as failed: {record['error']}")
    record["timings"]["frame_total"] = time.perf_counter() - start
    record["time"] = time.time()
    return record


def run_frames(plan: RunPlan, session: RunSession) -> None:
    """Predict, store and log every frame not recorded yet (a rerun resumes), each appended as it is done.

    Parameters
    ----------
    plan, session
        The run's plan and open session (``session.records`` grows).
    """
    done = {r["frame_id"] for r in session.records}
    todo = [i for i, frame_id in plan.frame_ids.items() if frame_id not in done]
    total, (i, n) = len(plan.frame_ids), plan.shard
    if plan.verbose and len(todo) < total:
        print(f"resuming {plan.out}: {total - len(todo)} of {total} frames already recorded")
    with tqdm(total=total, initial=total - len(todo), disable=not plan.progress, unit="frame",
              desc=f"{plan.method} {plan.dataset} {i}/{n}", dynamic_ncols=True, smoothing=0.1) as bar:
        for index in todo:
            record = _frame_record(plan, session, index)
            session.log.append(record)  # the commit point of the frame
            session.records.append(record)
            if record.get("metrics") is not None:
                bar.set_postfix(last_overlap_f=f"{record['metrics']['overlap_f']:.3f}", refresh=False)
            bar.update(1)


def finish_run(plan: RunPlan, session: RunSession) -> dict:
    """The summary, tables and plots of one run folder (and its tau sweep when asked).

    Parameters
    ----------
    plan, session
        The run's plan and session (all frames done).

    Returns
    -------
    dict
        The run's summary (as ``summary.json``).
    """
    summary = summarize_records(session.records, plan.frame_ids, session.info)
    summary.update(shards=[list(plan.shard)], run_dirs=[str(plan.out)])
    if plan.taus is not None and plan.shard[1] > 1 and plan.verbose:
        print("note: the tau sweep of one shard covers that shard only; `merge --tau-sweep` covers all")
    return write_outputs(plan.out, summary, session.records, plan.plots, reader=plan.reader, verbose=plan.verbose,
                         taus=plan.taus, progress=plan.progress)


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
        An opened dataset (a :class:`~zisvfm_lite.scenes.datasets.DatasetReader`).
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
    plan = plan_run(dataset, root, method, out, config, limit, shard, reader, progress, plots, verbose, taus,
                    on_error, allow_software_change)
    with run_lock(plan.out):
        session = open_session(plan, backends, backends_factory)
        run_frames(plan, session)
        return finish_run(plan, session)
