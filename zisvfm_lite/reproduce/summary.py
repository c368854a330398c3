"""A run's figures: the summary of its records (or a merge's), written as JSON, tables and plots.

Used by the runner (:mod:`.runner`) for one run folder and for a merge of shards.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np

from ..evaluation import METRIC_KEYS, summarize
from ..scenes.datasets import paper_coverage
from .plots import plot_f_histograms, plot_worst_frames
from .records import SUMMARY_FILE, atomic_write_json
from .tables import STANDIN_NOTE, format_console, method_label, row_from_summary, write_tables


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
                  verbose: bool = True) -> dict:
    """Write summary.json, summary.{csv,md,tex} and (optionally) the plots; print the table.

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

    Returns
    -------
    dict
        ``summary``.
    """
    atomic_write_json(out / SUMMARY_FILE, summary)
    rows = [row_from_summary(summary)] if summary["n_evaluated"] else []
    if rows:
        write_tables(rows, out / "summary")
    if plots and summary["n_evaluated"]:
        title = _plot_title(summary)
        plot_f_histograms(records, out / "f_histograms.png", title=title)
        if reader is not None:
            plot_worst_frames(records, reader, run_dirs or [out], out / "worst_frames.png", title=title)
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


def _plot_title(summary: dict) -> str:
    title = f"{method_label(summary['method'], summary['config'])} on {summary['dataset']}"
    if summary["is_standin"]:
        title += f"\n({STANDIN_NOTE})"
    return title
