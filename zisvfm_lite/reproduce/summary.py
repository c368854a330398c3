"""A run's results: the summary of its records, its plots, and the merge of a run's shards.

:func:`summarize_records` and :func:`write_outputs` serve the runner (:mod:`.runner`, one run
folder) and :func:`merge_runs` (the shards of one run: every frame exactly once, one summary).
The figures (per-frame F histograms, the worst frames) are drawn with matplotlib's object API
on an Agg canvas (no pyplot, so a notebook's backend is left alone) and written atomically.
"""
from __future__ import annotations

import warnings
from collections import Counter
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..evaluation import METRIC_KEYS, summarize
from ..scenes.datasets import paper_coverage
from ..viz.common import label_image
from .records import FRAMES_FILE, SUMMARY_FILE, FrameLog, atomic_write_json, read_label_png, run_lock
from .run_checks import expected_indices, load_runs, reopen_dataset, software_notes
from .sweep import parse_taus, save_png, save_tau_sweep, tau_sweep
from .published import STANDIN_NOTE, format_console, method_label, row_from_summary, write_tables


def summarize_records(records, indices, run_info: dict) -> dict:
    """The figures of a run (or merge): UOIS means over the evaluated frames, sorted by index.

    Records are sorted by frame index first so a merge of shards sums in the same order as
    one full run and gives bit-identical means.

    Parameters
    ----------
    records : list of dict
        The frame records.
    indices : iterable of int
        The frame indices the run (or merge) must cover.
    run_info : dict
        run.json's content (identity, backend, is_standin).

    Returns
    -------
    dict
        Counts, missing and failed frames, ``metrics`` (means, None without evaluated frames),
        mean object counts and mean timings.
    """
    expected = set(indices)
    chosen = sorted((r for r in records if r["index"] in expected), key=lambda r: r["index"])
    twice = sorted(i for i, c in Counter(r["index"] for r in chosen).items() if c > 1)
    if twice:  # the loaders keep one record per frame; a summary must never count one twice
        raise ValueError(f"records: frame index(es) {twice[:10]} are recorded more than once")
    evaluated = [r for r in chosen if r.get("metrics") is not None]
    failed = [r for r in chosen if r.get("failed")]
    missing = sorted(expected - {r["index"] for r in chosen})
    identity = run_info["identity"]
    summary = {
        "method": identity["method"], "dataset": identity["dataset"], "root": identity["root"],
        "config": identity["config"], "config_hash": identity["config_hash"],
        "identity_hash": identity["identity_hash"], "backend": run_info.get("backend"),
        "is_standin": bool(run_info.get("is_standin")), "n_expected": len(expected), "n_recorded": len(chosen),
        "n_evaluated": len(evaluated), "n_unlabelled": len(chosen) - len(evaluated) - len(failed),
        "n_failed": len(failed), "failed": [{"index": r["index"], "frame_id": r["frame_id"], "error": r.get("error")}
                                            for r in failed[:50]],
        "n_extra_recorded": len(records) - len(chosen), "complete": not missing, "n_missing": len(missing),
        "missing_indices": missing[:50], "metrics": {k: None for k in METRIC_KEYS},
    }
    # fewer frames than the paper used (a half-extracted archive, --limit): every table beside it says so
    summary["paper_coverage"] = paper_coverage(identity["dataset"], int(run_info.get("dataset_size") or 0),
                                               len(expected))
    if evaluated:
        means = summarize([dict(r["metrics"], n_pred=r["n_pred"], n_gt=r["n_gt"]) for r in evaluated])
        summary["metrics"] = {k: means[k] for k in METRIC_KEYS}
        summary["mean_objects"] = {"predicted": means["n_pred"], "ground_truth": means["n_gt"]}
    timing_keys = sorted({k for r in chosen for k in r.get("timings", {})})
    summary["timings_mean_s"] = {k: float(np.mean([r["timings"][k] for r in chosen if k in r["timings"]]))
                                 for k in timing_keys}
    return summary


def write_outputs(out: Path, summary: dict, records, plots: bool, reader=None, run_dirs=None,
                  verbose: bool = True, taus=None, progress: bool = True) -> dict:
    """Write summary.json, summary.{csv,md,tex}, (optionally) the plots and the tau sweep; print the table.

    Parameters
    ----------
    out : Path
        The run (or merge) folder.
    summary : dict
        As :func:`summarize_records` returns.
    records : list of dict
        The frame records (for the plots).
    plots : bool
        Draw the F histograms and, with ``reader``, the gallery of the worst frames.
    reader : DatasetReader or None
        The dataset (for the gallery).
    run_dirs : list of Path or None
        The folders holding the records' PNGs (default ``[out]``).
    verbose : bool
        Print the table and the notes on failed and missing frames.
    taus : list of float or None
        Also the Fig. 9 sweep over ``run_dirs`` at these taus (:func:`.sweep.tau_sweep`).
    progress : bool
        The sweep's progress bar.

    Returns
    -------
    dict
        ``summary``.
    """
    run_dirs = run_dirs or [out]
    atomic_write_json(out / SUMMARY_FILE, summary)
    rows = [row_from_summary(summary)] if summary["n_evaluated"] else []
    if rows:
        write_tables(rows, out / "summary")
    if plots and rows:
        title = f"{method_label(summary['method'], summary['config'])} on {summary['dataset']}"
        title += f"\n({STANDIN_NOTE})" if summary["is_standin"] else ""
        plot_f_histograms(records, out / "f_histograms.png", title=title)
        if reader is not None:
            plot_worst_frames(records, reader, run_dirs, out / "worst_frames.png", title=title)
    if taus is not None:
        save_tau_sweep(tau_sweep(run_dirs, taus, reader=reader, progress=progress), out)
    if verbose:
        if rows:
            print(format_console(rows))
        if summary.get("n_failed"):
            print(f"{summary['n_failed']} of {summary['n_expected']} frames failed and are left out of the means "
                  f"(reasons under 'failed' in {SUMMARY_FILE}; first: index {summary['failed'][0]['index']}, "
                  f"{summary['failed'][0]['error']})")
        if summary.get("paper_coverage"):
            print(f"NOT COMPARABLE with the published numbers: this run covers {summary['paper_coverage']}")
        if not summary["complete"]:
            print(f"{summary['n_missing']} of {summary['n_expected']} frames are not recorded yet "
                  f"(first missing indices: {summary['missing_indices'][:10]})")
    return summary


# ----------------------------------------------------------------------------------------------
# The figures of a run
# ----------------------------------------------------------------------------------------------

def _figure(width: float, height: float):
    figure = Figure(figsize=(width, height), dpi=90, layout="constrained")
    FigureCanvasAgg(figure)
    return figure


def plot_f_histograms(records, path, title: str = "per-frame F") -> Path:
    """Histograms of the per-frame overlap F and boundary F (evaluated frames only).

    Parameters
    ----------
    records : list of dict
        The run's frame records; those with ``metrics`` None (failed frames) are left out.
    path : str or pathlib.Path
        The image file to write.
    title : str, default "per-frame F"
        The figure's title (the frame count is appended).

    Returns
    -------
    pathlib.Path
        The written file.
    """
    figure = _figure(8, 3.2)
    evaluated = [r for r in records if r.get("metrics") is not None]
    bins = np.linspace(0, 1, 21)
    for col, (key, name) in enumerate((("overlap_f", "Overlap F"), ("boundary_f", "Boundary F"))):
        ax = figure.add_subplot(1, 2, col + 1)
        values = [r["metrics"][key] for r in evaluated]
        ax.hist(values, bins=bins, color="C0" if col == 0 else "C1", edgecolor="white")
        if values:
            ax.axvline(float(np.mean(values)), color="k", lw=1, ls="--", label=f"mean {np.mean(values):.3f}")
            ax.legend(loc="upper left")
        ax.set(xlabel=name, ylabel="frames", xlim=(0, 1))
    figure.suptitle(f"{title} ({len(evaluated)} frames)", fontsize=9)
    return save_png(figure, path)


def plot_worst_frames(records, reader, run_dirs, path, k: int = 6, key: str = "overlap_f",
                      title: str = "worst frames") -> Path | None:
    """A gallery of the ``k`` frames with the lowest ``key``: RGB, ground truth, prediction.

    Parameters
    ----------
    records : list of dict
        The run's frame records (only evaluated ones are considered).
    reader : DatasetReader
        The run's dataset, to load each frame's RGB and ground truth.
    run_dirs : sequence of str or pathlib.Path
        The run folder(s); a record without ``run_dir`` reads its prediction from the first.
    path : str or pathlib.Path
        The image file to write.
    k : int, default 6
        The number of frames shown.
    key : str, default "overlap_f"
        The metric the frames are ranked by (ties: lower index first).
    title : str, default "worst frames"
        The figure's title.

    Returns
    -------
    pathlib.Path or None
        The written file; None (nothing written) when no frame was evaluated.
    """
    evaluated = sorted((r for r in records if r.get("metrics") is not None),
                       key=lambda r: (r["metrics"][key], r["index"]))[:k]
    if not evaluated:
        return None
    figure = _figure(9, 2.6 * len(evaluated))
    for row, record in enumerate(evaluated):
        scene = reader[record["index"]]
        folder = Path(record.get("run_dir", run_dirs[0]))
        prediction = read_label_png(folder / record["prediction"])
        panels = (("RGB", scene.rgb), ("ground truth", label_image(scene.labels)),
                  (f"prediction ({key} {record['metrics'][key]:.3f})", label_image(prediction)))
        for col, (name, image) in enumerate(panels):
            ax = figure.add_subplot(len(evaluated), 3, 3 * row + col + 1)
            ax.imshow(image)
            ax.set_axis_off()
            ax.set_title(f"{record['frame_id']}: {name}" if col == 0 else name, fontsize=8)
    figure.suptitle(title, fontsize=9)
    return save_png(figure, path)


# ----------------------------------------------------------------------------------------------
# Merging the shards of one run
# ----------------------------------------------------------------------------------------------

def _write_merged_log(out: Path, info: dict, records, summary: dict) -> list[dict]:
    """frames.jsonl (every shard's records by index) and merge.json of a merge folder; returns the records."""
    merged = sorted(records, key=lambda r: r["index"])
    FrameLog(out / FRAMES_FILE).rewrite(merged)
    atomic_write_json(out / "merge.json", {k: info.get(k) for k in ("identity", "dataset_size", "limit", "backend",
                                                                     "is_standin")}
                      | {k: summary[k] for k in ("shards", "run_dirs", "software_notes")})
    return merged


def merge_runs(run_dirs, out=None, plots: bool = True, verbose: bool = True, reader=None,
               taus=None, progress: bool = True) -> dict:
    """Combine the shards ``run_dirs`` of one run into one summary (written to ``out`` if given).

    Refuses (ValueError naming the problem) when the configurations disagree, a shard is
    missing or given twice, a frame is recorded twice, or a frame of the dataset (as recorded
    in run.json: its size and limit) is missing from every shard. Shards made by different
    package versions or code (:func:`.run_checks.software_notes`) are merged with a warning, and
    the notes are kept in the summary and merge.json.

    Parameters
    ----------
    run_dirs : iterable of path
        The shard folders of one run.
    out : path or None
        The merge folder (frames.jsonl, merge.json, summary, plots); None: only print the row.
    plots, verbose, progress : bool
        The plots; printing; the tau sweep's progress bar.
    reader : DatasetReader or None
        The dataset, for the gallery and the sweep (reopened from run.json when omitted).
    taus : str or sequence of float or None
        With ``out``: also the Fig. 9 sweep over all shards at these taus.

    Returns
    -------
    dict
        The merged summary.
    """
    run_dirs = [Path(d) for d in run_dirs]
    taus = None if taus is None else parse_taus(taus)  # a bad sweep fails before anything is merged
    if out is not None:
        _check_outside_inputs(Path(out), run_dirs)
    info, records, runs = load_runs(run_dirs)
    summary = summarize_records(records, expected_indices(info), info)
    if not summary["complete"]:
        raise ValueError(f"{summary['n_missing']} of {summary['n_expected']} frames are missing from every shard "
                         f"(indices {summary['missing_indices'][:20]}{' ...' if summary['n_missing'] > 20 else ''}); "
                         "resume the shard(s) that should hold them")
    summary.update(shards=sorted(list(i["shard"]) for _, i, _ in runs), run_dirs=[str(f) for f, _, _ in runs],
                   software_notes=software_notes(runs))
    if summary["software_notes"]:
        warnings.warn("the merged shards were not all made by the same software:\n  "
                      + "\n  ".join(summary["software_notes"]), UserWarning, stacklevel=2)
    if out is None:
        if verbose:
            print(format_console([row_from_summary(summary)]))
        return summary
    out = Path(out)
    with run_lock(out):  # made here (a file or a read-only folder refused in one sentence), one merge at a time
        merged = _write_merged_log(out, info, records, summary)
        if plots and reader is None and summary["n_evaluated"]:
            reader = reopen_dataset(info)
        write_outputs(out, summary, merged, plots, reader=reader, run_dirs=[f for f, _, _ in runs], verbose=verbose,
                      taus=taus, progress=progress)
    return summary


def _check_outside_inputs(out: Path, run_dirs) -> None:
    """Refuse a merge folder that is one of the input run folders or lies inside one (it would overwrite its log)."""
    target = out.expanduser().resolve()
    for folder in run_dirs:
        source = folder.expanduser().resolve()
        if target == source or source in target.parents:
            raise ValueError(f"--out {out}: is {'' if target == source else 'inside '}the input run folder {folder}; "
                             "merging there would overwrite that shard's frames.jsonl and summary, so choose a "
                             f"folder outside the inputs (e.g. {source.parent / 'merged'})")
