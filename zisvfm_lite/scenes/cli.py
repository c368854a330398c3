"""Text report of the scenes zisvfm-lite can see (``python -m zisvfm_lite scenes``)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .datasets import BUNDLED_DIR, SHARED_SAMPLES_DIR, BundledDataset, FolderDataset
from .scene import read_label


def _object_count(label_path) -> str:
    if label_path is None:
        return "unlabelled"
    labels = read_label(label_path)
    return f"{int(np.count_nonzero(np.unique(labels)))} objects"


def _size(path: Path) -> str:
    try:
        from PIL import Image

        with Image.open(path) as image:
            return f"{image.width}x{image.height}"
    except Exception:  # a broken file is reported when it is loaded, not here
        return "?"


def _folder_section(title: str, reader) -> list[str]:
    lines = [f"{title}: {reader.root} ({len(reader)} scenes)"]
    for i in range(len(reader)):
        files = reader.frame_files(i)
        lines.append(f"  {files.frame_id:32s} {_size(files.rgb):>9s}  {_object_count(files.label)}")
    return lines


def list_scenes_report(folders=()) -> str:
    """The text of ``python -m zisvfm_lite scenes``: bundled scenes, the shared samples
    (``../shared/samples`` beside the repository, when present) and each folder in
    ``folders``, with image sizes and object counts.

    Parameters
    ----------
    folders : str, pathlib.Path or sequence of them, default ()
        Folders of ``*_rgb.png`` / ``*_depth.png`` / ``*_label.png`` files to list too
        (searched recursively); a folder that cannot be read is reported in the text.

    Returns
    -------
    str
        The report, one line per section title and per scene.
    """
    if isinstance(folders, (str, Path)):
        folders = [folders]
    lines = []
    try:
        lines += _folder_section("bundled synthetic scenes (exact labels)", BundledDataset())
    except FileNotFoundError as exc:
        lines.append(f"bundled synthetic scenes: none ({exc})")
    if SHARED_SAMPLES_DIR.is_dir():
        try:
            lines += _folder_section("shared real samples (approximate labels)", FolderDataset(SHARED_SAMPLES_DIR))
        except FileNotFoundError as exc:
            lines.append(f"shared real samples: none ({exc})")
    else:
        lines.append(f"shared real samples: not present (looked for {SHARED_SAMPLES_DIR})")
    for folder in folders:
        try:
            lines += _folder_section("folder", FolderDataset(folder, recursive=True))
        except (FileNotFoundError, ValueError) as exc:
            lines.append(f"folder {folder}: {exc}")
    lines.append(f"(bundled folder: {BUNDLED_DIR}; regenerate with `python -m zisvfm_lite.scenes.synthetic "
                 "--regenerate`)")
    return "\n".join(lines)
