"""``python -m zisvfm_lite scenes``: the scenes the kit can see, dataset roots checked, bundled scenes rebuilt."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from PIL import Image

from ..constants import PAPER_FRAME_COUNTS
from .datasets import (BUNDLED_DIR, SHARED_SAMPLES_DIR, BundledDataset, FolderDataset, open_dataset,
                       paper_coverage)
from .scene import read_label, save_scene
from .synthetic import RECIPES, check_bundled, generate_scene, regenerate_bundled


def _object_count(label_path) -> str:
    if label_path is None:
        return "unlabelled"
    labels = read_label(label_path)
    return f"{int(np.count_nonzero(np.unique(labels)))} objects"


def _size(path: Path) -> str:
    try:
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
    lines.append(f"(bundled folder: {BUNDLED_DIR}; regenerate with `python -m zisvfm_lite scenes "
                 "--regenerate`)")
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
    readers, problems = [], []
    for name in [kind] if kind else list(PAPER_FRAME_COUNTS):
        try:
            readers.append(open_dataset(name, root))
        except (FileNotFoundError, ValueError) as exc:
            problems.append(str(exc))
    if not readers:
        return False, f"{root}: not a dataset root the kit can read: " + " / ".join(problems)
    reader = readers[0]
    unlabelled = sum(reader.frame_files(i).label is None for i in range(len(reader)))
    paper = PAPER_FRAME_COUNTS.get(reader.kind)
    shortfall = paper_coverage(reader.kind, len(reader))
    text = (f"{reader.kind} dataset at {root}: {len(reader):,} frames in the reader's layout"
            + (f", the paper used {paper:,}" if paper else " (no published frame count to compare)")
            + (f", {unlabelled:,} of them without a label image" if unlabelled else ""))
    if shortfall:
        return False, (f"{text}: INCOMPLETE ({paper - len(reader):,} frames missing, e.g. a half-extracted archive); "
                       "extract the whole archive again: runs on this root are marked not comparable with the paper")
    if unlabelled:
        return False, f"{text}: those frames cannot be evaluated; add their label images (<name>_label.png)"
    return True, text + ("; every frame is there" if paper else "")


def scenes_parser() -> argparse.ArgumentParser:
    """The argument parser of ``python -m zisvfm_lite scenes``.

    Returns
    -------
    argparse.ArgumentParser
        Folders to list, ``--check ROOT``, and the bundled scenes' ``--regenerate`` /
        ``--check-bundled`` / ``--recipe``.
    """
    p = argparse.ArgumentParser(prog="python -m zisvfm_lite scenes",
                                description="List the scenes the kit can see, check a dataset root, or render "
                                            "the seeded synthetic scenes (bit for bit on every machine).")
    p.add_argument("folders", nargs="*", help="extra folders of *_rgb.png / *_depth.png / *_label.png")
    p.add_argument("--check", metavar="ROOT", default=None,
                   help="compare a dataset root with its reader's layout and the paper's frame counts "
                        "(OCID 2,390, OSD 111, HIOD 74); exit 1 when frames are missing")
    p.add_argument("--dataset", choices=("ocid", "osd", "hiod", "folder"), default=None,
                   help="with --check: the dataset's reader (default: the first whose layout fits)")
    p.add_argument("--regenerate", action="store_true", help="rewrite the bundled scenes (into --out, default data/)")
    p.add_argument("--check-bundled", action="store_true",
                   help="regenerate the bundled scenes in memory and compare them with data/ (or --out)")
    p.add_argument("--recipe", choices=sorted(RECIPES), help="render one synthetic recipe into --out")
    p.add_argument("--seed", type=int, default=0, help="with --recipe: the seed")
    p.add_argument("--size", type=int, nargs=2, metavar=("W", "H"), default=None, help="with --recipe: the size")
    p.add_argument("--out", type=Path, default=None, help="output (or compared) folder")
    return p


def _render_recipe(args) -> int:
    start = time.perf_counter()
    scene = generate_scene(args.recipe, args.seed, args.size, name=f"{args.recipe}_{args.seed}")
    out = args.out or Path(".")
    save_scene(scene, out)
    print(f"{scene!r} written to {out} in {time.perf_counter() - start:.2f} s")
    return 0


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
    parser = scenes_parser()
    args = parser.parse_args(argv)
    if args.dataset is not None and args.check is None:
        parser.error("--dataset: only with --check ROOT")
    if args.recipe:
        return _render_recipe(args)
    if args.check_bundled:
        problems = check_bundled(args.out)
        print("\n".join(problems) if problems else "all bundled scenes regenerate bit for bit")
        return 1 if problems else 0
    if args.regenerate:
        start = time.perf_counter()
        regenerate_bundled(args.out, verbose=True)
        print(f"done in {time.perf_counter() - start:.1f} s")
        return 0
    if args.check is None:
        print(list_scenes_report(args.folders))
        return 0
    ok, report = check_dataset_root(args.check, args.dataset)
    print(report if ok else f"error: {report}", file=sys.stdout if ok else sys.stderr)
    return 0 if ok else 1
