"""Crash-safe storage of a reproduction run: ``run.json``, the per-frame JSONL log, label PNGs.

Layout of a run folder::

    run.json        identity (method, pipeline configuration, dataset, root), shard, dataset
                    size, package versions; written (atomically) before the first frame
    frames.jsonl    one JSON record per finished frame, appended, flushed and fsync'ed
    pred/           predicted label maps, one PNG per frame (0 = not an object)
    proposals/      ZISVFM only: the independent proposals of Algorithm 1 as a label map
                    (mask i -> label i + 1); with the per-mask background scores in the
                    record, stage 2's decision can be recomputed for any tau (Fig. 9)

The JSONL record is the commit point of a frame: its PNGs are written first (to a temporary
name, then ``os.replace``), so a run killed at any moment leaves either a complete record
whose files exist, or no record (the frame is redone). A kill during the append can leave a
torn last line; :meth:`FrameLog.load` detects it and truncates it before anything is
appended again.

What no kill can produce is refused or repaired with a message, never taken silently: a
damaged line (unparseable before the end, or a JSON object without the fields of a record,
such as ``{}``) is an error naming the line; a line repeated verbatim is kept once; two
different records of one frame are an error; a record whose PNG was deleted is moved to
``frames.dropped.jsonl`` and its frame redone; a missing ``run.json`` is recreated only when
the records fit the command; a shrinking ``limit`` is refused; a full disk raises
:class:`RunWriteError` (one sentence: make room, run the same command again).
"""
from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import platform
import re
import sys
import time
from pathlib import Path

import numpy as np

RUN_FILE = "run.json"
FRAMES_FILE = "frames.jsonl"
SUMMARY_FILE = "summary.json"
LOCK_FILE = ".lock"
PRED_DIR = "pred"
PROPOSALS_DIR = "proposals"

#: Distributions whose versions go into run.json.
VERSIONED_PACKAGES = ("zisvfm-lite", "numpy", "scipy", "scikit-image", "opencv-python-headless", "torch",
                      "torchvision", "timm", "segment-anything", "matplotlib", "tqdm")


def package_versions() -> dict:
    """Python, platform and the versions of the packages that can change a result."""
    from importlib import metadata

    versions = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in VERSIONED_PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    if versions["zisvfm-lite"] is None:  # running from a checkout that is not installed
        from .. import __version__

        versions["zisvfm-lite"] = f"{__version__} (not installed)"
    return versions


# ----------------------------------------------------------------------------------------------
# JSON without NaN (strict JSON: NaN is written as null)
# ----------------------------------------------------------------------------------------------

def jsonable(value):
    """Numpy scalars/arrays to Python, non-finite floats to None, recursively."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value) -> str:
    return json.dumps(jsonable(value), sort_keys=True, allow_nan=False)


# ----------------------------------------------------------------------------------------------
# Atomic files
# ----------------------------------------------------------------------------------------------

def _fsync_dir(folder: Path) -> None:
    """Make a rename durable (POSIX); a no-op where directories cannot be opened."""
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


class RunWriteError(RuntimeError):
    """A run file could not be written (disk full, quota, read-only or missing folder)."""


#: errno values that mean "no room left": disk full, or the user's quota spent.
_NO_SPACE = {errno.ENOSPC, getattr(errno, "EDQUOT", errno.ENOSPC)}


@contextlib.contextmanager
def write_errors(path):
    """Turn an ``OSError`` raised while writing ``path`` into one :class:`RunWriteError` sentence.

    What was committed before (earlier frames, a torn last line that the next run repairs) is
    safe, so the message says to make room and run the same command again.
    """
    try:
        yield
    except OSError as exc:
        if exc.errno in _NO_SPACE:
            raise RunWriteError(f"{path}: the disk is full (no space left on device); the frames recorded so far "
                                "are safe: free some space (or use --out on another disk) and run the same "
                                "command again to resume") from exc
        raise RunWriteError(f"{path}: could not be written ({exc.strerror or exc}); check that the folder is "
                            "writable, then run the same command again to resume") from exc


def _write_durably(handle, data: bytes) -> None:
    """Write, flush and fsync ``data`` (the one place run files reach the disk; tests patch it)."""
    handle.write(data)
    handle.flush()
    os.fsync(handle.fileno())


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, fsync it, then ``os.replace`` it in.

    Raises :class:`RunWriteError` (disk full, not writable); the temporary file is removed and
    ``path`` keeps its old content.
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with write_errors(path):
        path.parent.mkdir(parents=True, exist_ok=True)
        try:
            with open(tmp, "wb") as handle:
                _write_durably(handle, data)
            os.replace(tmp, path)
        finally:
            if tmp.exists():
                with contextlib.suppress(OSError):
                    tmp.unlink()
        _fsync_dir(path.parent)
    return path


def atomic_write_json(path, value) -> Path:
    text = json.dumps(jsonable(value), indent=1, sort_keys=True, allow_nan=False) + "\n"
    return atomic_write_bytes(path, text.encode())


def read_json(path) -> dict:
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc


def write_label_png(path, labels) -> Path:
    """Save an (H, W) label map as an 8-bit PNG (16-bit when a label exceeds 255), atomically."""
    import cv2

    labels = np.asarray(labels)
    if labels.ndim != 2 or labels.dtype.kind not in "iub" or (labels.size and labels.min() < 0):
        raise ValueError(f"labels: expected an (H, W) map of non-negative integers, got shape {labels.shape} "
                         f"and dtype {labels.dtype}")
    top = int(labels.max(initial=0))
    if top > 65535:
        raise ValueError(f"labels: at most 65535 labels fit a 16-bit PNG, got {top}")
    ok, buffer = cv2.imencode(".png", labels.astype(np.uint8 if top < 256 else np.uint16))
    if not ok:  # pragma: no cover - OpenCV failure
        raise OSError(f"could not encode {path} as PNG")
    return atomic_write_bytes(path, buffer.tobytes())


def read_label_png(path) -> np.ndarray:
    import cv2

    array = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if array is None:
        raise FileNotFoundError(f"label PNG {path}: missing or unreadable")
    return array.astype(np.int32)


def proposals_to_label_map(masks) -> np.ndarray:
    """Disjoint masks (M, H, W) -> label map, mask i -> label i + 1 (lossless for Algorithm 1's output).

    Algorithm 1 returns disjoint, non-empty masks, so one label map holds them all; anything
    else is refused because the tau sweep relies on decoding them exactly.
    """
    from ..validation import as_mask_stack

    m = as_mask_stack(masks, "masks")
    if m.shape[0] and (m.sum(axis=0) > 1).any():
        raise ValueError("masks: expected disjoint masks (Algorithm 1's output); overlapping masks cannot be "
                         "stored as one label map")
    labels = np.zeros(m.shape[1:], np.int32)
    for i, mask in enumerate(m):
        labels[mask] = i + 1
    return labels


def label_map_to_proposals(labels, n_masks: int) -> np.ndarray:
    """Inverse of :func:`proposals_to_label_map`: (n_masks, H, W) bool."""
    labels = np.asarray(labels)
    return labels[None] == np.arange(1, n_masks + 1)[:, None, None]


def safe_name(index: int, frame_id: str) -> str:
    """A file name for a frame: its index (unique) and a readable, sanitised form of its id."""
    text = re.sub(r"[^A-Za-z0-9._-]+", "_", str(frame_id)).strip("._")[:120]
    return f"{int(index):06d}_{text}" if text else f"{int(index):06d}"


# ----------------------------------------------------------------------------------------------
# The per-frame log
# ----------------------------------------------------------------------------------------------

class FrameLog:
    """Append-only JSONL log of finished frames, one line per frame, fsync'ed per frame."""

    def __init__(self, path):
        self.path = Path(path)

    def load(self, repair: bool = False) -> tuple[list[dict], bool]:
        """Read every record; returns (records, torn).

        A last line that is unparseable or lacks its newline (a write interrupted by a kill)
        is "torn": it is ignored, and with ``repair`` the file is truncated to the end of the
        last complete line so the next append starts on a fresh line. An unparseable line
        before the last one is not what a kill can produce, so it raises ``ValueError``.
        """
        if not self.path.exists():
            return [], False
        data = self.path.read_bytes()
        records, good_end, torn = [], 0, False
        start = 0
        while start < len(data):
            newline = data.find(b"\n", start)
            end = len(data) if newline < 0 else newline + 1
            line = data[start:end]
            is_last = end == len(data)
            try:
                if newline < 0:
                    raise ValueError("no newline")
                text = line.decode().strip()
                record = json.loads(text) if text else None
                if record is not None and not isinstance(record, dict):
                    raise ValueError("not an object")
            except ValueError as exc:
                if not is_last:
                    line_no = data.count(b"\n", 0, start) + 1
                    raise ValueError(f"{self.path}: line {line_no} is not a JSON record ({exc}); only the last "
                                     "line can be torn by an interrupted run, so the file was changed by "
                                     "something else") from exc
                torn = True
                break
            if record is not None:
                _check_record(record, self.path, data.count(b"\n", 0, start) + 1, text)
                records.append(record)
            good_end = end
            start = end
        if torn and repair:
            with open(self.path, "r+b") as handle:
                handle.truncate(good_end)
                handle.flush()
                os.fsync(handle.fileno())
        return records, torn

    def append(self, record: dict) -> None:
        """Append one record as a line; returns after the line is flushed and fsync'ed.

        Raises :class:`RunWriteError` (disk full...): a partly written line is then a torn last
        line, which the next :meth:`load` with ``repair`` removes.
        """
        line = (dumps(record) + "\n").encode()
        with write_errors(self.path), open(self.path, "ab") as handle:
            _write_durably(handle, line)

    def rewrite(self, records: list[dict]) -> None:
        """Replace the log by ``records`` atomically (used to drop records whose files are gone)."""
        atomic_write_bytes(self.path, "".join(dumps(r) + "\n" for r in records).encode())


#: Fields every frame record has; a JSON object without them is damaged, not a record.
RECORD_FIELDS = ("frame_id", "index", "identity_hash")


def _check_record(record: dict, path: Path, line_no: int, text: str) -> None:
    """ValueError (naming the line) unless ``record`` has the fields of a frame record."""
    absent = [k for k in RECORD_FIELDS if k not in record]
    if absent:
        shown = text if len(text) <= 60 else text[:57] + "..."
        raise ValueError(f"{path}: line {line_no} is damaged ({shown!r} lacks {', '.join(absent)}, so it is not a "
                         "frame record); delete that line and run the same command again (its frame is redone)")


def unique_records(records: list[dict], path) -> tuple[list[dict], int]:
    """One record per frame: returns (records, number of exact duplicate lines left out).

    A line repeated verbatim (a copy or a double append) is kept once; two *different*
    records of one frame cannot both be right, so they raise ``ValueError`` naming the frame.
    """
    first: dict[str, dict] = {}
    kept, dropped = [], 0
    for record in records:
        key = str(record["frame_id"])
        if key not in first:
            first[key] = record
            kept.append(record)
        elif dumps(first[key]) == dumps(record):
            dropped += 1
        else:
            raise ValueError(f"{path}: frame {key!r} (index {record['index']}) is recorded twice with different "
                             f"content (sessions {first[key].get('session')} and {record.get('session')}); delete "
                             "one of its lines, or start over with another --out")
    return kept, dropped


def missing_files(records: list[dict], folder) -> list[str]:
    """The prediction / proposal PNGs that ``records`` name but ``folder`` no longer holds."""
    folder = Path(folder)
    return [r[key] for r in records for key in ("prediction", "proposals")
            if r.get(key) and not (folder / r[key]).is_file()]


@contextlib.contextmanager
def run_lock(folder):
    """Hold an exclusive lock on a run folder (released by the OS even after kill -9)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    handle = open(folder / LOCK_FILE, "a+")
    try:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - Windows: no lock, single writer assumed
            fcntl = None
        if fcntl is not None:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RuntimeError(f"{folder}: another process is writing this run folder right now; wait for "
                                   "it or use another --out") from None
        yield
    finally:
        handle.close()


# ----------------------------------------------------------------------------------------------
# Checks of a run folder before it is continued
# ----------------------------------------------------------------------------------------------

class RunMismatchError(ValueError):
    """A run folder holds a run of another identity (method, configuration, dataset, root, shard)."""


#: Records whose PNG files were deleted are moved here when their frames are redone.
DROPPED_FILE = "frames.dropped.jsonl"


def limit_text(limit) -> str:
    """How a ``limit`` reads on the command line ("--limit 3" or "no --limit")."""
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
    """RunMismatchError when recorded frames belong to another run, or their ids moved to other indices."""
    foreign = [r for r in records if r.get("identity_hash") != identity["identity_hash"]]
    if foreign:
        raise RunMismatchError(f"{log_path}: {len(foreign)} records belong to another run "
                               f"(identity {foreign[0].get('identity_hash')})")
    moved = [r["frame_id"] for r in records if r["index"] in frame_ids and frame_ids[r["index"]] != r["frame_id"]]
    if moved:
        raise RunMismatchError(f"{out}: frame ids no longer match their indices (e.g. {moved[0]!r}); the "
                               "dataset changed, start a new run")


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


def check_run_json(stored: dict, identity: dict, shard, out: Path) -> None:
    diffs = identity_differences(stored["identity"], identity)
    if diffs:
        raise RunMismatchError(f"{out}: this folder holds a different run; refusing to mix results. "
                               "Differences:\n  " + "\n  ".join(diffs)
                               + "\nUse another --out, or repeat the stored settings.")
    if tuple(stored["shard"]) != tuple(shard):
        raise RunMismatchError(f"{out}: this folder holds shard {stored['shard'][0]}/{stored['shard'][1]}, "
                               f"not {shard[0]}/{shard[1]}; give each shard its own folder")


def check_stored(out: Path, records, identity, shard, size, limit, indices):
    """run.json against this command; a lost run.json is recreated only when the records fit this run."""
    run_path = out / RUN_FILE
    if run_path.exists():
        stored = read_json(run_path)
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
    """The records of ``log``: a torn last line repaired, damaged lines refused, exact repeats dropped."""
    records, torn = log.load(repair=True)
    if torn and verbose:
        print(f"{log.path}: the last line was torn (interrupted write); it was removed and its frame is redone")
    records, repeated = unique_records(records, log.path)
    if repeated:
        log.rewrite(records)
        print(f"{log.path}: {repeated} repeated record line(s) removed (one record per frame is kept)")
    return records


def drop_records_without_files(records: list[dict], log: FrameLog, out) -> list[dict]:
    """Records whose PNGs were deleted move to :data:`DROPPED_FILE` and leave the log (their frames are redone)."""
    out = Path(out)
    lost = [r for r in records if missing_files([r], out)]
    if not lost:
        return records
    with write_errors(out / DROPPED_FILE), open(out / DROPPED_FILE, "ab") as handle:
        _write_durably(handle, "".join(dumps(r) + "\n" for r in lost).encode())
    kept = [r for r in records if not missing_files([r], out)]
    log.rewrite(kept)
    print(f"{out}: {len(lost)} recorded frame(s) lost their PNG files (e.g. {missing_files(lost, out)[0]}); they "
          f"are computed again (the old records are kept in {DROPPED_FILE})")
    return kept


def failed_record(index: int, frame_id: str, exc: BaseException, identity: dict, session: str,
                  is_standin: bool, timings: dict) -> dict:
    """The record of a frame that raised under ``on_error="skip"``: no prediction, the reason kept."""
    reason = f"{type(exc).__name__}: {exc}"
    return {"frame_id": frame_id, "index": int(index), "name": str(frame_id), "method": identity["method"],
            "identity_hash": identity["identity_hash"], "config_hash": identity["config_hash"],
            "is_standin": bool(is_standin), "session": session, "failed": True,
            "error": reason if len(reason) <= 500 else reason[:497] + "...", "prediction": None,
            "metrics": None, "counts": {}, "timings": timings, "time": time.time()}
