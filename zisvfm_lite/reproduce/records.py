"""Crash-safe storage of a reproduction run: ``run.json``, the per-frame JSONL log, label PNGs.

Layout of a run folder::

    run.json        identity (method, pipeline configuration, dataset, root, data_root and
                    frames_digest: the reader's folder and its frame list), shard, dataset
                    size, package versions and the code digest (also per session); written
                    (atomically) before the first frame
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
damaged line (unparseable before the end, a JSON object without the fields of a record, such
as ``{}``, or with one of the wrong type, :data:`RECORD_TYPES`) is an error naming the line;
a line repeated verbatim is kept once; two different records of one frame are an error; a
record whose PNG was deleted is moved to ``frames.dropped.jsonl`` and its frame redone; a
missing ``run.json`` is recreated only when the records fit the command; a shrinking
``limit`` is refused; a full disk raises :class:`RunWriteError` (one sentence: make room,
run the same command again). The checks before a run is continued are :mod:`.run_checks`.
"""
from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import re
from pathlib import Path

import numpy as np

from ..validation import as_mask_stack, check_int

RUN_FILE = "run.json"
FRAMES_FILE = "frames.jsonl"
SUMMARY_FILE = "summary.json"
LOCK_FILE = ".lock"
PRED_DIR = "pred"
PROPOSALS_DIR = "proposals"

# ----------------------------------------------------------------------------------------------
# JSON without NaN (strict JSON: NaN is written as null)
# ----------------------------------------------------------------------------------------------

def jsonable(value):
    """Numpy scalars/arrays to Python, non-finite floats to None, recursively.

    Dict keys become str, tuples become lists and paths become str.

    Parameters
    ----------
    value : object
        A value made of dicts, lists, tuples, numpy arrays and scalars, paths and JSON types.

    Returns
    -------
    object
        The same value in types :func:`json.dumps` writes as strict JSON.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, (np.ndarray, np.generic)):
        return jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(value, indent: int | None = None) -> str:
    """Strict JSON of ``value`` (keys sorted, non-finite floats as null), one line unless ``indent``.

    Parameters
    ----------
    value : object
        Anything :func:`jsonable` accepts.
    indent : int or None, default None
        As for :func:`json.dumps`.

    Returns
    -------
    str
        The JSON text, without a trailing newline.
    """
    return json.dumps(jsonable(value), indent=indent, sort_keys=True, allow_nan=False)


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

    Parameters
    ----------
    path : str or pathlib.Path
        The file being written (named in the message).

    Yields
    ------
    None
        The body of the ``with`` block runs here; any ``OSError`` it raises becomes a
        :class:`RunWriteError`.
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

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write (its folder is created when missing).
    data : bytes
        The new content.

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    RunWriteError
        When the file cannot be written (disk full, not writable); the temporary file is
        removed and ``path`` keeps its old content.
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
            with contextlib.suppress(OSError):  # gone after the replace; a failed write's leftover
                tmp.unlink()
        _fsync_dir(path.parent)
    return path


def atomic_write_json(path, value) -> Path:
    """Write ``value`` as indented strict JSON with :func:`atomic_write_bytes`.

    Parameters
    ----------
    path : str or pathlib.Path
        The file to write.
    value : object
        Anything :func:`jsonable` accepts.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    return atomic_write_bytes(path, (dumps(value, indent=1) + "\n").encode())


def read_json(path) -> dict:
    """Read a JSON file.

    Parameters
    ----------
    path : str or pathlib.Path
        The file.

    Returns
    -------
    dict
        The parsed content (ValueError naming the file when it is not valid JSON).
    """
    path = Path(_not_a_folder(path))
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not valid JSON ({exc})") from exc


def _not_a_folder(path):
    """``path``, or ValueError when a folder sits where a run file belongs."""
    if Path(path).is_dir():
        raise ValueError(f"{path}: is a folder, not a file; move it out of the way (the kit writes this file "
                         "itself), then run the same command again")
    return path


def write_label_png(path, labels) -> Path:
    """Save an (H, W) label map as an 8-bit PNG (16-bit when a label exceeds 255), atomically.

    Parameters
    ----------
    path : str or pathlib.Path
        The PNG file to write.
    labels : array_like of int, shape (H, W)
        Non-negative labels, at most 65535.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    import cv2

    labels = np.asarray(labels)
    if labels.ndim != 2 or labels.dtype.kind not in "iub" or (labels.size and labels.min() < 0):
        raise ValueError(f"labels: expected an (H, W) map of non-negative integers, got shape {labels.shape} "
                         f"and dtype {labels.dtype}")
    top = int(labels.max(initial=0))
    if top > 65535:
        raise ValueError(f"labels: at most 65535 labels fit a 16-bit PNG, got {top}")
    _, buffer = cv2.imencode(".png", labels.astype(np.uint8 if top < 256 else np.uint16))
    return atomic_write_bytes(path, buffer.tobytes())


def read_label_png(path) -> np.ndarray:
    """Read a label PNG written by :func:`write_label_png`.

    Parameters
    ----------
    path : str or pathlib.Path
        The PNG file.

    Returns
    -------
    numpy.ndarray of int32, shape (H, W)
        The labels (FileNotFoundError when the file is missing or unreadable).
    """
    import cv2

    array = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if array is None:
        raise FileNotFoundError(f"label PNG {path}: missing or unreadable")
    return array.astype(np.int32)


def proposals_to_label_map(masks) -> np.ndarray:
    """Disjoint masks (M, H, W) -> label map, mask i -> label i + 1 (lossless for Algorithm 1's output).

    Algorithm 1 returns disjoint, non-empty masks, so one label map holds them all; anything
    else is refused because the tau sweep relies on decoding them exactly.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        Disjoint masks.

    Returns
    -------
    numpy.ndarray of int32, shape (H, W)
        The label map, 0 where no mask lies.
    """
    m = as_mask_stack(masks, "masks")
    if m.shape[0] and (m.sum(axis=0) > 1).any():
        raise ValueError("masks: expected disjoint masks (Algorithm 1's output); overlapping masks cannot be "
                         "stored as one label map")
    return (m * np.arange(1, len(m) + 1)[:, None, None]).sum(axis=0, dtype=np.int32)


def label_map_to_proposals(labels, n_masks: int) -> np.ndarray:
    """Inverse of :func:`proposals_to_label_map`.

    Parameters
    ----------
    labels : array_like of int, shape (H, W)
        The stored label map (mask i -> label i + 1).
    n_masks : int
        The number of masks M it holds (from the frame's record).

    Returns
    -------
    numpy.ndarray of bool, shape (n_masks, H, W)
        The masks; a mask whose label is absent is empty.
    """
    return np.asarray(labels)[None] == np.arange(1, n_masks + 1)[:, None, None]


def safe_name(index: int, frame_id: str) -> str:
    """A file name for a frame: its index (unique) and a readable, sanitised form of its id.

    Parameters
    ----------
    index : int
        The frame's index in its dataset.
    frame_id : str
        The frame's id.

    Returns
    -------
    str
        ``"<index:06d>_<id>"``, the id reduced to ``[A-Za-z0-9._-]`` and at most 120 characters.
    """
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
        """Read every record.

        A last line that is unparseable or lacks its newline (a write interrupted by a kill)
        is "torn": it is ignored, and with ``repair`` the file is truncated to the end of the
        last complete line so the next append starts on a fresh line. An unparseable line
        before the last one is not what a kill can produce, so it raises ``ValueError``.

        Parameters
        ----------
        repair : bool, default False
            Truncate a torn last line from the file.

        Returns
        -------
        records : list of dict
            The records, in file order (an absent file gives none).
        torn : bool
            Whether the last line was torn.
        """
        if not _not_a_folder(self.path).exists():
            return [], False
        data = self.path.read_bytes()
        records, good_end = [], 0
        lines = data.split(b"\n")[:-1]  # the complete lines; what follows the last newline is torn
        for line_no, line in enumerate(lines, 1):
            try:
                text = line.decode().strip()
                record = json.loads(text) if text else None
                if record is not None and not isinstance(record, dict):
                    raise ValueError("not an object")
            except ValueError as exc:
                if line_no < len(lines):
                    raise ValueError(f"{self.path}: line {line_no} is not a JSON record ({exc}); only the last "
                                     "line can be torn by an interrupted run, so the file was changed by "
                                     "something else") from exc
                break
            if record is not None:
                _check_record(record, self.path, line_no, text)
                records.append(record)
            good_end += len(line) + 1
        torn = good_end < len(data)
        if torn and repair:
            os.truncate(self.path, good_end)  # the next append's fsync makes the new length durable
        return records, torn

    def append(self, record: dict) -> None:
        """Append one record as a line; returns after the line is flushed and fsync'ed.

        Parameters
        ----------
        record : dict
            The frame's record.

        Raises
        ------
        RunWriteError
            When the line cannot be written (disk full...): a partly written line is then a
            torn last line, which the next :meth:`load` with ``repair`` removes.
        """
        line = (dumps(record) + "\n").encode()
        with write_errors(self.path), open(self.path, "ab") as handle:
            _write_durably(handle, line)

    def frames(self, repair: bool = False, verbose: bool = True) -> list[dict]:
        """The records, one per frame: a torn last line noted (and with ``repair`` removed), exact
        repeats dropped (and with ``repair`` removed from the file), damaged lines refused.

        Parameters
        ----------
        repair : bool, default False
            Remove a torn last line and repeated lines from the file (a run about to continue).
        verbose : bool, default True
            Print a line about a torn last line.

        Returns
        -------
        list of dict
            One record per frame, in file order.
        """
        records, torn = self.load(repair=repair)
        if torn and verbose:
            print(f"{self.path}: the last line was torn (an interrupted write); " + (
                "it was removed and its frame is redone" if repair else
                "that frame counts as missing until the run is resumed"))
        records, repeated = unique_records(records, self.path)
        if repeated:
            if repair:
                self.rewrite(records)
            print(f"{self.path}: {repeated} repeated record line(s) {'removed' if repair else 'ignored'} (one "
                  "record per frame is kept)")
        return records

    def rewrite(self, records: list[dict]) -> None:
        """Replace the log by ``records`` atomically (used to drop records whose files are gone).

        Parameters
        ----------
        records : list of dict
            The records the log is to hold, in order.
        """
        atomic_write_bytes(self.path, "".join(dumps(r) + "\n" for r in records).encode())


#: Fields every frame record has; a JSON object without them is damaged, not a record.
RECORD_FIELDS = ("frame_id", "index", "identity_hash")
#: The types of a record's fields, as the runner and the merge read them (``index``: a whole number >= 0).
RECORD_TYPES = {"frame_id": (str,), "identity_hash": (str,), "prediction": (str, type(None)),
                "metrics": (dict, type(None)), "failed": (bool,), "scores": (list,)}


def _check_record(record: dict, path: Path, line_no: int, text: str) -> None:
    """ValueError naming the line and the fix when ``record`` lacks a field of a frame record, or has one mistyped."""
    absent = [k for k in RECORD_FIELDS if k not in record]
    problem = f"lacks {', '.join(absent)}, so it is not a frame record" if absent else None
    wrong = [k for k, types in RECORD_TYPES.items() if k in record and not isinstance(record[k], types)]
    try:
        if not absent:
            check_int(record["index"], "index")
    except (TypeError, ValueError) as exc:
        problem = f"has a field of the wrong type, {exc}"
    if wrong and not problem:
        wanted = " or ".join(t.__name__ for t in RECORD_TYPES[wrong[0]]).replace("NoneType", "null")
        problem = f"has a field of the wrong type, {wrong[0]}: expected {wanted}, got {type(record[wrong[0]]).__name__}"
    if problem:
        shown = text if len(text) <= 60 else text[:57] + "..."
        raise ValueError(f"{path}: line {line_no} is damaged ({shown!r} {problem}); correct or delete that line "
                         "and run the same command again (its frame is redone)")


def unique_records(records: list[dict], path) -> tuple[list[dict], int]:
    """One record per frame.

    A line repeated verbatim (a copy or a double append) is kept once; two *different*
    records of one frame cannot both be right, so they raise ``ValueError`` naming the frame.

    Parameters
    ----------
    records : list of dict
        The records as read.
    path : str or pathlib.Path
        The log they came from (named in the error).

    Returns
    -------
    records : list of dict
        The first record of every frame, in order.
    dropped : int
        The number of exact duplicate lines left out.
    """
    first: dict[str, dict] = {}
    for record in records:
        key = str(record["frame_id"])
        if first.setdefault(key, record) is not record and dumps(first[key]) != dumps(record):
            raise ValueError(f"{path}: frame {key!r} (index {record['index']}) is recorded twice with different "
                             f"content (sessions {first[key].get('session')} and {record.get('session')}); delete "
                             "one of its lines, or start over with another --out")
    return list(first.values()), len(records) - len(first)


def missing_files(records: list[dict], folder) -> list[str]:
    """The prediction / proposal PNGs that ``records`` name but ``folder`` no longer holds.

    Parameters
    ----------
    records : list of dict
        Frame records.
    folder : str or pathlib.Path
        The run folder the records' paths are relative to.

    Returns
    -------
    list of str
        The missing files, as the records name them.
    """
    folder = Path(folder)
    return [r[key] for r in records for key in ("prediction", "proposals")
            if r.get(key) and not (folder / r[key]).is_file()]


@contextlib.contextmanager
def run_lock(folder):
    """Hold an exclusive lock on a run folder (released by the OS even after kill -9).

    Parameters
    ----------
    folder : str or pathlib.Path
        The run folder (created when missing); the lock file is :data:`LOCK_FILE` in it.

    Yields
    ------
    None
        The body of the ``with`` block runs while the lock is held.

    Raises
    ------
    RuntimeError
        If another process holds the lock (:class:`RunWriteError`, also a RuntimeError, when the
        folder cannot be made or written; ValueError when it is a file).
    """
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"--out {folder}: is a file, not a folder; give a folder path (a new one for a new run)")
    with write_errors(folder / LOCK_FILE):  # a read-only file system or no permission: one sentence
        folder.mkdir(parents=True, exist_ok=True)
        handle = open(folder / LOCK_FILE, "a+")
    with handle:
        with contextlib.suppress(ImportError):  # Windows has no fcntl: no lock, a single writer assumed
            import fcntl

            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RuntimeError(f"{folder}: another process is writing this run folder right now; wait for "
                                   "it or use another --out") from None
        yield
