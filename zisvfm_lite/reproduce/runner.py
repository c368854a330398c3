"""The reproduction runner: a method over a whole dataset, one crash-safe record per frame.

``run_reproduction`` evaluates one of the paper's methods (Sec. IV-C):

* ``zisvfm``    the full method (stages 1-3, point prompts of ``config.prompt_type``);
* ``zisvfm-``   without point prompts (stage 3 off): Table I/II "ZISVFM-", Table IV, Fig. 9;
* ``sam-rgb``   the baseline: the stage-1 proposal generator (SAM's automatic mask generator)
                on the RGB image;
* ``sam-depth`` the same on the colorized depth image.

The baselines' masks become a label map with the Sec. IV-C-1 comparison rules (masks under
500 pixels or over 80 % of the image are background, :data:`BASELINE_MIN_AREA`).

Everything a frame produces is stored as it is produced (:mod:`.records`); re-running the
same command resumes, and a run whose identity (method + pipeline configuration + dataset +
root) differs from the one in the folder is refused. ``merge_runs`` combines the shards of a
run and checks that every frame is there exactly once.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import time
import uuid
from collections import Counter
from pathlib import Path

import numpy as np

from ..algorithms.label_maps import BASELINE_MAX_FRACTION, BASELINE_MIN_AREA, masks_to_labels
from ..evaluation.metrics import METRIC_KEYS, evaluate_frame, summarize
from ..pipeline import ZISVFM, PipelineConfig, records_to_masks
from .records import (FRAMES_FILE, PRED_DIR, PROPOSALS_DIR, RUN_FILE, SUMMARY_FILE, FrameLog, atomic_write_json,
                      dumps, package_versions, proposals_to_label_map, read_json, run_lock, safe_name,
                      write_label_png)

METHODS = ("zisvfm", "zisvfm-", "sam-rgb", "sam-depth")
#: Methods whose records carry stage 2's per-mask scores and the independent proposals.
STAGE2_METHODS = ("zisvfm", "zisvfm-")
RUN_FORMAT = 1


class RunMismatchError(ValueError):
    """A run folder holds a run of another identity (method, configuration, dataset, root, shard)."""


# ----------------------------------------------------------------------------------------------
# What a run is
# ----------------------------------------------------------------------------------------------

def method_config(method: str, config: PipelineConfig | None = None) -> PipelineConfig:
    """The pipeline configuration a method runs with: ZISVFM- is ZISVFM without point prompts."""
    if method not in METHODS:
        raise ValueError(f"method: expected one of {METHODS}, got {method!r}")
    config = PipelineConfig() if config is None else config
    if not isinstance(config, PipelineConfig):
        raise ValueError(f"config: expected a PipelineConfig, got {type(config).__name__}")
    if method in STAGE2_METHODS:
        config = dataclasses.replace(config, point_prompts=(method == "zisvfm"))
    return config


def parse_shard(shard) -> tuple[int, int]:
    """``(i, n)`` or ``"i/n"`` -> (i, n) with 0 <= i < n (shards are numbered from 0)."""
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


def frame_indices(size: int, limit: int | None, shard: tuple[int, int]) -> list[int]:
    """The frames one shard covers: the first ``limit`` frames, then every n-th from the i-th."""
    if limit is not None and (isinstance(limit, bool) or int(limit) != limit or limit < 0):
        raise ValueError(f"limit: expected a whole number >= 0 or None, got {limit!r}")
    count = size if limit is None else min(size, int(limit))
    i, n = shard
    return list(range(i, count, n))


def _root_string(reader, root) -> str | None:
    """The resolved root; None stays None for a named dataset that needs none (bundled), so
    such a run does not depend on where the checkout lives. An injected reader lends its own."""
    root = getattr(reader, "root", None) if root is None and reader is not None else root
    return None if root is None else str(Path(root).expanduser().resolve())


def run_identity(method: str, config: PipelineConfig, dataset: str, root) -> dict:
    """What must agree between a run folder and a command that continues it."""
    settings = config.to_dict()
    settings.pop("device", None)  # the device does not change results (PipelineConfig.hash agrees)
    identity = {"method": method, "config": settings, "config_hash": config.hash(), "dataset": str(dataset),
                "root": root}
    identity["identity_hash"] = identity_hash(identity)
    return identity


def identity_hash(identity: dict) -> str:
    """sha256 of method + pipeline configuration hash + dataset + root (16 hex digits)."""
    core = {k: identity[k] for k in ("method", "config_hash", "dataset", "root")}
    return hashlib.sha256(dumps(core).encode()).hexdigest()[:16]


def identity_differences(stored: dict, current: dict) -> list[str]:
    """Human-readable differences between two identities ("config.tau: 0.47 (stored) vs 0.5 (now)")."""
    diffs = []
    for key in ("method", "dataset", "root"):
        if stored.get(key) != current.get(key):
            diffs.append(f"{key}: {stored.get(key)!r} (stored) vs {current.get(key)!r} (now)")
    old, new = stored.get("config", {}), current.get("config", {})
    for key in sorted(set(old) | set(new)):
        if json.loads(dumps(old.get(key))) != json.loads(dumps(new.get(key))):
            diffs.append(f"config.{key}: {old.get(key, '<absent>')!r} (stored) vs {new.get(key, '<absent>')!r} (now)")
    if not diffs and stored.get("config_hash") != current.get("config_hash"):
        diffs.append(f"config_hash: {stored.get('config_hash')} (stored) vs {current.get('config_hash')} (now)")
    return diffs


# ----------------------------------------------------------------------------------------------
# One frame
# ----------------------------------------------------------------------------------------------

def baseline_labels(masks) -> np.ndarray:
    """Sec. IV-C-1: an automatic-mask-generator output as a label map (masks < 500 px or > 80 % dropped)."""
    return masks_to_labels(masks, min_area=BASELINE_MIN_AREA, max_fraction=BASELINE_MAX_FRACTION)


def predict_frame(model: ZISVFM, method: str, scene) -> tuple[np.ndarray, dict]:
    """Run ``method`` on one scene; returns (label map, extras for the record)."""
    extras: dict = {"timings": {}}
    if method in STAGE2_METHODS:
        result = model.segment(scene.rgb, scene.depth)
        extras["timings"].update(result.timings)
        extras["proposals"] = result.independent_proposals
        extras["scores"] = [float(s) for s in result.scores]
        extras["keep"] = [bool(k) for k in result.keep]
        extras["counts"] = result.counts()
        return result.labels, extras
    start = time.perf_counter()
    if method == "sam-rgb":
        # The baseline sees the RGB image only; no metric depth is passed.
        records = model.backends.proposals.generate(scene.rgb, depth_mm=None)
        masks = records_to_masks(records, scene.shape)
    else:
        _, records, masks = model.propose(scene.depth)
    extras["timings"]["stage1_proposals"] = time.perf_counter() - start
    labels = baseline_labels(masks)
    extras["counts"] = {"raw": int(len(masks)), "final": int(len(np.unique(labels)) - 1)}
    return labels, extras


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
# Summaries
# ----------------------------------------------------------------------------------------------

def summarize_records(records, expected_indices, run_info: dict) -> dict:
    """The figures of a run (or merge): UOIS means over the evaluated frames, sorted by index.

    Records are sorted by frame index first so a merge of shards sums in the same order as
    one full run and gives bit-identical means.
    """
    expected = set(expected_indices)
    chosen = sorted((r for r in records if r["index"] in expected), key=lambda r: r["index"])
    evaluated = [r for r in chosen if r.get("metrics") is not None]
    missing = sorted(expected - {r["index"] for r in chosen})
    identity = run_info["identity"]
    summary = {
        "method": identity["method"], "dataset": identity["dataset"], "root": identity["root"],
        "config": identity["config"], "config_hash": identity["config_hash"],
        "identity_hash": identity["identity_hash"], "backend": run_info.get("backend"),
        "is_standin": bool(run_info.get("is_standin")), "n_expected": len(expected), "n_recorded": len(chosen),
        "n_evaluated": len(evaluated), "n_unlabelled": len(chosen) - len(evaluated),
        "n_extra_recorded": len(records) - len(chosen), "complete": not missing, "n_missing": len(missing),
        "missing_indices": missing[:50], "metrics": {k: None for k in METRIC_KEYS},
    }
    if evaluated:
        means = summarize([dict(r["metrics"], n_pred=r["n_pred"], n_gt=r["n_gt"]) for r in evaluated])
        summary["metrics"] = {k: means[k] for k in METRIC_KEYS}
        summary["mean_objects"] = {"predicted": means["n_pred"], "ground_truth": means["n_gt"]}
    timing_keys = sorted({k for r in chosen for k in r.get("timings", {})})
    summary["timings_mean_s"] = {k: float(np.mean([r["timings"][k] for r in chosen if k in r["timings"]]))
                                 for k in timing_keys}
    return summary


def _write_outputs(out: Path, summary: dict, records, plots: bool, reader=None, run_dirs=None,
                   verbose: bool = True) -> dict:
    """summary.json, summary.{csv,md,tex} and (optionally) the plots; prints the table."""
    from .tables import format_console, row_from_summary, write_tables

    atomic_write_json(out / SUMMARY_FILE, summary)
    rows = [row_from_summary(summary)] if summary["n_evaluated"] else []
    if rows:
        write_tables(rows, out / "summary")
    if plots and summary["n_evaluated"]:
        from .plots import plot_f_histograms, plot_worst_frames

        title = _plot_title(summary)
        plot_f_histograms(records, out / "f_histograms.png", title=title)
        if reader is not None:
            plot_worst_frames(records, reader, run_dirs or [out], out / "worst_frames.png", title=title)
    if verbose:
        if rows:
            print(format_console(rows))
        if not summary["complete"]:
            print(f"{summary['n_missing']} of {summary['n_expected']} frames are not recorded yet "
                  f"(first missing indices: {summary['missing_indices'][:10]})")
    return summary


def _plot_title(summary: dict) -> str:
    from .tables import STANDIN_NOTE, method_label

    title = f"{method_label(summary['method'], summary['config'])} on {summary['dataset']}"
    if summary["is_standin"]:
        title += f"\n({STANDIN_NOTE})"
    return title


# ----------------------------------------------------------------------------------------------
# The run
# ----------------------------------------------------------------------------------------------

def _open_reader(dataset, root, reader):
    if reader is not None:
        return reader
    from ..scenes.datasets import open_dataset

    return open_dataset(dataset, root)


def _check_run_json(stored: dict, identity: dict, shard, out: Path) -> None:
    diffs = identity_differences(stored["identity"], identity)
    if diffs:
        raise RunMismatchError(f"{out}: this folder holds a different run; refusing to mix results. "
                               "Differences:\n  " + "\n  ".join(diffs)
                               + "\nUse another --out, or repeat the stored settings.")
    if tuple(stored["shard"]) != tuple(shard):
        raise RunMismatchError(f"{out}: this folder holds shard {stored['shard'][0]}/{stored['shard'][1]}, "
                               f"not {shard[0]}/{shard[1]}; give each shard its own folder")


def run_reproduction(dataset, root, method: str, out, config: PipelineConfig | None = None,
                     limit: int | None = None, shard=(0, 1), backends=None, backends_factory=None,
                     progress: bool = True, plots: bool = True, reader=None, verbose: bool | None = None,
                     tau_sweep=None) -> dict:
    """Run ``method`` over a dataset into the folder ``out``; resumable; returns the summary dict.

    dataset / root: as for :func:`zisvfm_lite.scenes.datasets.open_dataset` ("ocid", "osd",
        "hiod", "folder", "bundled"); or pass an opened ``reader`` (anything with ``len``,
        ``reader[i] -> Scene`` and ``reader.frame_id(i)``), ``dataset`` then just names it.
    config: the :class:`PipelineConfig` (``point_prompts`` is set by the method).
    limit: only the first ``limit`` frames of the dataset (before sharding).
    shard: (i, n) or "i/n": this process does frames i, i+n, i+2n, ... (numbered from 0).
    backends / backends_factory: injected model roles (a ``Backends``, or ``f(config) ->
        Backends``) instead of the ones ``config.backend`` names.
    tau_sweep: optional taus; for ZISVFM- the Fig. 9 sweep is computed from the stored scores.
    Frames already recorded in ``out/frames.jsonl`` are skipped. Raises
    :class:`RunMismatchError` when ``out`` holds a run of another identity.
    """
    verbose = progress if verbose is None else verbose
    config = method_config(method, config)
    if tau_sweep is not None and method != "zisvfm-":
        raise ValueError(f"tau_sweep: the Fig. 9 sweep recomputes stage 2 only, which is the final output of "
                         f"'zisvfm-' alone, not of {method!r}")
    shard = parse_shard(shard)
    injected = reader
    reader = _open_reader(dataset, root, reader)
    size = len(reader)
    indices = frame_indices(size, limit, shard)
    identity = run_identity(method, config, dataset, _root_string(injected, root))
    frame_ids = {i: str(reader.frame_id(i)) if hasattr(reader, "frame_id") else str(i) for i in indices}
    repeated = [f for f, c in Counter(frame_ids.values()).items() if c > 1]
    if repeated:
        raise ValueError(f"dataset: frame ids must be unique, {repeated[:5]} occur more than once")
    out = Path(out)
    with run_lock(out):
        run_path = out / RUN_FILE
        stored = read_json(run_path) if run_path.exists() else None
        if stored is not None:
            _check_run_json(stored, identity, shard, out)
            if int(stored["dataset_size"]) != size:
                raise RunMismatchError(f"{out}: the dataset had {stored['dataset_size']} frames when this run "
                                       f"started and has {size} now; the dataset changed, start a new run")
        if backends is None and backends_factory is not None:
            backends = backends_factory(config)
        model = ZISVFM(config, backends=backends, verbose=verbose)
        backend_text = model.backends.describe()
        if stored is not None and stored.get("backend") not in (None, backend_text):
            raise RunMismatchError(f"{out}: the stored frames were made with\n{stored['backend']}\nbut this command "
                                   f"uses\n{backend_text}\nrefusing to mix models in one run")
        session = uuid.uuid4().hex[:12]
        info = {"format": RUN_FORMAT, "identity": identity, "shard": list(shard), "dataset_size": size,
                "limit": limit, "backend": backend_text, "is_standin": bool(model.is_standin),
                "created": stored["created"] if stored else time.strftime("%Y-%m-%dT%H:%M:%S%z"),
                "versions": package_versions(),
                "sessions": (stored.get("sessions", []) if stored else [])
                + [{"session": session, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "limit": limit}]}
        atomic_write_json(run_path, info)

        log = FrameLog(out / FRAMES_FILE)
        records, torn = log.load(repair=True)
        if torn and verbose:
            print(f"{log.path}: the last line was torn (interrupted write); it was removed and its frame is redone")
        foreign = [r for r in records if r.get("identity_hash") != identity["identity_hash"]]
        if foreign:
            raise RunMismatchError(f"{log.path}: {len(foreign)} records belong to another run "
                                   f"(identity {foreign[0].get('identity_hash')})")
        moved = [r["frame_id"] for r in records if r["index"] in frame_ids and frame_ids[r["index"]] != r["frame_id"]]
        if moved:
            raise RunMismatchError(f"{out}: frame ids no longer match their indices (e.g. {moved[0]!r}); the "
                                   "dataset changed, start a new run")
        done = {r["frame_id"] for r in records}
        todo = [i for i in indices if frame_ids[i] not in done]
        if verbose and len(todo) < len(indices):
            print(f"resuming {out}: {len(indices) - len(todo)} of {len(indices)} frames already recorded")
        (out / PRED_DIR).mkdir(exist_ok=True)
        if method in STAGE2_METHODS:
            (out / PROPOSALS_DIR).mkdir(exist_ok=True)

        from tqdm.auto import tqdm

        with tqdm(total=len(indices), initial=len(indices) - len(todo), disable=not progress, unit="frame",
                  desc=f"{method} {dataset} {shard[0]}/{shard[1]}", dynamic_ncols=True, smoothing=0.1) as bar:
            for index in todo:
                frame_start = time.perf_counter()
                t = time.perf_counter()
                scene = reader[index]
                load_time = time.perf_counter() - t
                labels, extras = predict_frame(model, method, scene)
                extras["timings"]["load"] = load_time
                stem = safe_name(index, frame_ids[index])
                names = {"prediction": f"{PRED_DIR}/{stem}.png", "proposals": f"{PROPOSALS_DIR}/{stem}.png"}
                t = time.perf_counter()
                write_label_png(out / names["prediction"], labels)
                if "proposals" in extras:
                    write_label_png(out / names["proposals"], proposals_to_label_map(extras["proposals"]))
                extras["timings"]["save"] = time.perf_counter() - t
                record = _frame_record(index, frame_ids[index], scene, labels, extras, names, identity,
                                       session, model.is_standin)
                record["timings"]["frame_total"] = time.perf_counter() - frame_start
                log.append(record)  # the commit point of the frame
                records.append(record)
                if record.get("metrics") is not None:
                    bar.set_postfix(last_overlap_f=f"{record['metrics']['overlap_f']:.3f}", refresh=False)
                bar.update(1)

        summary = summarize_records(records, indices, info)
        summary["shards"] = [list(shard)]
        summary["run_dirs"] = [str(out)]
        _write_outputs(out, summary, records, plots, reader=reader, run_dirs=[out], verbose=verbose)
        if tau_sweep is not None:
            if shard[1] > 1 and verbose:
                print("note: the tau sweep of one shard covers that shard only; `merge --tau-sweep` covers all")
            from .sweep import save_tau_sweep, tau_sweep as sweep

            save_tau_sweep(sweep([out], tau_sweep, reader=reader, progress=progress), out)
        return summary


# ----------------------------------------------------------------------------------------------
# Shards
# ----------------------------------------------------------------------------------------------

def load_runs(run_dirs) -> tuple[dict, list[dict], list[tuple[Path, dict, list]]]:
    """Read and cross-check run folders that should be shards of one run.

    Checks that every folder holds the same identity (method, configuration, dataset, root),
    the same dataset size, limit and models, that the shards are i/N for one N with every i
    present exactly once, and that no frame is recorded twice. Returns (run info of the
    first, all records with a ``run_dir`` field, [(folder, info, records)]).
    """
    run_dirs = [Path(d) for d in run_dirs]
    if not run_dirs:
        raise ValueError("run_dirs: expected at least one run folder")
    runs = []
    for folder in run_dirs:
        if not (folder / RUN_FILE).exists():
            raise FileNotFoundError(f"{folder}: no {RUN_FILE}; not a run folder")
        info = read_json(folder / RUN_FILE)
        records, torn = FrameLog(folder / FRAMES_FILE).load(repair=False)
        if torn:
            print(f"warning: {folder / FRAMES_FILE} ends with a torn line (an interrupted run); that frame "
                  "counts as missing until the run is resumed")
        runs.append((folder, info, records))
    first_dir, first, _ = runs[0]
    problems = []
    for folder, info, _ in runs[1:]:
        diffs = identity_differences(first["identity"], info["identity"])
        if diffs:
            problems.append(f"{folder} differs from {first_dir}: " + "; ".join(d.replace("(stored)", "(first)")
                                                                            .replace("(now)", "(this)")
                                                                            for d in diffs))
        for key in ("dataset_size", "limit", "backend"):
            if info.get(key) != first.get(key):
                problems.append(f"{folder}: {key} = {info.get(key)!r}, but {first_dir} has {first.get(key)!r}")
    counts = {tuple(info["shard"])[1] for _, info, _ in runs}
    if len(counts) > 1:
        problems.append(f"shards of different counts N: {sorted(counts)}")
    if problems:
        raise RunMismatchError("cannot merge, the runs disagree:\n  " + "\n  ".join(problems))
    n = counts.pop()
    seen = Counter(tuple(info["shard"])[0] for _, info, _ in runs)
    twice = sorted(i for i, c in seen.items() if c > 1)
    absent = sorted(set(range(n)) - set(seen))
    if twice:
        raise ValueError(f"shard(s) {', '.join(f'{i}/{n}' for i in twice)} given more than once: "
                         + ", ".join(str(f) for f, info, _ in runs if info["shard"][0] in twice))
    if absent:
        raise ValueError(f"missing shard(s) {', '.join(f'{i}/{n}' for i in absent)} of {n}")
    all_records = []
    where = {}
    duplicates = []
    for folder, _, records in runs:
        for record in records:
            key = record["frame_id"]
            if key in where:
                duplicates.append(f"{key!r} (index {record['index']}) in {where[key]} and {folder}")
            where[key] = folder
            all_records.append(dict(record, run_dir=str(folder)))
    if duplicates:
        raise ValueError(f"{len(duplicates)} frame(s) recorded more than once: " + "; ".join(duplicates[:10]))
    return first, all_records, runs


def expected_indices(info: dict) -> list[int]:
    """Every frame index the whole run (all shards) must cover, from run.json."""
    return frame_indices(int(info["dataset_size"]), info.get("limit"), (0, 1))


def merge_runs(run_dirs, out=None, plots: bool = True, verbose: bool = True, reader=None,
               tau_sweep=None, progress: bool = True) -> dict:
    """Combine the shards ``run_dirs`` of one run into one summary (written to ``out`` if given).

    Refuses (ValueError naming the problem) when the configurations disagree, a shard is
    missing or given twice, a frame is recorded twice, or a frame of the dataset (as recorded
    in run.json: its size and limit) is missing from every shard.
    """
    info, records, runs = load_runs(run_dirs)
    expected = expected_indices(info)
    have = {r["index"] for r in records}
    missing = sorted(set(expected) - have)
    if missing:
        raise ValueError(f"{len(missing)} of {len(expected)} frames are missing from every shard (indices "
                         f"{missing[:20]}{' ...' if len(missing) > 20 else ''}); resume the shard(s) that "
                         "should hold them")
    summary = summarize_records(records, expected, info)
    summary["shards"] = sorted(list(i["shard"]) for _, i, _ in runs)
    summary["run_dirs"] = [str(f) for f, _, _ in runs]
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        merged = sorted(records, key=lambda r: r["index"])
        text = "".join(dumps(r) + "\n" for r in merged)
        from .records import atomic_write_bytes

        atomic_write_bytes(out / "frames.jsonl", text.encode())
        atomic_write_json(out / "merge.json", {"identity": info["identity"], "dataset_size": info["dataset_size"],
                                                "limit": info.get("limit"), "backend": info.get("backend"),
                                                "is_standin": info.get("is_standin"),
                                                "shards": summary["shards"], "run_dirs": summary["run_dirs"]})
        if plots and reader is None and summary["n_evaluated"]:
            reader = _reopen(info)
        _write_outputs(out, summary, merged, plots, reader=reader, run_dirs=[f for f, _, _ in runs],
                       verbose=verbose)
        if tau_sweep is not None:
            from .sweep import save_tau_sweep, tau_sweep as sweep

            save_tau_sweep(sweep([f for f, _, _ in runs], tau_sweep, reader=reader, progress=progress), out)
    elif verbose:
        from .tables import format_console, row_from_summary

        print(format_console([row_from_summary(summary)]))
    return summary


def _reopen(info: dict):
    """Open the dataset a run was made on (None, with a note, when it is not reachable)."""
    identity = info["identity"]
    try:
        from ..scenes.datasets import open_dataset

        return open_dataset(identity["dataset"], identity["root"])
    except Exception as exc:  # the dataset may live elsewhere now; only the gallery needs it
        print(f"note: dataset {identity['dataset']} at {identity['root']} could not be opened ({exc}); "
              "the gallery of worst frames is skipped")
        return None
