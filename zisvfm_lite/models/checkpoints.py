"""Official checkpoints of SAM and DINOv2: where they come from, where they live, how they load.

The registry names the *official* files (Meta's ``dl.fbaipublicfiles.com`` URLs, the same
ones that ``segment-anything``'s README and ``timm``'s pretrained configs point at).
Files are fetched with PyTorch's own machinery, ``torch.hub.download_url_to_file``,
into a cache folder:

1. a ``cache_dir`` argument, if given;
2. else the folder named by the environment variable ``ZISVFM_CHECKPOINTS``, if set;
3. else ``torch.hub.get_dir()/checkpoints`` (the folder ``torch.hub`` itself uses).

A local file passed explicitly (``checkpoint=...``) always wins over the cache.

About the hashes: the suffix in SAM's file names (``sam_vit_h_4b8939.pth``) is the start of
the file's **MD5**, while ``torch.hub``'s ``hash_prefix`` check is on the **SHA-256**; passing
``"4b8939"`` as ``hash_prefix`` would therefore reject the genuine file. The registry pins the
full SHA-256 of each official SAM file (checked by ``download_url_to_file``) and keeps the
MD5 prefix for reference. Meta publishes no digest for the DINOv2 files, so those are
checked after download by reading the zip archive that ``torch.save`` writes and testing
every member's CRC-32 (a truncated or damaged download fails that test).

Command line (wired by the package as ``python -m zisvfm_lite fetch-models``)::

    python -m zisvfm_lite fetch-models                  # the paper's pair: SAM vit_h + DINOv2 vitb14_reg
    python -m zisvfm_lite fetch-models --sam vit_b      # only SAM ViT-B
    python -m zisvfm_lite fetch-models --list           # what the registry knows, what is present or damaged
    python -m zisvfm_lite fetch-models --verify         # also check the full SHA-256 of files already present
"""
from __future__ import annotations

import argparse
import logging
import os
import pickle
import sys
import zipfile
from dataclasses import dataclass
from pathlib import Path

logger = logging.getLogger(__name__)

#: Environment variable naming a folder of checkpoints; it overrides the default cache.
ENV_VAR = "ZISVFM_CHECKPOINTS"

#: The command that the package's ``__main__`` maps to :func:`fetch_main`.
FETCH_COMMAND = "python -m zisvfm_lite fetch-models"

_SAM_URL = "https://dl.fbaipublicfiles.com/segment_anything/"
_DINOV2_URL = "https://dl.fbaipublicfiles.com/dinov2/"


@dataclass(frozen=True)
class CheckpointSpec:
    """One official checkpoint file.

    family: ``"sam"`` or ``"dinov2"``; model_type: the registry key (``"vit_h"``,
    ``"vitb14_reg"``...); sha256: full SHA-256 of the file, or None when the publisher
    gives none; md5_prefix: the MD5 start that SAM's file names carry (reference only);
    size: the file's size in bytes when known (checked for every file already present).
    """

    family: str
    model_type: str
    filename: str
    url: str
    sha256: str | None = None
    md5_prefix: str | None = None
    description: str = ""
    size: int | None = None

    @property
    def label(self) -> str:
        return f"{'SAM' if self.family == 'sam' else 'DINOv2'} {self.model_type}"

    def fetch_command(self, cache_dir: str | os.PathLike | None = None) -> str:
        """The exact command that downloads this file."""
        command = f"{FETCH_COMMAND} --{self.family} {self.model_type}"
        if cache_dir is not None:
            command += f" --cache-dir {cache_dir}"
        return command


def _sam_spec(model_type: str, filename: str, sha256: str, size: int, description: str) -> CheckpointSpec:
    return CheckpointSpec("sam", model_type, filename, _SAM_URL + filename, sha256=sha256,
                          md5_prefix=filename.rsplit("_", 1)[1].split(".")[0], description=description, size=size)


#: Official SAM checkpoints (segment-anything README), keyed by ``sam_model_registry`` type.
SAM_CHECKPOINTS: dict[str, CheckpointSpec] = {
    "vit_h": _sam_spec("vit_h", "sam_vit_h_4b8939.pth",
                       "a7bf3b02f3ebf1267aba913ff637d9a2d5c33d3173bb679e46d9f338c26f262e", 2564550879,
                       "SAM ViT-H/16, 636M parameters, 2.4 GiB (the paper's model)"),
    "vit_l": _sam_spec("vit_l", "sam_vit_l_0b3195.pth",
                       "3adcc4315b642a4d2101128f611684e8734c41232a17c648ed1693702a49a622", 1249524607,
                       "SAM ViT-L/16, 308M parameters, 1.2 GiB"),
    "vit_b": _sam_spec("vit_b", "sam_vit_b_01ec64.pth",
                       "ec2df62732614e57411cdcf32a23ffdf28910380d03139ee0f4fcbe91eb8c912", 375042383,
                       "SAM ViT-B/16, 91M parameters, 358 MiB"),
}

#: DINOv2 variants: registry name -> timm architecture name.
DINOV2_VARIANTS: dict[str, str] = {
    "vits14": "vit_small_patch14_dinov2",
    "vits14_reg": "vit_small_patch14_reg4_dinov2",
    "vitb14": "vit_base_patch14_dinov2",
    "vitb14_reg": "vit_base_patch14_reg4_dinov2",
    "vitl14": "vit_large_patch14_dinov2",
    "vitl14_reg": "vit_large_patch14_reg4_dinov2",
    "vitg14": "vit_giant_patch14_dinov2",
    "vitg14_reg": "vit_giant_patch14_reg4_dinov2",
}

_DINOV2_SIZES = {"vits14": "ViT-S/14, 21M", "vitb14": "ViT-B/14, 86M", "vitl14": "ViT-L/14, 300M",
                 "vitg14": "ViT-g/14, 1.1B"}


def _dinov2_spec(variant: str) -> CheckpointSpec:
    arch = variant.split("_")[0]
    filename = f"dinov2_{arch}{'_reg4' if variant.endswith('_reg') else ''}_pretrain.pth"
    extra = " with 4 registers" if variant.endswith("_reg") else ""
    paper = " (the paper's model)" if variant == "vitb14_reg" else ""
    return CheckpointSpec("dinov2", variant, filename, f"{_DINOV2_URL}dinov2_{arch}/{filename}",
                          description=f"DINOv2 {_DINOV2_SIZES[arch]} parameters{extra}{paper}")


#: Official DINOv2 hub checkpoints (facebookresearch/dinov2 ``hubconf``), keyed like DINOV2_VARIANTS.
DINOV2_CHECKPOINTS: dict[str, CheckpointSpec] = {v: _dinov2_spec(v) for v in DINOV2_VARIANTS}

DEFAULT_SAM_TYPE = "vit_h"
DEFAULT_DINOV2_VARIANT = "vitb14_reg"


class CheckpointDownloadError(RuntimeError):
    """A download failed, was cut short or did not match its checksum; nothing was kept."""


# ----------------------------------------------------------------------------- devices

_CPU_NOTICE_GIVEN = False


def resolve_device(device=None):
    """Return a ``torch.device``: the one asked for, else CUDA when present, else the CPU.

    Running on the CPU logs one warning per process (the foundation models are slow there).
    """
    import torch

    global _CPU_NOTICE_GIVEN
    if device is None:
        device = "cuda" if torch.cuda.is_available() else "cpu"
    try:
        device = torch.device(device)
    except (RuntimeError, TypeError) as exc:
        raise ValueError(f"device: expected a torch device such as 'cuda' or 'cpu', got {device!r}") from exc
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device: {device} was asked for but no CUDA device is available (use 'cpu' or None)")
    if device.type == "cpu" and not _CPU_NOTICE_GIVEN:
        _CPU_NOTICE_GIVEN = True
        logger.warning("zisvfm_lite: running SAM/DINOv2 on the CPU; this works but is slow "
                       "(tens of seconds to minutes per frame with SAM ViT-H).")
    return device


# ----------------------------------------------------------------------------- registry look-ups

def checkpoint_spec(family: str, model_type: str) -> CheckpointSpec:
    """The registry entry of ``family`` (``"sam"``/``"dinov2"``) and ``model_type``."""
    table = {"sam": SAM_CHECKPOINTS, "dinov2": DINOV2_CHECKPOINTS}.get(family)
    if table is None:
        raise ValueError(f"family: expected 'sam' or 'dinov2', got {family!r}")
    from .newer_checkpoints import newer_specs  # SAM 2.1 and DINOv3 entries (issue 15)

    table = {**table, **newer_specs(family)}
    if model_type not in table:
        raise ValueError(f"{'sam_type' if family == 'sam' else 'dinov2_variant'}: expected one of "
                         f"{sorted(table)}, got {model_type!r}")
    return table[model_type]


def default_cache_dir() -> Path:
    """``torch.hub.get_dir()/checkpoints``, the folder torch.hub caches weights in."""
    import torch

    return Path(torch.hub.get_dir()) / "checkpoints"


def checkpoint_dirs(cache_dir: str | os.PathLike | None = None) -> list[Path]:
    """Folders searched for checkpoints, in order; the first is where downloads go."""
    if cache_dir is not None:
        return [Path(cache_dir).expanduser()]
    dirs = []
    env = os.environ.get(ENV_VAR)
    if env:
        dirs.append(Path(env).expanduser())
    dirs.append(default_cache_dir())
    return dirs


def find_checkpoint(spec: CheckpointSpec, path: str | os.PathLike | None = None,
                    cache_dir: str | os.PathLike | None = None) -> Path | None:
    """Return the checkpoint's path, or None when it is nowhere (see :func:`resolve_checkpoint`)."""
    if path is not None:
        path = Path(path).expanduser()
        if path.is_dir():
            path = path / spec.filename
        return path if path.is_file() else None
    for folder in checkpoint_dirs(cache_dir):
        candidate = folder / spec.filename
        if candidate.is_file():
            return candidate
    return None


def resolve_checkpoint(family: str, model_type: str, path: str | os.PathLike | None = None,
                       cache_dir: str | os.PathLike | None = None) -> Path:
    """Return the path of a checkpoint, or raise ``FileNotFoundError`` saying how to fetch it.

    ``path`` (a file, or a folder holding the official file name) overrides the search;
    otherwise ``cache_dir`` / ``$ZISVFM_CHECKPOINTS`` / ``torch.hub.get_dir()/checkpoints``
    are searched for the official file name.
    """
    spec = checkpoint_spec(family, model_type)
    found = find_checkpoint(spec, path, cache_dir)
    if found is not None:
        return found
    if path is not None:
        where = str(Path(path).expanduser())
    else:
        where = ", ".join(str(d) for d in checkpoint_dirs(cache_dir))
    raise FileNotFoundError(
        f"{spec.label} checkpoint '{spec.filename}' not found (looked in: {where}); fetch it with: "
        f"{spec.fetch_command(cache_dir)}  (or set {ENV_VAR} to a folder that holds it)")


def checkpoints_available(sam_type: str = DEFAULT_SAM_TYPE, dinov2_variant: str = DEFAULT_DINOV2_VARIANT,
                          cache_dir: str | os.PathLike | None = None, sam_checkpoint=None,
                          dinov2_checkpoint=None) -> bool:
    """True when both checkpoints are on disk (for ``backend="auto"``).

    ``sam_checkpoint`` / ``dinov2_checkpoint``: explicit files (or folders) that replace the
    cache search, as in :func:`resolve_checkpoint`.
    """
    return (find_checkpoint(checkpoint_spec("sam", sam_type), sam_checkpoint, cache_dir) is not None
            and find_checkpoint(checkpoint_spec("dinov2", dinov2_variant), dinov2_checkpoint, cache_dir) is not None)


# ----------------------------------------------------------------------------- download

def _check_zip_archive(path: Path) -> None:
    """Raise ValueError unless ``path`` is a complete ``torch.save`` zip archive with valid CRCs."""
    if not zipfile.is_zipfile(path):
        raise ValueError(f"{path.name} is not a complete torch checkpoint archive (truncated or not a .pth zip)")
    with zipfile.ZipFile(path) as archive:
        bad = archive.testzip()
    if bad is not None:
        raise ValueError(f"{path.name} is damaged (CRC mismatch in member {bad})")


def checkpoint_problem(spec: CheckpointSpec, path: str | os.PathLike, full: bool = False) -> str | None:
    """What is wrong with the file at ``path`` as ``spec``'s checkpoint, or None when it looks whole.

    Parameters
    ----------
    spec : CheckpointSpec
        The registry entry the file should be.
    path : path
        The file.
    full : bool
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
        import hashlib

        digest = hashlib.sha256()
        with open(path, "rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
        if digest.hexdigest() != spec.sha256:
            return f"has SHA-256 {digest.hexdigest()[:16]}..., expected {spec.sha256[:16]}... (damaged)"
    elif full:
        try:
            _check_zip_archive(path)
        except ValueError as exc:
            return str(exc).removeprefix(path.name + " ")
    return None


def download_checkpoint(spec: CheckpointSpec, cache_dir: str | os.PathLike | None = None,
                        progress: bool = True, force: bool = False) -> Path:
    """Download ``spec`` into the first folder of :func:`checkpoint_dirs` and return its path.

    Uses ``torch.hub.download_url_to_file`` (SHA-256 checked when the registry has one) into a
    ``.download`` side file, checks DINOv2 archives' CRCs, then renames it into place, so an
    interrupted or corrupted download never leaves a file under the official name.
    Raises :class:`CheckpointDownloadError`.
    """
    import torch

    from .newer_checkpoints import refuse_gated_download  # DINOv3: gated, no public URL (issue 15)

    refuse_gated_download(spec)
    folder = checkpoint_dirs(cache_dir)[0]
    dst = folder / spec.filename
    if dst.is_file() and not force:
        return dst
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / (spec.filename + ".download")
    try:
        torch.hub.download_url_to_file(spec.url, str(tmp), hash_prefix=spec.sha256, progress=progress)
        if spec.sha256 is None:  # no published digest: at least check the archive is whole
            _check_zip_archive(tmp)
        os.replace(tmp, dst)
    except Exception as exc:  # any failure: network, truncation, checksum, disk
        raise CheckpointDownloadError(
            f"downloading {spec.label} checkpoint {spec.filename} from {spec.url} failed "
            f"({type(exc).__name__}: {exc}); nothing was kept, run the command again") from exc
    finally:
        if tmp.exists():
            tmp.unlink()
    return dst


def fetch_models(sam: str | None = DEFAULT_SAM_TYPE, dinov2: str | None = DEFAULT_DINOV2_VARIANT,
                 cache_dir: str | os.PathLike | None = None, progress: bool = True, force: bool = False,
                 print_fn=print, verify: bool = False) -> dict[str, Path]:
    """Fetch the official SAM and DINOv2 checkpoints (None skips one); return ``{family: path}``.

    Files already in the cache are checked first: their size (or, for files without a
    published size, their zip archive's directory), and with ``verify=True`` their full
    SHA-256 / CRCs. A file that fails is downloaded again (with a message saying why);
    ``force=True`` downloads every file again.
    """
    specs = []
    if sam is not None:
        specs.append(checkpoint_spec("sam", sam))
    if dinov2 is not None:
        specs.append(checkpoint_spec("dinov2", dinov2))
    paths = {}
    for spec in specs:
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


def _list_registry(cache_dir, verify: bool) -> int:
    """``fetch-models --list``: every registry file, marked present, DAMAGED (with the fix) or missing."""
    damaged = 0
    from .newer_checkpoints import newer_specs  # SAM 2.1 and DINOv3 (issue 15)

    for spec in [*SAM_CHECKPOINTS.values(), *DINOV2_CHECKPOINTS.values(), *newer_specs().values()]:
        here = find_checkpoint(spec, cache_dir=cache_dir)
        problem = None if here is None else checkpoint_problem(spec, here, full=verify)
        if here is None:
            state = "missing"
        elif problem is None:
            state = f"present: {here}"
        else:
            damaged += 1
            state = f"DAMAGED: {here} {problem}; fix: {spec.fetch_command(cache_dir)} --force"
        print(f"--{spec.family} {spec.model_type:<11} {spec.filename:<34} {state}  {spec.description}")
    return 1 if damaged else 0


def fetch_main(argv: list[str] | None = None) -> int:
    """``fetch-models`` command line; returns the exit status."""
    parser = argparse.ArgumentParser(
        prog=FETCH_COMMAND, description="Download the official SAM / DINOv2 checkpoints. With neither "
        "--sam nor --dinov2, fetch the paper's pair (SAM vit_h, DINOv2 vitb14_reg); with one of them, only that one.")
    from .newer_checkpoints import newer_specs  # SAM 2.1 types and DINOv3 variants (issue 15)

    parser.add_argument("--sam", choices=[*SAM_CHECKPOINTS, *newer_specs("sam"), "none"], default=None,
                        help="SAM model type (SAM v1 or SAM 2.1)")
    parser.add_argument("--dinov2", choices=[*DINOV2_CHECKPOINTS, *newer_specs("dinov2"), "none"], default=None,
                        help="stage-2 variant (DINOv2, or DINOv3: gated, local file only)")
    parser.add_argument("--cache-dir", default=None,
                        help=f"folder to store them in (default: ${ENV_VAR}, else torch.hub.get_dir()/checkpoints)")
    parser.add_argument("--force", action="store_true", help="download again even when present")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--list", action="store_true", help="list the registry and the files present, and exit")
    parser.add_argument("--verify", action="store_true",
                        help="check the full SHA-256 (or archive CRCs) of files already present, not only their size")
    args = parser.parse_args(argv)
    if args.list:
        return _list_registry(args.cache_dir, args.verify)
    if args.sam is None and args.dinov2 is None:
        sam, dinov2 = DEFAULT_SAM_TYPE, DEFAULT_DINOV2_VARIANT
    else:
        sam = None if args.sam in (None, "none") else args.sam
        dinov2 = None if args.dinov2 in (None, "none") else args.dinov2
    try:
        fetch_models(sam, dinov2, cache_dir=args.cache_dir, progress=not args.no_progress, force=args.force,
                     verify=args.verify)
    except (CheckpointDownloadError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


# ----------------------------------------------------------------------------- loading

def load_state_dict_file(path: str | os.PathLike, what: str, fetch_command: str | None = None) -> dict:
    """``torch.load(path, map_location="cpu", weights_only=True)`` with a one-sentence error.

    A truncated, damaged or non-checkpoint file raises ``ValueError`` naming the file and
    ``what`` was expected (e.g. ``"SAM vit_h"``), instead of a pickle/zip traceback.
    """
    import torch

    path = Path(path)
    hint = f"; delete it and fetch it again with: {fetch_command}" if fetch_command else ""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise
    except (RuntimeError, pickle.UnpicklingError, EOFError, zipfile.BadZipFile, ValueError,
            KeyError, AttributeError, TypeError, OSError) as exc:  # OSError: a file cut very short
        raise ValueError(f"{path.name} could not be read as a {what} checkpoint (truncated or not a "
                         f"PyTorch state dict: {type(exc).__name__}){hint}") from exc
    if not isinstance(state, dict) or not state:
        raise ValueError(f"{path.name} is not a {what} checkpoint (expected a state dict of tensors, "
                         f"got {type(state).__name__}){hint}")
    return state


def check_state_dict_fits(model, state: dict, file_label: str, expected: str) -> None:
    """Raise one-sentence ``ValueError`` unless ``state`` has exactly ``model``'s keys and shapes."""
    own = model.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    wrong = [k for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or wrong:
        first = (wrong or missing or unexpected)[0]
        raise ValueError(f"{file_label} does not fit the expected {expected} model ({len(missing)} missing, "
                         f"{len(unexpected)} unexpected, {len(wrong)} wrongly shaped tensors, e.g. '{first}'); "
                         "it is probably another model type or variant")
