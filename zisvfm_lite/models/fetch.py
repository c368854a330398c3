"""Downloading the official checkpoints: ``python -m zisvfm_lite fetch-models`` (:func:`fetch_main`).

Each file is fetched into the first folder of :func:`~zisvfm_lite.models.checkpoints.checkpoint_dirs`
through a temporary name, checked (size, SHA-256 or the zip archive's CRCs) and only then moved
into place, so a cut download never passes for a checkpoint. The registry itself (which files,
where they are looked for) is :mod:`.checkpoints`.
"""
from __future__ import annotations

import argparse
import hashlib
import os
import sys
import zipfile
from pathlib import Path

from ..constants import PAPER_SAM_MODEL, PAPER_VIT_MODEL
from .checkpoints import (ENV_VAR, FETCH_COMMAND, CheckpointDownloadError, CheckpointSpec, all_checkpoints,
                          checkpoint_dirs, checkpoint_spec, find_checkpoint)


def _zip_problem(path: Path) -> str | None:
    """What keeps ``path`` from being a complete ``torch.save`` zip archive with valid CRCs, or None."""
    if not zipfile.is_zipfile(path):
        return "is not a complete torch checkpoint archive (truncated or not a .pth zip)"
    with zipfile.ZipFile(path) as archive:
        bad = archive.testzip()
    return None if bad is None else f"is damaged (CRC mismatch in member {bad})"


def checkpoint_problem(spec: CheckpointSpec, path: str | os.PathLike, full: bool = False) -> str | None:
    """What is wrong with the file at ``path`` as ``spec``'s checkpoint, or None when it looks whole.

    Parameters
    ----------
    spec : CheckpointSpec
        The registry entry the file should be.
    path : str or os.PathLike
        The file.
    full : bool, default False
        Also read the whole file: its SHA-256 when the registry has one, else every CRC of
        the ``torch.save`` zip archive (slow for multi-GiB files; ``fetch-models --verify``).

    Returns
    -------
    str or None
        A phrase such as "is 0 bytes, expected 375042383" (to follow the file name).
    """
    path = Path(path)
    size = path.stat().st_size
    if size == 0:
        return "is empty (0 bytes)"
    if spec.size is not None and size != spec.size:
        return f"is {size} bytes, expected {spec.size} (an interrupted download or another file)"
    if spec.size is None and not zipfile.is_zipfile(path):  # the archive's directory sits at its end
        return f"is not a complete torch checkpoint archive ({size} bytes; truncated?)"
    if full and spec.sha256 is not None:
        digest = hashlib.sha256()
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
        if digest.hexdigest() != spec.sha256:
            return f"has SHA-256 {digest.hexdigest()[:16]}..., expected {spec.sha256[:16]}... (damaged)"
    elif full:
        return _zip_problem(path)
    return None


def download_checkpoint(spec: CheckpointSpec, cache_dir: str | os.PathLike | None = None,
                        progress: bool = True, force: bool = False) -> Path:
    """Download ``spec`` into the first folder of :func:`checkpoint_dirs` and return its path.

    Uses ``torch.hub.download_url_to_file`` (SHA-256 checked when the registry has one) into a
    ``.download`` side file, checks DINOv2 archives' CRCs, then renames it into place, so an
    interrupted or corrupted download never leaves a file under the official name.

    Parameters
    ----------
    spec : CheckpointSpec
        The registry entry to fetch.
    cache_dir : str or os.PathLike, optional
        The folder to download into; default ``$ZISVFM_CHECKPOINTS``, else
        ``torch.hub.get_dir()/checkpoints``.
    progress : bool, default True
        Show torch.hub's progress bar.
    force : bool, default False
        Download again even when the file is there (otherwise its path is returned at once).

    Returns
    -------
    pathlib.Path
        The file, under its official name.

    Raises
    ------
    CheckpointDownloadError
        If the download fails, is cut short or does not match its checksum (nothing is
        kept), or the file is gated (DINOv3: no public URL).
    """
    import torch  # deferred: listing and checking files needs no torch

    if spec.access:  # gated (DINOv3): no public URL
        raise CheckpointDownloadError(f"{spec.label} ({spec.filename}) cannot be fetched by {FETCH_COMMAND}: "
                                      f"{spec.access}, then pass it as a local file or put it in the cache folder")
    folder = checkpoint_dirs(cache_dir)[0]
    dst = folder / spec.filename
    if dst.is_file() and not force:
        return dst
    if dst.is_dir():
        raise CheckpointDownloadError(_folder_in_the_way(dst))
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / (spec.filename + ".download")
    try:
        torch.hub.download_url_to_file(spec.url, str(tmp), hash_prefix=spec.sha256, progress=progress)
        problem = None if spec.sha256 else _zip_problem(tmp)  # no published digest: check the archive is whole
        if problem:
            raise ValueError(f"{tmp.name} {problem}")
        os.replace(tmp, dst)
    except Exception as exc:  # any failure: network, truncation, checksum, disk
        raise CheckpointDownloadError(
            f"downloading {spec.label} checkpoint {spec.filename} from {spec.url} failed "
            f"({type(exc).__name__}: {exc}); nothing was kept, run the command again") from exc
    finally:
        tmp.unlink(missing_ok=True)
    return dst


def fetch_models(sam: str | None = PAPER_SAM_MODEL, vit: str | None = PAPER_VIT_MODEL,
                 cache_dir: str | os.PathLike | None = None, progress: bool = True, force: bool = False,
                 print_fn=print, verify: bool = False) -> dict[str, Path]:
    """Fetch the official SAM and DINOv2 checkpoints (None skips one); return ``{family: path}``.

    Files already in the cache are checked first: their size (or, for files without a
    published size, their zip archive's directory), and with ``verify=True`` their full
    SHA-256 / CRCs. A file that fails is downloaded again (with a message saying why);
    ``force=True`` downloads every file again.

    Parameters
    ----------
    sam : str or None, default "vit_h"
        The SAM registry key (SAM v1 or SAM 2.1); None skips SAM.
    vit : str or None, default "vitb14_reg"
        The stage-2 registry key (DINOv2 or DINOv3); None skips it.
    cache_dir : str or os.PathLike, optional
        The folder to look in and download into (see :func:`checkpoint_dirs`).
    progress : bool, default True
        Show the download progress bar.
    force : bool, default False
        Download every file again.
    print_fn : callable, default print
        Called with each one-line message.
    verify : bool, default False
        Also check the full SHA-256 (or the archive's CRCs) of files already present.

    Returns
    -------
    dict of str to pathlib.Path
        ``{family: path}`` (``"sam"``, ``"vit"``) of every file present or fetched.

    Raises
    ------
    CheckpointDownloadError
        If a download fails (see :func:`download_checkpoint`).
    ValueError
        If ``sam`` or ``vit`` is not in the registry.
    """
    paths = {}
    for spec in [checkpoint_spec(family, key) for family, key in (("sam", sam), ("vit", vit)) if key is not None]:
        existing = None if force else find_checkpoint(spec, cache_dir=cache_dir)
        problem = None if existing is None else checkpoint_problem(spec, existing, full=verify)
        if existing is not None and problem is None:
            checked = "verified" if verify else "size checked"
            print_fn(f"{spec.label}: already present at {existing} ({checked})")
            paths[spec.family] = existing
            continue
        if problem is not None:
            print_fn(f"{spec.label}: the file at {existing} {problem}; downloading it again")
        print_fn(f"{spec.label}: downloading {spec.url}")
        paths[spec.family] = download_checkpoint(spec, cache_dir=cache_dir, progress=progress,
                                                 force=force or problem is not None)
        print_fn(f"{spec.label}: saved to {paths[spec.family]}")
    return paths


def _folder_in_the_way(path: Path) -> str:
    """The sentence for a folder that sits under a checkpoint's file name."""
    return (f"{path}: is a folder, not a checkpoint file, so nothing can be downloaded under that name; move it "
            "away (or delete it if it is empty), then run the command again")


def _list_registry(cache_dir, verify: bool) -> int:
    """``fetch-models --list``: every registry file, marked present, DAMAGED (with the fix) or missing."""
    damaged = 0
    for spec in [*all_checkpoints("sam").values(), *all_checkpoints("vit").values()]:
        here = find_checkpoint(spec, cache_dir=cache_dir)
        blocking = next((d / spec.filename for d in checkpoint_dirs(cache_dir) if (d / spec.filename).is_dir()), None)
        if here is not None:
            problem = checkpoint_problem(spec, here, full=verify)
            state = f"present: {here}" if problem is None else \
                f"DAMAGED: {here} {problem}; fix: {spec.fetch_command(cache_dir)} --force"
        else:
            state = f"BLOCKED: {_folder_in_the_way(blocking)}" if blocking else "missing"
        damaged += state.startswith(("BLOCKED", "DAMAGED"))
        print(f"--{spec.family} {spec.model_type:<11} {spec.filename:<34} {state}  {spec.description}")
    return int(damaged > 0)


def fetch_main(argv: list[str] | None = None) -> int:
    """``fetch-models`` command line; returns the exit status.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after ``fetch-models``; None reads ``sys.argv[1:]``.

    Returns
    -------
    int
        0 on success; 1 when a download failed or (``--list``) a file present is damaged.
    """
    parser = argparse.ArgumentParser(
        prog=FETCH_COMMAND, description="Download the official SAM / DINOv2 checkpoints. With neither "
        "--sam nor --vit, fetch the paper's pair (SAM vit_h, DINOv2 vitb14_reg); with one of them, only that one.")
    parser.add_argument("--sam", choices=[*all_checkpoints("sam"), "none"], default=None,
                        help="SAM model type (SAM v1 or SAM 2.1)")
    parser.add_argument("--vit", choices=[*all_checkpoints("vit"), "none"], default=None,
                        help="stage-2 variant (DINOv2, or DINOv3: gated, local file only)")
    parser.add_argument("--cache-dir", default=None,
                        help=f"folder to store them in (default: ${ENV_VAR}, else torch.hub.get_dir()/checkpoints)")
    parser.add_argument("--force", action="store_true", help="download again even when present")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--list", action="store_true", help="list the registry and the files present, and exit")
    parser.add_argument("--verify", action="store_true",
                        help="check the full SHA-256 (or archive CRCs) of files already present, not only their size")
    args = parser.parse_args(argv)
    if args.sam is None and args.vit is None:
        args.sam, args.vit = PAPER_SAM_MODEL, PAPER_VIT_MODEL
    sam, vit = (None if key in (None, "none") else key for key in (args.sam, args.vit))
    try:
        if args.list:
            return _list_registry(args.cache_dir, args.verify)
        fetch_models(sam, vit, cache_dir=args.cache_dir, progress=not args.no_progress, force=args.force,
                     verify=args.verify)
    except (CheckpointDownloadError, OSError, ValueError) as exc:  # ValueError: $ZISVFM_CHECKPOINTS is a file
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0
