"""Checks of a run folder before it is continued, and what is repaired or refused.

:mod:`.records` stores a run (``run.json``, the per-frame log, the label PNGs); this module
decides whether a command may continue the run a folder holds: the same identity and shard
(:func:`check_run_json`, :func:`identity_differences`), records that belong to it
(:func:`check_records`), the same package versions and code (:func:`check_same_software`),
a ``limit`` that does not shrink (:func:`check_limit`), a lost
``run.json`` recreated only when the records fit (:func:`check_stored`), and records whose
PNGs were deleted moved aside so that their frames are redone (:func:`drop_records_without_files`).
"""
from __future__ import annotations

import functools
import hashlib
import json
import platform
import sys
import time
from pathlib import Path

from ..constants import KIT_VERSION
from .. import paths
from . import records as record_store
from .records import FRAMES_FILE, FrameLog, RUN_FILE, dumps, missing_files, read_json, unique_records, write_errors
class RunMismatchError(ValueError):
    """A run folder holds a run of another identity (method, configuration, dataset, root, shard)."""


#: Records whose PNG files were deleted are moved here when their frames are redone.
DROPPED_FILE = "frames.dropped.jsonl"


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


def check_limit(stored_limit, limit, size: int, out) -> None:
    """A changed ``limit`` may extend a run, never shrink it (a later merge would cover fewer frames).

    Parameters
    ----------
    stored_limit, limit : int or None
        The limit in run.json and the one of this command (None: the whole dataset).
    size : int
        The dataset's number of frames.
    out : path
        The run folder (named in the error).
    """
    old = size if stored_limit is None else min(size, int(stored_limit))
    new = size if limit is None else min(size, int(limit))
    if new < old:
        raise RunMismatchError(f"{out}: this run covers the first {old} frames ({limit_text(stored_limit)}) and "
                               f"{limit_text(limit)} would shrink it to {new}; repeat {limit_text(stored_limit)} "
                               "(a larger --limit extends the run), or use another --out")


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
    outside = [r for r in records if r["index"] not in frame_ids]
    if outside:
        raise RunMismatchError(f"{log_path}: {len(outside)} record(s) (e.g. frame {outside[0]['frame_id']!r}, index "
                               f"{outside[0]['index']}) are not among the {len(frame_ids)} frames this run covers "
                               "(copied in from another run or dataset?); delete their lines, then run the same "
                               "command again")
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
    package = paths.PACKAGE_DIR  # read at call time: the tests point it at a copy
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


def check_run_json(stored: dict, identity: dict, shard, out: Path) -> None:
    """RunMismatchError unless run.json holds this run's identity and shard.

    Parameters
    ----------
    stored : dict
        The content of run.json.
    identity : dict
        This command's identity.
    shard : (int, int)
        This command's (shard, num_shards).
    out : pathlib.Path
        The run folder (named in the error, which lists the differences).
    """
    diffs = identity_differences(stored["identity"], identity)
    if diffs:
        raise RunMismatchError(f"{out}: this folder holds a different run; refusing to mix results. "
                               "Differences:\n  " + "\n  ".join(diffs)
                               + "\nUse another --out, or repeat the stored settings.")
    if tuple(stored["shard"]) != tuple(shard):
        raise RunMismatchError(f"{out}: this folder holds shard {stored['shard'][0]}/{stored['shard'][1]}, "
                               f"not {shard[0]}/{shard[1]}; give each shard its own folder")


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
    identity : dict
        This command's identity.
    shard : (int, int)
        This command's (shard, num_shards).
    size : int
        The dataset's number of frames now.
    limit : int or None
        This command's frame limit.
    indices : iterable of int
        The frame indices this command covers.

    Returns
    -------
    dict or None
        The stored run.json, or None when it is missing (a warning is printed when records exist).

    Raises
    ------
    RunMismatchError
        If the stored run differs from this command, or records lie outside it.
    """
    run_path = out / RUN_FILE
    if run_path.exists():
        stored = read_run_json(run_path)
        check_run_json(stored, identity, shard, out)
        if int(stored["dataset_size"]) != size:
            raise RunMismatchError(f"{out}: the dataset had {stored['dataset_size']} frames when this run "
                                   f"started and has {size} now; the dataset changed, start a new run")
        check_limit(stored.get("limit"), limit, size, out)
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


def load_log(log: FrameLog, verbose: bool = True) -> list[dict]:
    """The records of ``log``: a torn last line repaired, damaged lines refused, exact repeats dropped.

    Parameters
    ----------
    log : FrameLog
        The frame log (rewritten when repeats are dropped).
    verbose : bool, default True
        Print a line when a torn last line was removed.

    Returns
    -------
    list of dict
        One record per frame.
    """
    records, torn = log.load(repair=True)
    if torn and verbose:
        print(f"{log.path}: the last line was torn (interrupted write); it was removed and its frame is redone")
    records, repeated = unique_records(records, log.path)
    if repeated:
        log.rewrite(records)
        print(f"{log.path}: {repeated} repeated record line(s) removed (one record per frame is kept)")
    return records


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
    with write_errors(out / DROPPED_FILE), open(out / DROPPED_FILE, "ab") as handle:
        record_store._write_durably(handle,  # looked up here, so tests can simulate a full disk
                                    "".join(dumps(r) + "\n" for r in lost).encode())
    kept = [r for r in records if not missing_files([r], out)]
    log.rewrite(kept)
    print(f"{out}: {len(lost)} recorded frame(s) lost their PNG files (e.g. {missing_files(lost, out)[0]}); they "
          f"are computed again (the old records are kept in {DROPPED_FILE})")
    return kept


def failed_record(index: int, frame_id: str, exc: BaseException, identity: dict, session: str,
                  is_standin: bool, timings: dict) -> dict:
    """The record of a frame that raised under ``on_error="skip"``: no prediction, the reason kept.

    Parameters
    ----------
    index : int
        The frame's index.
    frame_id : str
        The frame's id.
    exc : BaseException
        What the frame raised (its text is cut to 500 characters).
    identity : dict
        The run's identity (``method``, ``identity_hash``, ``config_hash``).
    session : str
        The session that ran the frame.
    is_standin : bool
        Whether the run uses the stand-in models.
    timings : dict
        The stage timings measured before the error.

    Returns
    -------
    dict
        The record, with ``failed=True`` and ``prediction`` / ``metrics`` None.
    """
    reason = f"{type(exc).__name__}: {exc}"
    return {"frame_id": frame_id, "index": int(index), "name": str(frame_id), "method": identity["method"],
            "identity_hash": identity["identity_hash"], "config_hash": identity["config_hash"],
            "is_standin": bool(is_standin), "session": session, "failed": True,
            "error": reason if len(reason) <= 500 else reason[:497] + "...", "prediction": None,
            "metrics": None, "counts": {}, "timings": timings, "time": time.time()}
