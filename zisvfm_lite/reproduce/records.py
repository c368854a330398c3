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
"""
from __future__ import annotations

import contextlib
import json
import math
import os
import platform
import re
import sys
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


def atomic_write_bytes(path, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path``, fsync it, then ``os.replace`` it in."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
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
        """Append one record as a line; returns after the line is flushed and fsync'ed."""
        line = (dumps(record) + "\n").encode()
        with open(self.path, "ab") as handle:
            handle.write(line)
            handle.flush()
            os.fsync(handle.fileno())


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
