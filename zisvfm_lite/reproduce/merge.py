"""Merging the shards of one run (:func:`merge_runs`): every frame exactly once, one summary."""
from __future__ import annotations

import warnings
from pathlib import Path

from .records import atomic_write_bytes, atomic_write_json, dumps, run_lock
from .shards import expected_indices, load_runs, reopen_dataset, software_notes
from .summary import summarize_records, write_outputs
from .sweep import parse_taus, save_tau_sweep, tau_sweep
from .tables import format_console, row_from_summary


def _write_merged_log(out: Path, info: dict, records, summary: dict) -> list[dict]:
    """frames.jsonl (every shard's records by index) and merge.json of a merge folder; returns the records."""
    merged = sorted(records, key=lambda r: r["index"])
    atomic_write_bytes(out / "frames.jsonl", "".join(dumps(r) + "\n" for r in merged).encode())
    atomic_write_json(out / "merge.json", {"identity": info["identity"], "dataset_size": info["dataset_size"],
                                            "limit": info.get("limit"), "backend": info.get("backend"),
                                            "is_standin": info.get("is_standin"),
                                            "shards": summary["shards"], "run_dirs": summary["run_dirs"],
                                            "software_notes": summary["software_notes"]})
    return merged


def merge_runs(run_dirs, out=None, plots: bool = True, verbose: bool = True, reader=None,
               taus=None, progress: bool = True) -> dict:
    """Combine the shards ``run_dirs`` of one run into one summary (written to ``out`` if given).

    Refuses (ValueError naming the problem) when the configurations disagree, a shard is
    missing or given twice, a frame is recorded twice, or a frame of the dataset (as recorded
    in run.json: its size and limit) is missing from every shard. Shards made by different
    package versions or code (:func:`.shards.software_notes`) are merged with a warning, and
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
    expected = expected_indices(info)
    missing = sorted(set(expected) - {r["index"] for r in records})
    if missing:
        raise ValueError(f"{len(missing)} of {len(expected)} frames are missing from every shard (indices "
                         f"{missing[:20]}{' ...' if len(missing) > 20 else ''}); resume the shard(s) that "
                         "should hold them")
    summary = summarize_records(records, expected, info)
    summary["shards"] = sorted(list(i["shard"]) for _, i, _ in runs)
    summary["run_dirs"] = [str(f) for f, _, _ in runs]
    summary["software_notes"] = software_notes(runs)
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
        write_outputs(out, summary, merged, plots, reader=reader, run_dirs=[f for f, _, _ in runs], verbose=verbose)
        if taus is not None:
            save_tau_sweep(tau_sweep([f for f, _, _ in runs], taus, reader=reader, progress=progress), out)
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
