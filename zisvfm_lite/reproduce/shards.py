"""Which frames a shard covers, and reading the shards of one run back (cross-checked).

Shared by the runner (:mod:`.runner`: runs and merges) and the tau sweep (:mod:`.sweep`:
recomputes Fig. 9 from stored scores), which both import it; it imports neither.
"""
from __future__ import annotations

from collections import Counter
from pathlib import Path

from ..scenes.datasets import open_dataset
from .records import FRAMES_FILE, FrameLog, RUN_FILE, missing_files, unique_records
from .run_checks import RunMismatchError, identity_differences, limit_text, read_run_json, software_differences


def frame_indices(size: int, limit: int | None, shard: tuple[int, int]) -> list[int]:
    """The frames one shard covers: the first ``limit`` frames, then every n-th from the i-th.

    Parameters
    ----------
    size : int
        The number of frames of the dataset.
    limit : int or None
        Only the first ``limit`` frames (before sharding).
    shard : (int, int)
        (i, n): this shard takes frames i, i + n, i + 2n, ...

    Returns
    -------
    list of int
        The frame indices, ascending.
    """
    if limit is not None and (isinstance(limit, bool) or int(limit) != limit or limit < 0):
        raise ValueError(f"limit: expected a whole number >= 0 or None, got {limit!r}")
    count = size if limit is None else min(size, int(limit))
    i, n = shard
    return list(range(i, count, n))


def expected_indices(info: dict) -> list[int]:
    """Every frame index the whole run (all shards) must cover.

    Parameters
    ----------
    info : dict
        A run's ``run.json``.

    Returns
    -------
    list of int
        The indices of all shards together.
    """
    return frame_indices(int(info["dataset_size"]), info.get("limit"), (0, 1))


def _read_run_folder(folder: Path) -> tuple[Path, dict, list]:
    """(folder, run.json, its records, each frame once), warning about torn or repeated lines."""
    if not (folder / RUN_FILE).exists():
        raise FileNotFoundError(f"{folder}: no {RUN_FILE}; not a run folder")
    info = read_run_json(folder / RUN_FILE)
    records, torn = FrameLog(folder / FRAMES_FILE).load(repair=False)
    shard = tuple(info["shard"])
    covered = set(frame_indices(int(info["dataset_size"]), info.get("limit"), shard))
    outside = [r for r in records if r["index"] not in covered]
    if outside:
        raise ValueError(f"{folder / FRAMES_FILE}: {len(outside)} record(s) (e.g. frame {outside[0]['frame_id']!r}, "
                         f"index {outside[0]['index']}) are not frames of shard {shard[0]}/{shard[1]} of this run "
                         f"({info['dataset_size']} frames, {limit_text(info.get('limit'))}); delete their lines, "
                         "then merge again")
    if torn:
        print(f"warning: {folder / FRAMES_FILE} ends with a torn line (an interrupted run); that frame "
              "counts as missing until the run is resumed")
    records, repeated = unique_records(records, folder / FRAMES_FILE)
    if repeated:
        print(f"warning: {folder / FRAMES_FILE} repeats {repeated} record line(s); each frame is counted once")
    return folder, info, records


def _check_runs_agree(runs) -> int:
    """Refuse runs of different identities, sizes, limits, models or shard counts; returns the count N."""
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
    return counts.pop()


def software_notes(runs) -> list[str]:
    """Where the shards of a run were made by different software (package versions, code), and
    the sessions that continued a shard with other software (``--allow-software-change``).

    Shards run on different machines of a cluster may differ in platform (not compared); a
    merge with notes goes on, prints them as a warning and keeps them in merge.json.

    Parameters
    ----------
    runs : list of (folder, run.json, records)
        As :func:`load_runs` reads them.

    Returns
    -------
    list of str
        One line per difference; empty when every shard had the same software.
    """
    first_dir, first, _ = runs[0]
    notes = []
    for folder, info, _ in runs[1:]:
        notes += [f"{folder} vs {first_dir}: " + d.replace("(stored)", "(first)").replace("(now)", "(this)")
                  for d in software_differences(first, info.get("versions") or {}, info.get("code_digest"))]
    for folder, info, _ in runs:
        for session in info.get("sessions", []):
            notes += [f"{folder}: session {session.get('session')} continued with other software: {d}"
                      for d in session.get("software_changes", [])]
    return notes


def _check_shard_set(runs, n: int) -> None:
    """Every shard i/N present exactly once."""
    seen = Counter(tuple(info["shard"])[0] for _, info, _ in runs)
    twice = sorted(i for i, c in seen.items() if c > 1)
    absent = sorted(set(range(n)) - set(seen))
    if twice:
        raise ValueError(f"shard(s) {', '.join(f'{i}/{n}' for i in twice)} given more than once: "
                         + ", ".join(str(f) for f, info, _ in runs if info["shard"][0] in twice))
    if absent:
        raise ValueError(f"missing shard(s) {', '.join(f'{i}/{n}' for i in absent)} of {n}")


def _collect_records(runs) -> list[dict]:
    """All records with a ``run_dir`` field; refuses a frame recorded twice or a missing PNG."""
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
    for folder, _, records in runs:
        lost = missing_files(records, folder)
        if lost:
            raise FileNotFoundError(f"{folder}: {len(lost)} recorded PNG file(s) are missing (e.g. {lost[0]}); run "
                                    "that shard's command again to recompute those frames, then merge")
    return all_records


def load_runs(run_dirs) -> tuple[dict, list[dict], list[tuple[Path, dict, list]]]:
    """Read and cross-check run folders that should be shards of one run.

    Checks that every folder holds the same identity (method, configuration, dataset, root),
    the same dataset size, limit and models, that the shards are i/N for one N with every i
    present exactly once, and that no frame is recorded twice.

    Parameters
    ----------
    run_dirs : iterable of path
        The shard folders (or one run folder).

    Returns
    -------
    tuple
        (run info of the first, all records with a ``run_dir`` field, [(folder, info, records)]).
    """
    run_dirs = [Path(d) for d in run_dirs]
    if not run_dirs:
        raise ValueError("run_dirs: expected at least one run folder")
    runs = [_read_run_folder(folder) for folder in run_dirs]
    _check_shard_set(runs, _check_runs_agree(runs))
    return runs[0][1], _collect_records(runs), runs


def reopen_dataset(info: dict):
    """Open the dataset a run was made on.

    Parameters
    ----------
    info : dict
        A run's ``run.json`` (its ``identity`` names the dataset and root).

    Returns
    -------
    DatasetReader or None
        None, with a note, when the dataset is not reachable (it may live elsewhere now).
    """
    identity = info["identity"]
    try:
        return open_dataset(identity["dataset"], identity["root"])
    except Exception as exc:  # the dataset may live elsewhere now; only the gallery needs it
        print(f"note: dataset {identity['dataset']} at {identity['root']} could not be opened ({exc}); "
              "the gallery of worst frames is skipped")
        return None
