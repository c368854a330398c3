"""``python -m zisvfm_lite scenes``: the scenes the kit can see, dataset roots checked, bundled scenes rebuilt."""
from __future__ import annotations

import argparse
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np
from PIL import Image

from ..constants import PAPER_FRAME_COUNTS
from .datasets import (BUNDLED_DIR, SHARED_SAMPLES_DIR, BundledDataset, FolderDataset, open_dataset,
                       paper_coverage)
from .scene import read_label, save_scene
from .synthetic import RECIPES, check_bundled, generate_scene, regenerate_bundled


def _size(path: Path) -> str:
    try:
        with Image.open(path) as image:  # reads the header only
            return f"{image.width}x{image.height}"
    except Exception:  # a broken file is reported when it is loaded, not here
        return "?"


def _folder_section(title: str, open_reader) -> list[str]:
    try:
        reader = open_reader()
    except (FileNotFoundError, ValueError) as exc:
        return [f"{title}: none ({exc})"]
    lines = [f"{title}: {reader.root} ({len(reader)} scenes)"]
    for files in map(reader.frame_files, range(len(reader))):
        ids = None if files.label is None else np.unique(read_label(files.label))
        objects = "unlabelled" if ids is None else f"{np.count_nonzero(ids)} objects"
        lines.append(f"  {files.frame_id:32s} {_size(files.rgb):>9s}  {objects}")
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
    lines = _folder_section("bundled synthetic scenes (exact labels)", BundledDataset)
    if SHARED_SAMPLES_DIR.is_dir():
        lines += _folder_section("shared real samples (approximate labels)", partial(FolderDataset, SHARED_SAMPLES_DIR))
    else:
        lines.append(f"shared real samples: not present (looked for {SHARED_SAMPLES_DIR})")
    for folder in [folders] if isinstance(folders, (str, Path)) else folders:
        lines += _folder_section(f"folder {folder}", partial(FolderDataset, folder, recursive=True))
    lines.append(f"(bundled folder: {BUNDLED_DIR}; regenerate with `python -m zisvfm_lite scenes --regenerate`)")
    return "\n".join(lines)


def check_dataset_root(root, kind: str | None = None) -> tuple[bool, str]:
    """``scenes --check ROOT``: does a dataset root hold what its reader expects and every frame the paper used?

    Parameters
    ----------
    root : str or pathlib.Path
        The dataset folder.
    kind : str, optional
        "ocid", "osd" or "hiod" (another reader's name is checked for its layout only); None
        tries each of the paper's datasets and takes the first whose layout the root has.

    Returns
    -------
    ok : bool
        True when the layout is the reader's and no frame the paper used is missing.
    report : str
        One line: the reader, the frame count against the paper's, frames without labels.
    """
    problems = []
    for name in [kind] if kind else list(PAPER_FRAME_COUNTS):
        try:
            reader = open_dataset(name, root)
            break
        except (FileNotFoundError, ValueError) as exc:
            problems.append(str(exc))
    else:
        return False, f"{root}: not a dataset root the kit can read: " + " / ".join(problems)
    n, paper = len(reader), PAPER_FRAME_COUNTS.get(reader.kind)
    unlabelled = sum(reader.frame_files(i).label is None for i in range(n))
    text = (f"{reader.kind} dataset at {root}: {n:,} frames in the reader's layout"
            + (f", the paper used {paper:,}" if paper else " (no published frame count to compare)")
            + (f", {unlabelled:,} of them without a label image" if unlabelled else ""))
    if paper_coverage(reader.kind, n):
        return False, (f"{text}: INCOMPLETE ({paper - n:,} frames missing, e.g. a half-extracted archive); "
                       "extract the whole archive again: runs on this root are marked not comparable with the paper")
    if unlabelled:
        return False, f"{text}: those frames cannot be evaluated; add their label images (<name>_label.png)"
    return True, text + ("; every frame is there" if paper else "")


def scenes_main(argv=None) -> int:
    """``python -m zisvfm_lite scenes [FOLDER ...] [--check ROOT] [--regenerate | --check-bundled | --recipe R]``.

    Parameters
    ----------
    argv : list of str, optional
        The command-line arguments; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success; 1 when ``--check`` / ``--check-bundled`` finds a problem; 2 on misuse.
    """
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite scenes", description="List the scenes the kit can see, "
                                "check a dataset root, or render the seeded synthetic scenes (bit for bit anywhere).")
    p.add_argument("folders", nargs="*", help="extra folders of *_rgb.png / *_depth.png / *_label.png")
    p.add_argument("--check", metavar="ROOT", help="compare a dataset root with its reader's layout and the paper's "
                   "frame counts (OCID 2,390, OSD 111, HIOD 74); exit 1 when frames are missing")
    p.add_argument("--dataset", choices=("ocid", "osd", "hiod", "folder"), help="with --check: the reader to use")
    p.add_argument("--regenerate", action="store_true", help="rewrite the bundled scenes (into --out, default data/)")
    p.add_argument("--check-bundled", action="store_true", help="compare data/ (or --out) with a regeneration")
    p.add_argument("--recipe", choices=sorted(RECIPES), help="render one synthetic recipe into --out")
    p.add_argument("--seed", type=int, default=0, help="with --recipe: the seed")
    p.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), help="with --recipe: the size")
    p.add_argument("--out", type=Path, help="output (or compared) folder")
    args = p.parse_args(argv)
    if args.dataset is not None and args.check is None:
        p.error("--dataset: only with --check ROOT")
    start = time.perf_counter()
    if args.recipe:
        scene = generate_scene(args.recipe, args.seed, args.size, name=f"{args.recipe}_{args.seed}")
        save_scene(scene, args.out or Path("."))
        print(f"{scene!r} written to {args.out or Path('.')} in {time.perf_counter() - start:.2f} s")
    elif args.check_bundled:
        problems = check_bundled(args.out)
        print("\n".join(problems) or "all bundled scenes regenerate bit for bit")
        return 1 if problems else 0
    elif args.regenerate:
        regenerate_bundled(args.out, verbose=True)
        print(f"done in {time.perf_counter() - start:.1f} s")
    elif args.check is None:
        print(list_scenes_report(args.folders))
    else:
        ok, report = check_dataset_root(args.check, args.dataset)
        print(report if ok else f"error: {report}", file=sys.stdout if ok else sys.stderr)
        return 0 if ok else 1
    return 0
