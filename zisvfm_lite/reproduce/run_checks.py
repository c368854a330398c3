"""Checks of a run folder before it is continued, and what is repaired or refused.

:mod:`.records` stores a run (``run.json``, the per-frame log, the label PNGs); this module
decides whether a command may continue the run a folder holds: the same identity, shard, dataset
size and a ``limit`` that does not shrink, or a lost ``run.json`` recreated only when the records
fit (:func:`check_stored`, :func:`identity_differences`), records that belong to it
(:func:`check_records`), the same package versions and code (:func:`check_same_software`); the
runner moves records whose PNGs were deleted aside (:func:`.runner.drop_records_without_files`).
It also reads the shards of one run back, cross-checked (:func:`load_runs`), for the merge and
the tau sweep, and says which frames a shard covers (:func:`frame_indices`).
"""
from __future__ import annotations

import functools
import hashlib
import json
import platform
import sys
from collections import Counter
from pathlib import Path

from .. import constants
from ..constants import KIT_VERSION
from ..scenes.datasets import open_dataset
from .records import FRAMES_FILE, FrameLog, RUN_FILE, dumps, missing_files, read_json


class RunMismatchError(ValueError):
    """A run folder holds a run of another identity (method, configuration, dataset, root, shard)."""


def limit_text(limit) -> str:
    """How a ``limit`` reads on the command line ("--limit 3" or "no --limit").

    Parameters
    ----------
    limit : int or None
        The frame limit (None: none).

    Returns
    -------
    str
        The text.
    """
    return "no --limit" if limit is None else f"--limit {limit}"


def _refuse_outside(records, covered, log_path, what: str, then: str, error=ValueError) -> None:
    """``error`` naming the log and the first record whose index is not ``covered``: they are ``what``."""
    outside = [r for r in records if r["index"] not in covered]
    if outside:
        raise error(f"{log_path}: {len(outside)} record(s) (e.g. frame {outside[0]['frame_id']!r}, index "
                    f"{outside[0]['index']}) are {what}; delete their lines, then {then}")


def check_records(records: list[dict], identity: dict, frame_ids: dict, log_path, out) -> None:
    """RunMismatchError when recorded frames belong to another run, or their ids moved to other indices.

    Parameters
    ----------
    records : list of dict
        The recorded frames.
    identity : dict
        This run's identity (with ``identity_hash``).
    frame_ids : dict of int to str
        The dataset's frame id at each index of this run.
    log_path : str or pathlib.Path
        The frame log (named in the error).
    out : str or pathlib.Path
        The run folder (named in the error).
    """
    foreign = [r for r in records if r.get("identity_hash") != identity["identity_hash"]]
    if foreign:
        raise RunMismatchError(f"{log_path}: {len(foreign)} records belong to another run "
                               f"(identity {foreign[0].get('identity_hash')})")
    _refuse_outside(records, frame_ids, log_path, f"not among the {len(frame_ids)} frames this run covers (copied "
                    "in from another run or dataset?)", "run the same command again", RunMismatchError)
    moved = [r["frame_id"] for r in records if frame_ids[r["index"]] != r["frame_id"]]
    if moved:
        raise RunMismatchError(f"{out}: frame ids no longer match their indices (e.g. {moved[0]!r}); the "
                               "dataset changed, start a new run")


#: What pins a run to its data: the dataset root the reader opened and a digest of its frame list
#: (compared only when both identities hold them: runs stored before they existed resume).
DATA_KEYS = ("data_root", "frames_digest")


def identity_differences(stored: dict, current: dict) -> list[str]:
    """Human-readable differences between two identities ("config.tau: 0.47 (stored) vs 0.5 (now)").

    Parameters
    ----------
    stored : dict
        The identity in run.json.
    current : dict
        The identity of this command.

    Returns
    -------
    list of str
        One line per differing ``method`` / ``dataset`` / ``root`` / :data:`DATA_KEYS` / ``config`` entry (or the
        ``config_hash`` alone when nothing else differs); empty when they agree.
    """
    diffs = []
    for key in ("method", "dataset", "root", *DATA_KEYS):
        if key in DATA_KEYS and not (key in stored and key in current):  # runs stored before they existed
            continue
        if stored.get(key) != current.get(key):
            diffs.append(f"{key}: {stored.get(key)!r} (stored) vs {current.get(key)!r} (now)")
    old, new = (x.get("config", {}) for x in (stored, current))
    for key in sorted(set(old) | set(new)):
        if json.loads(dumps(old.get(key))) != json.loads(dumps(new.get(key))):
            diffs.append(f"config.{key}: {old.get(key, '<absent>')!r} (stored) vs {new.get(key, '<absent>')!r} (now)")
    if not diffs and stored.get("config_hash") != current.get("config_hash"):
        diffs.append(f"config_hash: {stored.get('config_hash')} (stored) vs {current.get('config_hash')} (now)")
    return diffs


#: Distributions whose versions go into run.json.
VERSIONED_PACKAGES = ("zisvfm-lite", "numpy", "scipy", "scikit-image", "opencv-python-headless", "torch",
                      "torchvision", "timm", "segment-anything", "matplotlib", "tqdm")


def package_versions() -> dict:
    """Python, platform and the versions of the packages that can change a result.

    Returns
    -------
    dict of str to str or None
        ``python``, ``platform`` and one entry per :data:`VERSIONED_PACKAGES` (None when not
        installed; zisvfm-lite from a checkout is marked "(not installed)").
    """
    from importlib import metadata

    versions = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    if versions["zisvfm-lite"] is None:  # running from a checkout that is not installed
        versions["zisvfm-lite"] = f"{KIT_VERSION} (not installed)"
    return versions


@functools.lru_cache(maxsize=1)
def code_digest() -> str:
    """A fingerprint of the installed ``zisvfm_lite`` source: SHA-256 of every ``.py`` file's
    path (relative, POSIX) and bytes, in sorted order, first 16 hex digits.

    The package version does not change between commits of a checkout, but the stand-ins'
    numbers do; a resumed run compares this digest so that frames made by two versions of
    the code are not mixed silently (:func:`software_differences`).

    Returns
    -------
    str
        16 hexadecimal digits.
    """
    package = constants.PACKAGE_DIR  # read at call time: the tests point it at a copy
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()[:16]


#: run.json entries that may differ between the sessions of one run: the machine may change
#: (results must not depend on it), the package versions and the code may not.
MACHINE_KEYS = ("platform",)


def software_differences(stored: dict, versions: dict, digest: str) -> list[str]:
    """What differs between the software that made a run's stored frames and this command's.

    Compares run.json's ``versions`` (package versions, Python; not the platform,
    :data:`MACHINE_KEYS`) and ``code_digest`` (:func:`code_digest`; absent in
    runs stored before it existed, then not compared).

    Parameters
    ----------
    stored : dict
        The content of run.json.
    versions : dict
        This command's :func:`package_versions`.
    digest : str or None
        This command's code digest (None: not compared).

    Returns
    -------
    list of str
        One line per differing entry; empty when they agree.
    """
    old = stored.get("versions") or {}
    diffs = [f"{key}: {old.get(key)!r} (stored) vs {versions.get(key)!r} (now)"
             for key in sorted(set(old) | set(versions))
             if key not in MACHINE_KEYS and old.get(key) != versions.get(key)]
    if None not in (stored.get("code_digest"), digest) and stored["code_digest"] != digest:
        diffs.append(f"zisvfm_lite source (code_digest): {stored['code_digest']} (stored) vs {digest} (now)")
    return diffs


def check_same_software(stored: dict | None, versions: dict, digest: str, out: Path, allow_change: bool) -> list[str]:
    """RunMismatchError when a run would be continued by other software, unless ``allow_change``.

    Parameters
    ----------
    stored : dict or None
        The content of run.json (None: a new run, nothing to compare).
    versions, digest
        This command's package versions and code digest.
    out : pathlib.Path
        The run folder (named in the error).
    allow_change : bool
        Continue anyway (the differences are returned, to be recorded in the session).

    Returns
    -------
    list of str
        The differences (empty when the software is the same).
    """
    diffs = [] if stored is None else software_differences(stored, versions, digest)
    if diffs and not allow_change:
        raise RunMismatchError(f"{out}: the stored frames were made by other software; continuing would mix "
                               "frames of two versions in one run. Differences:\n  " + "\n  ".join(diffs)
                               + "\nUse another --out for a new run, or pass --allow-software-change to add "
                               "frames anyway (run.json then records the change in this session's entry).")
    return diffs


#: What run.json must hold to be continued or merged (``identity`` with the entries listed).
RUN_JSON_KEYS = {"identity": dict, "shard": list, "dataset_size": int}
IDENTITY_KEYS = ("method", "config", "config_hash", "dataset", "root", "identity_hash")


def read_run_json(path) -> dict:
    """A run folder's run.json, checked: JSON with the entries the runner and the merge read.

    Parameters
    ----------
    path : str or pathlib.Path
        The run.json file.

    Returns
    -------
    dict
        Its content.

    Raises
    ------
    ValueError
        One sentence naming the file, what is wrong and the fix (restore it, or delete it so
        that the same command recreates it from the recorded frames).
    """
    path = Path(path)
    fix = (f"restore it from a backup, or delete it and run the same command again (it is then recreated from "
           f"the command, once the frames in {FRAMES_FILE} are checked to fit)")
    try:
        stored = read_json(path)
    except ValueError as exc:
        raise ValueError(f"{exc}; {fix}" if path.is_file() else str(exc)) from None
    wrong = [k for k, t in RUN_JSON_KEYS.items() if not isinstance(stored, dict) or not isinstance(stored.get(k), t)]
    if not wrong:
        wrong = [f"identity.{k}" for k in IDENTITY_KEYS if k not in stored["identity"]]
        wrong += [] if len(stored["shard"]) == 2 and all(type(i) is int for i in stored["shard"]) else ["shard"]
    if wrong:
        raise ValueError(f"{path}: {', '.join(wrong)} missing or of the wrong type (damaged?); {fix}")
    return stored


def check_stored(out: Path, records, identity, shard, size, limit, indices):
    """run.json against this command; a lost run.json is recreated only when the records fit this run.

    Parameters
    ----------
    out : pathlib.Path
        The run folder.
    records : list of dict
        The frames already recorded.
    identity, shard, size, limit, indices
        This command's identity, (shard, num_shards), dataset size, frame limit and frame indices.

    Returns
    -------
    dict or None
        The stored run.json, or None when it is missing (a warning is printed when records exist);
        RunMismatchError when it differs from this command, or records lie outside it.
    """
    run_path = out / RUN_FILE
    if run_path.exists():
        stored = read_run_json(run_path)
        diffs = identity_differences(stored["identity"], identity)
        if diffs:
            raise RunMismatchError(f"{out}: this folder holds a different run; refusing to mix results. "
                                   "Differences:\n  " + "\n  ".join(diffs)
                                   + "\nUse another --out, or repeat the stored settings.")
        if tuple(stored["shard"]) != tuple(shard):
            raise RunMismatchError(f"{out}: this folder holds shard {stored['shard'][0]}/{stored['shard'][1]}, "
                                   f"not {shard[0]}/{shard[1]}; give each shard its own folder")
        if int(stored["dataset_size"]) != size:
            raise RunMismatchError(f"{out}: the dataset had {stored['dataset_size']} frames when this run "
                                   f"started and has {size} now; the dataset changed, start a new run")
        # a changed limit may extend a run, never shrink it (a later merge would cover fewer frames)
        old = size if stored.get("limit") is None else min(size, int(stored["limit"]))
        new = size if limit is None else min(size, int(limit))
        if new < old:
            raise RunMismatchError(f"{out}: this run covers the first {old} frames ({limit_text(stored.get('limit'))}) "
                                   f"and {limit_text(limit)} would shrink it to {new}; repeat "
                                   f"{limit_text(stored.get('limit'))} (a larger --limit extends the run), or use "
                                   "another --out")
        return stored
    if records:
        outside = sorted({r["index"] for r in records} - set(indices))
        if outside:
            raise RunMismatchError(f"{run_path} is missing (deleted?) and {len(outside)} recorded frame(s) (e.g. index "
                                   f"{outside[0]}) lie outside shard {shard[0]}/{shard[1]} with "
                                   f"{limit_text(limit)}; restore {RUN_FILE}, or repeat the original --shard "
                                   "and --limit")
        print(f"warning: {run_path} is missing (deleted?); it is recreated from this command, and the "
              f"{len(records)} records already in {FRAMES_FILE} were checked to belong to this run")
    return None


# ----------------------------------------------------------------------------------------------
# Which frames a shard covers, and reading the shards of one run back (cross-checked)
# ----------------------------------------------------------------------------------------------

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
    records = FrameLog(folder / FRAMES_FILE).frames()
    shard = tuple(info["shard"])
    covered = set(frame_indices(int(info["dataset_size"]), info.get("limit"), shard))
    _refuse_outside(records, covered, folder / FRAMES_FILE, f"not frames of shard {shard[0]}/{shard[1]} of this run "
                    f"({info['dataset_size']} frames, {limit_text(info.get('limit'))})", "merge again")
    return folder, info, records


def _first_vs_this(diffs: list[str]) -> list[str]:
    """Differences worded for two shards (the first folder against this one) instead of stored against now."""
    return [d.replace("(stored)", "(first)").replace("(now)", "(this)") for d in diffs]


def _check_runs_agree(runs) -> int:
    """Refuse runs of different identities, sizes, limits, models or shard counts; returns the count N."""
    first_dir, first, _ = runs[0]
    problems = []
    for folder, info, _ in runs[1:]:
        diffs = identity_differences(first["identity"], info["identity"])
        if diffs:
            problems.append(f"{folder} differs from {first_dir}: " + "; ".join(_first_vs_this(diffs)))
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
        notes += [f"{folder} vs {first_dir}: {d}" for d in _first_vs_this(
            software_differences(first, info.get("versions") or {}, info.get("code_digest")))]
    return notes + [f"{folder}: session {session.get('session')} continued with other software: {d}"
                    for folder, info, _ in runs for session in info.get("sessions", [])
                    for d in session.get("software_changes", [])]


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
    all_records = [dict(record, run_dir=str(folder)) for folder, _, records in runs for record in records]
    where = {}
    for record in all_records:
        where.setdefault(record["frame_id"], []).append(f"{record['run_dir']} (index {record['index']})")
    duplicates = [f"{key!r} in {' and '.join(places)}" for key, places in where.items() if len(places) > 1]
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
