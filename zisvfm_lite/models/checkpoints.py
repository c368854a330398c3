"""Official checkpoints: where they live and how they load (the files themselves: :mod:`.registry`).

The registry names the *official* files (Meta's ``dl.fbaipublicfiles.com`` URLs, the same
ones that ``segment-anything``'s README and ``timm``'s pretrained configs point at).
Files are fetched with PyTorch's own machinery, ``torch.hub.download_url_to_file``,
into a cache folder:

1. a ``cache_dir`` argument, if given;
2. else the folder named by the environment variable ``ZISVFM_CHECKPOINTS``, if set;
3. else ``torch.hub.get_dir()/checkpoints`` (the folder ``torch.hub`` itself uses).

A local file passed explicitly (``checkpoint=...``) always wins over the cache.

How each file is checked (SHA-256, or the zip archive's CRC-32s) is in :mod:`.registry`.

Downloading is :mod:`.fetch`; its command line (wired by the package as
``python -m zisvfm_lite fetch-models``)::

    python -m zisvfm_lite fetch-models                  # the paper's pair: SAM vit_h + DINOv2 vitb14_reg
    python -m zisvfm_lite fetch-models --sam vit_b      # only SAM ViT-B
    python -m zisvfm_lite fetch-models --list           # what the registry knows, what is present or damaged
    python -m zisvfm_lite fetch-models --verify         # also check the full SHA-256 of files already present
"""
from __future__ import annotations

import logging
import math
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..constants import DINOV3_MODELS, PAPER_PAIR, PAPER_SAM_MODEL, PAPER_VIT_MODEL
from .registry import (DINOV2_CHECKPOINTS, DINOV2_VARIANTS, SAM_CHECKPOINTS,  # noqa: F401  (the registry's tables)
                       CheckpointDownloadError, CheckpointSpec, checkpoint_spec, model_pair_label)

logger = logging.getLogger(__name__)

#: Environment variable naming a folder of checkpoints; it overrides the default cache.
ENV_VAR = "ZISVFM_CHECKPOINTS"

# ----------------------------------------------------------------------------- devices

_CPU_NOTICE_GIVEN = False


def resolve_device(device=None):
    """Return a ``torch.device``: the one asked for, else CUDA when present, else the CPU.

    Running on the CPU logs one warning per process (the foundation models are slow there).

    Parameters
    ----------
    device : str or torch.device, optional
        E.g. ``"cuda"``, ``"cuda:1"`` or ``"cpu"``; None: CUDA when available, else the CPU.

    Returns
    -------
    torch.device
        The device the models go to.

    Raises
    ------
    ValueError
        If ``device`` is not a torch device, or asks for CUDA where none is available.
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

def default_cache_dir() -> Path:
    """``torch.hub.get_dir()/checkpoints``, the folder torch.hub caches weights in.

    Returns
    -------
    pathlib.Path
        The folder (not created here).
    """
    import torch

    return Path(torch.hub.get_dir()) / "checkpoints"


def checkpoint_dirs(cache_dir: str | os.PathLike | None = None) -> list[Path]:
    """Folders searched for checkpoints, in order; the first is where downloads go.

    Parameters
    ----------
    cache_dir : str or os.PathLike, optional
        When given, the only folder searched.

    Returns
    -------
    list of pathlib.Path
        ``[cache_dir]``; else ``$ZISVFM_CHECKPOINTS`` (when set), then
        ``torch.hub.get_dir()/checkpoints``.
    """
    if cache_dir is not None:
        return [_cache_folder(cache_dir, "cache_dir (--cache-dir)")]
    dirs = []
    env = os.environ.get(ENV_VAR)
    if env:
        dirs.append(_cache_folder(env, f"${ENV_VAR}"))
    dirs.append(default_cache_dir())
    return dirs


def _cache_folder(path, name: str) -> Path:
    """``path`` as a folder of checkpoints; ValueError naming ``name`` (the variable or option) when it is a file."""
    folder = Path(path).expanduser()
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{name} = {path}: is a file, not a folder of checkpoints; point {name.split()[0]} at a "
                         "folder (the downloads go there)" + (f", or unset {ENV_VAR}" if ENV_VAR in name else ""))
    return folder


def find_checkpoint(spec: CheckpointSpec, path: str | os.PathLike | None = None,
                    cache_dir: str | os.PathLike | None = None) -> Path | None:
    """Return the checkpoint's path, or None when it is nowhere (see :func:`resolve_checkpoint`).

    Parameters
    ----------
    spec : CheckpointSpec
        The registry entry whose ``filename`` is looked for.
    path : str or os.PathLike, optional
        A file, or a folder holding ``spec.filename``; when given, nothing else is searched.
    cache_dir : str or os.PathLike, optional
        The folder searched instead of the default ones (:func:`checkpoint_dirs`).

    Returns
    -------
    pathlib.Path or None
        The first file found, or None.
    """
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

    Parameters
    ----------
    family : {"sam", "vit"}
        As in :func:`checkpoint_spec`.
    model_type : str
        The registry key, as in :func:`checkpoint_spec`.
    path : str or os.PathLike, optional
        A file, or a folder holding the official file name.
    cache_dir : str or os.PathLike, optional
        The folder searched instead of the default ones.

    Returns
    -------
    pathlib.Path
        The checkpoint file.

    Raises
    ------
    FileNotFoundError
        If the file is nowhere; the message gives the ``fetch-models`` command.
    ValueError
        If ``family`` or ``model_type`` is not in the registry.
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


def checkpoints_available(sam_type: str = PAPER_SAM_MODEL, vit_model: str = PAPER_VIT_MODEL,
                          cache_dir: str | os.PathLike | None = None, sam_checkpoint=None,
                          vit_checkpoint=None) -> bool:
    """True when both checkpoints are on disk (for ``backend="auto"``).

    Parameters
    ----------
    sam_type : str, default "vit_h"
        The SAM registry key (SAM v1 or SAM 2.1).
    vit_model : str, default "vitb14_reg"
        The stage-2 registry key (DINOv2 or DINOv3).
    cache_dir : str or os.PathLike, optional
        The folder searched instead of the default ones.
    sam_checkpoint, vit_checkpoint : str or os.PathLike, optional
        Explicit files (or folders) that replace the cache search, as in
        :func:`resolve_checkpoint`.

    Returns
    -------
    bool
        Whether both files were found (their contents are not checked).

    Raises
    ------
    ValueError
        If ``sam_type`` or ``vit_model`` is not in the registry.
    """
    return (find_checkpoint(checkpoint_spec("sam", sam_type), sam_checkpoint, cache_dir) is not None
            and find_checkpoint(checkpoint_spec("vit", vit_model), vit_checkpoint, cache_dir) is not None)


# ----------------------------------------------------------------------------- loading

def load_state_dict_file(path: str | os.PathLike, what: str, fetch_command: str | None = None) -> dict:
    """``torch.load(path, map_location="cpu", weights_only=True)`` with a one-sentence error.

    A truncated, damaged or non-checkpoint file raises ``ValueError`` naming the file and
    ``what`` was expected (e.g. ``"SAM vit_h"``), instead of a pickle/zip traceback.

    Parameters
    ----------
    path : str or os.PathLike
        The checkpoint file.
    what : str
        The model the file should hold, for messages (e.g. ``"SAM vit_h"``).
    fetch_command : str, optional
        The command that fetches the file again, added to the message.

    Returns
    -------
    dict
        The state dict (parameter name -> tensor), on the CPU.

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file cannot be read as a checkpoint or holds no non-empty dict.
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


def load_checked_state_dict(model, state: dict, file_label: str, expected: str, convert=None):
    """Convert a checkpoint to ``model``'s layout, check that it fits, and load it strictly.

    The tail that the SAM, SAM 2.1, DINOv2 and DINOv3 loaders share; each checks first that
    the file is of the expected kind and variant.

    Parameters
    ----------
    model : torch.nn.Module
        The model to fill.
    state : dict
        Parameter name -> tensor, in the checkpoint's layout.
    file_label : str
        How errors name the source (e.g. the file name).
    expected : str
        The model errors name (e.g. ``"DINOv2 vitb14_reg"``).
    convert : callable, optional
        ``convert(state, model) -> state`` mapping the official layout to the model's (timm's
        ``checkpoint_filter_fn``); None when the layouts are the same.

    Returns
    -------
    torch.nn.Module
        ``model`` itself, with the weights loaded (``strict=True``).

    Raises
    ------
    ValueError
        If the conversion fails, or the converted state does not have exactly ``model``'s keys
        and shapes (the one sentence names the counts and a first offending key).
    """
    if convert is not None:
        try:
            state = convert(dict(state), model)
        except (RuntimeError, ValueError, AssertionError, KeyError) as exc:
            raise ValueError(f"{file_label} could not be converted to the timm layout of {expected} "
                             f"({type(exc).__name__})") from exc
    own = model.state_dict()
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    wrong = [k for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or wrong:
        raise ValueError(f"{file_label} does not fit the expected {expected} model ({len(missing)} missing, "
                         f"{len(unexpected)} unexpected, {len(wrong)} wrongly shaped tensors, e.g. "
                         f"'{(wrong or missing or unexpected)[0]}'); it is probably another model type or variant")
    model.load_state_dict(state, strict=True)
    return model


# ----------------------------------------------------------------------------- model pairs (lesson 05)

#: Pairs the lesson compares: the paper's, a CPU-friendly one, and the newest of both families.
LESSON_PAIRS = (PAPER_PAIR, ("sam2.1_hiera_tiny", "vits14_reg"), ("sam2.1_hiera_large", "dinov3_vitb16"))


@dataclass(frozen=True)
class ModelPairFacts:
    """One row of :func:`model_pair_facts`."""

    pair: str
    patch_size: int
    patch_grid: tuple[int, int]
    licences: str
    weights: str
    in_cache: bool
    is_paper_pair: bool


def descriptor_patch_size(vit_model: str) -> int:
    """The stage-2 ViT's patch size: 16 for DINOv3, 14 for DINOv2 (every step after reads it).

    Parameters
    ----------
    vit_model : str
        The stage-2 registry key, as ``PipelineConfig.vit_model`` takes it.

    Returns
    -------
    int
        16 for a DINOv3 variant, else 14.
    """
    return 16 if vit_model in DINOV3_MODELS else 14


def model_pair_facts(sam_model: str, vit_model: str, image_shape=(480, 640), cache_dir=None) -> ModelPairFacts:
    """What swapping the models behind the roles means for one frame, from the registry (no weights).

    The pipeline is the same for every pair (Algorithm 1, Eq. (1)-(5), tau and the prompts are
    the paper's); ``in_cache`` says whether both files are on this machine (tables leave it out,
    so that a lesson's text does not depend on the machine).

    Parameters
    ----------
    sam_model, vit_model : str
        Registry keys as ``PipelineConfig`` takes them (SAM v1 / SAM 2.1, DINOv2 / DINOv3).
    image_shape : tuple of int, default (480, 640)
        The frame (H, W); the descriptor pads it to a multiple of its patch size.
    cache_dir : str or pathlib.Path, optional
        Where to look for the files (default: the kit's checkpoint folders).

    Returns
    -------
    ModelPairFacts
        The pair's label, patch size and grid, licences, how to get the weights, whether they
        are cached, and whether it is the paper's pair.
    """
    specs = [checkpoint_spec("sam", sam_model), checkpoint_spec("vit", vit_model)]
    k = descriptor_patch_size(vit_model)
    grid = (math.ceil(image_shape[0] / k), math.ceil(image_shape[1] / k))
    licences = " / ".join(dict.fromkeys(s.licence for s in specs))
    weights = "gated: supply the file" if any(s.access for s in specs) else "fetch-models downloads them"
    present = all(find_checkpoint(s, cache_dir=cache_dir) is not None for s in specs)
    return ModelPairFacts(model_pair_label(sam_model, vit_model), k, grid, licences, weights, present,
                          (sam_model, vit_model) == PAPER_PAIR)
