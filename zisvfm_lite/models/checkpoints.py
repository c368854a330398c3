"""The official checkpoints: the registry, where the files live and how they load (downloading: :mod:`.fetch`).

The registry names the *official* files of SAM v1 and SAM 2.1 (family ``"sam"``, the values of
``PipelineConfig.sam_model``) and of DINOv2 and DINOv3 (family ``"vit"``, ``PipelineConfig.vit_model``).
SAM's file names end in the start of the file's **MD5**, while ``torch.hub``'s ``hash_prefix`` checks
the **SHA-256**, so the registry pins the full SHA-256 of each SAM v1 file; Meta publishes no digest
for DINOv2 and SAM 2.1, whose downloads are checked by the CRC-32s of the ``torch.save`` zip archive.
The **DINOv3** weights are **gated** (DINOv3 License, :data:`DINOV3_ACCESS_URL`): ``fetch-models``
refuses with that explanation and the loader takes a local file.

Files are looked for in ``cache_dir`` if given, else ``$ZISVFM_CHECKPOINTS`` (if set), then
``torch.hub.get_dir()/checkpoints``; a file passed explicitly (``checkpoint=...``) always wins.
``python -m zisvfm_lite fetch-models [--sam TYPE] [--vit VARIANT] [--list] [--verify]`` downloads
them (the paper's pair by default). This module imports nothing heavy.
"""
from __future__ import annotations

import logging
import math
import os
import pickle
import zipfile
from dataclasses import dataclass
from pathlib import Path

from ..constants import DINOV2_MODELS, DINOV3_MODELS, PAPER_PAIR, PAPER_SAM_MODEL, PAPER_VIT_MODEL, SAM2_MODELS
from ..validation import check_choice

logger = logging.getLogger(__name__)

#: Environment variable naming a folder of checkpoints; it overrides the default cache.
ENV_VAR = "ZISVFM_CHECKPOINTS"
#: The command that the package's ``__main__`` maps to :func:`~zisvfm_lite.models.fetch.fetch_main`.
FETCH_COMMAND = "python -m zisvfm_lite fetch-models"

_SAM_URL = "https://dl.fbaipublicfiles.com/segment_anything/"
_DINOV2_URL = "https://dl.fbaipublicfiles.com/dinov2/"
SAM2_URL = "https://dl.fbaipublicfiles.com/segment_anything_2/092824/"
DINOV3_ACCESS_URL = "https://ai.meta.com/resources/models-and-libraries/dinov3-downloads/"
DINOV3_LICENSE_URL = "https://ai.meta.com/resources/models-and-libraries/dinov3-license/"
_DINOV3_ACCESS = (f"DINOv3 weights are gated under the DINOv3 License ({DINOV3_LICENSE_URL}); request the "
                  f"download link at {DINOV3_ACCESS_URL} and download the file yourself")


class CheckpointDownloadError(RuntimeError):
    """A download failed, was cut short or did not match its checksum; nothing was kept."""


@dataclass(frozen=True)
class CheckpointSpec:
    """One official checkpoint file.

    Parameters
    ----------
    family : {"sam", "vit"}
        The role: SAM (stages 1 and 3) or the stage-2 ViT.
    model_type : str
        The registry key (``"vit_h"``, ``"vitb14_reg"``, ``"sam2.1_hiera_large"``...).
    filename : str
        The official file name, looked for in the cache folders.
    url : str
        Where the file comes from.
    sha256 : str, optional
        Full SHA-256 of the file, or None when the publisher gives none.
    description : str, default ""
        What the model is, for ``fetch-models --list``.
    size : int, optional
        The file's size in bytes when known (checked for every file already present).
    family_label : str, default "SAM"
        The model family said in messages (``"SAM"``, ``"SAM 2.1"``, ``"DINOv2"``, ``"DINOv3"``).
    access : str, optional
        None for a public download, else how to obtain the file (no download is tried).
    licence : str, default "Apache-2.0"
        The licence of the weights.
    """

    family: str
    model_type: str
    filename: str
    url: str
    sha256: str | None = None
    description: str = ""
    size: int | None = None
    family_label: str = "SAM"
    access: str | None = None
    licence: str = "Apache-2.0"

    @property
    def label(self) -> str:
        return f"{self.family_label} {self.model_type}"

    def fetch_command(self, cache_dir: str | os.PathLike | None = None) -> str:
        """The command that downloads this file (``"python -m zisvfm_lite fetch-models --sam vit_h"``), or for a gated
        file what to do instead.

        Parameters
        ----------
        cache_dir : str or os.PathLike, optional
            A folder to name in the command (``--cache-dir``); None: the default folders.

        Returns
        -------
        str
            The command or instruction.
        """
        if self.access is not None:
            return (f"no download command: {self.access}; then pass {self.family}_checkpoint=PATH or put it in "
                    f"the cache folder as {self.filename}")
        return f"{FETCH_COMMAND} --{self.family} {self.model_type}" + (f" --cache-dir {cache_dir}" if cache_dir else "")


_SAM_FILES = {  # segment-anything README: file, SHA-256, size, about
    "vit_h": ("sam_vit_h_4b8939.pth", "a7bf3b02f3ebf1267aba913ff637d9a2d5c33d3173bb679e46d9f338c26f262e",
              2564550879, "ViT-H/16, 636M parameters, 2.4 GiB (the paper's model)"),
    "vit_l": ("sam_vit_l_0b3195.pth", "3adcc4315b642a4d2101128f611684e8734c41232a17c648ed1693702a49a622",
              1249524607, "ViT-L/16, 308M parameters, 1.2 GiB"),
    "vit_b": ("sam_vit_b_01ec64.pth", "ec2df62732614e57411cdcf32a23ffdf28910380d03139ee0f4fcbe91eb8c912",
              375042383, "ViT-B/16, 91M parameters, 358 MiB"),
}
#: Official SAM checkpoints (segment-anything README), keyed by ``sam_model_registry`` type.
SAM_CHECKPOINTS: dict[str, CheckpointSpec] = {
    key: CheckpointSpec("sam", key, file, _SAM_URL + file, sha256=sha, size=size, description=f"SAM {about}")
    for key, (file, sha, size, about) in _SAM_FILES.items()}

_TIMM_WIDTHS = {"s": "small", "b": "base", "l": "large", "g": "giant"}
#: DINOv2 variants: registry name -> timm architecture name.
DINOV2_VARIANTS: dict[str, str] = {
    k: f"vit_{_TIMM_WIDTHS[k[3]]}_patch14{'_reg4' if k.endswith('_reg') else ''}_dinov2" for k in DINOV2_MODELS}
_DINOV2_SIZES = {"vits14": "ViT-S/14, 21M", "vitb14": "ViT-B/14, 86M", "vitl14": "ViT-L/14, 300M",
                 "vitg14": "ViT-g/14, 1.1B"}


def _dinov2_spec(variant: str) -> CheckpointSpec:
    arch, registers = variant.split("_")[0], variant.endswith("_reg")
    filename = f"dinov2_{arch}{'_reg4' if registers else ''}_pretrain.pth"
    about = f"DINOv2 {_DINOV2_SIZES[arch]} parameters{' with 4 registers' if registers else ''}"
    paper = " (the paper's model)" if variant == PAPER_VIT_MODEL else ""
    return CheckpointSpec("vit", variant, filename, f"{_DINOV2_URL}dinov2_{arch}/{filename}", family_label="DINOv2",
                          description=about + paper)


#: Official DINOv2 hub checkpoints (facebookresearch/dinov2 ``hubconf``), keyed like DINOV2_VARIANTS.
DINOV2_CHECKPOINTS: dict[str, CheckpointSpec] = {v: _dinov2_spec(v) for v in DINOV2_MODELS}

_SAM2_SIZES = {"tiny": "Hiera-T, 38.9M", "small": "Hiera-S, 46M", "base_plus": "Hiera-B+, 80.8M",
               "large": "Hiera-L, 224.4M"}  # as the sam2 README gives them
#: SAM 2.1 registry (family "sam"), keyed like ``PipelineConfig.sam_model``.
SAM2_CHECKPOINTS: dict[str, CheckpointSpec] = {
    key: CheckpointSpec("sam", key, f"{key}.pt", f"{SAM2_URL}{key}.pt", family_label="SAM 2.1",
                        description=f"SAM 2.1 {_SAM2_SIZES[key.removeprefix('sam2.1_hiera_')]} parameters (Apache-2.0)")
    for key in SAM2_MODELS}

#: DINOv3 variants: key -> (timm architecture, file's hash suffix, parameters). timm's ``_qkvb`` models keep the
#: official q/v biases (the k bias masked to zero, as ``LinearKMaskedBias``), so every official file loads exactly.
_DINOV3_FILES = {
    "dinov3_vits16": ("vit_small_patch16_dinov3_qkvb", "08c60483", "ViT-S/16, 21M"),
    "dinov3_vits16plus": ("vit_small_plus_patch16_dinov3_qkvb", "4057cbaa", "ViT-S+/16, 29M"),
    "dinov3_vitb16": ("vit_base_patch16_dinov3_qkvb", "73cec8be", "ViT-B/16, 86M"),
    "dinov3_vitl16": ("vit_large_patch16_dinov3_qkvb", "8aa4cbdd", "ViT-L/16, 300M"),
    "dinov3_vith16plus": ("vit_huge_plus_patch16_dinov3_qkvb", "7c1da9a5", "ViT-H+/16, 840M"),
}
#: DINOv3 variant -> timm architecture name.
DINOV3_VARIANTS: dict[str, str] = {k: _DINOV3_FILES[k][0] for k in DINOV3_MODELS}
#: DINOv3 registry (family "vit", the stage-2 role), keyed like ``PipelineConfig.vit_model``.
DINOV3_CHECKPOINTS: dict[str, CheckpointSpec] = {
    key: CheckpointSpec("vit", key, f"{key}_pretrain_lvd1689m-{suffix}.pth", DINOV3_ACCESS_URL, family_label="DINOv3",
                        description=f"DINOv3 {about} parameters, 4 registers; GATED (DINOv3 License): "
                                    "pass a local file", access=_DINOV3_ACCESS, licence="DINOv3 License")
    for key, (_, suffix, about) in _DINOV3_FILES.items()}


def all_checkpoints(family: str) -> dict[str, CheckpointSpec]:
    """Every registry entry of one role: ``"sam"`` (SAM v1, then SAM 2.1) or ``"vit"`` (DINOv2, then DINOv3).

    Parameters
    ----------
    family : {"sam", "vit"}
        The role.

    Returns
    -------
    dict of str to CheckpointSpec
        Registry key -> entry.
    """
    if check_choice(family, "family", ("sam", "vit")) == "sam":
        return {**SAM_CHECKPOINTS, **SAM2_CHECKPOINTS}
    return {**DINOV2_CHECKPOINTS, **DINOV3_CHECKPOINTS}


def checkpoint_spec(family: str, model_type: str) -> CheckpointSpec:
    """The registry entry of ``family`` (``"sam"``/``"vit"``) and ``model_type``; ValueError if there is none.

    Parameters
    ----------
    family : {"sam", "vit"}
        The role.
    model_type : str
        A registry key of that role.

    Returns
    -------
    CheckpointSpec
        The registry entry.
    """
    table = all_checkpoints(family)
    return table[check_choice(model_type, f"{family}_model", table)]


def model_pair_label(sam_model: str, vit_model: str) -> str:
    """A short name of a (stage 1/3 model, stage 2 model) pair, e.g. ``"SAM 2.1 hiera_large + DINOv3 vitb16"``.

    Parameters
    ----------
    sam_model, vit_model : str
        ``PipelineConfig.sam_model`` and ``PipelineConfig.vit_model``.

    Returns
    -------
    str
        The label, for tables.
    """
    sam = f"SAM 2.1 {sam_model.removeprefix('sam2.1_')}" if sam_model in SAM2_MODELS else f"SAM {sam_model}"
    vit = f"DINOv3 {vit_model.removeprefix('dinov3_')}" if vit_model in DINOV3_MODELS else f"DINOv2 {vit_model}"
    return f"{sam} + {vit}"


_CPU_NOTICE_GIVEN = False


def resolve_device(device=None):
    """The ``torch.device`` asked for, else CUDA when present, else the CPU (logged once: it is slow).

    Parameters
    ----------
    device : str or torch.device, optional
        E.g. ``"cuda"``, ``"cuda:1"`` or ``"cpu"``; a bad name, or CUDA where there is none, raises ValueError.

    Returns
    -------
    torch.device
        The device the models go to.
    """
    import torch

    global _CPU_NOTICE_GIVEN
    try:
        device = torch.device(device or ("cuda" if torch.cuda.is_available() else "cpu"))
    except (RuntimeError, TypeError) as exc:
        raise ValueError(f"device: expected a torch device such as 'cuda' or 'cpu', got {device!r}") from exc
    if device.type == "cuda" and not torch.cuda.is_available():
        raise ValueError(f"device: {device} was asked for but no CUDA device is available (use 'cpu' or None)")
    if device.type == "cpu" and not _CPU_NOTICE_GIVEN:
        _CPU_NOTICE_GIVEN = True
        logger.warning("zisvfm_lite: running SAM/DINOv2 on the CPU; this works but is slow "
                       "(tens of seconds to minutes per frame with SAM ViT-H).")
    return device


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
        When given, the only folder; else ``$ZISVFM_CHECKPOINTS`` (when set), then ``torch.hub.get_dir()/checkpoints``.

    Returns
    -------
    list of pathlib.Path
        The folders (a folder named that is a file raises ValueError naming the option or variable).
    """
    env = os.environ.get(ENV_VAR)
    named = [(cache_dir, "cache_dir (--cache-dir)")] if cache_dir is not None else [(env, f"${ENV_VAR}")] if env else []
    for path, name in named:
        if Path(path).expanduser().is_file():
            raise ValueError(f"{name} = {path}: is a file, not a folder of checkpoints; point {name.split()[0]} at a "
                             "folder (the downloads go there)" + (f", or unset {ENV_VAR}" if ENV_VAR in name else ""))
    return [Path(path).expanduser() for path, _ in named] + ([default_cache_dir()] if cache_dir is None else [])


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
        The first file found.
    """
    if path is not None:
        path = Path(path).expanduser()
        candidates = [path / spec.filename if path.is_dir() else path]
    else:
        candidates = [folder / spec.filename for folder in checkpoint_dirs(cache_dir)]
    return next((c for c in candidates if c.is_file()), None)


def resolve_checkpoint(family: str, model_type: str, path: str | os.PathLike | None = None,
                       cache_dir: str | os.PathLike | None = None) -> Path:
    """Return the path of a checkpoint, or raise ``FileNotFoundError`` saying how to fetch it.

    Parameters
    ----------
    family, model_type : str
        The registry entry, as in :func:`checkpoint_spec`.
    path : str or os.PathLike, optional
        A file, or a folder holding the official file name; it replaces the search.
    cache_dir : str or os.PathLike, optional
        The folder searched instead of the default ones (:func:`checkpoint_dirs`).

    Returns
    -------
    pathlib.Path
        The checkpoint file.

    Raises
    ------
    FileNotFoundError
        If the file is nowhere; the message gives the ``fetch-models`` command.
    """
    spec = checkpoint_spec(family, model_type)
    found = find_checkpoint(spec, path, cache_dir)
    if found is not None:
        return found
    where = str(Path(path).expanduser()) if path is not None else ", ".join(map(str, checkpoint_dirs(cache_dir)))
    raise FileNotFoundError(
        f"{spec.label} checkpoint '{spec.filename}' not found (looked in: {where}); fetch it with: "
        f"{spec.fetch_command(cache_dir)}  (or set {ENV_VAR} to a folder that holds it)")


def checkpoints_available(sam_type: str = PAPER_SAM_MODEL, vit_model: str = PAPER_VIT_MODEL,
                          cache_dir: str | os.PathLike | None = None, sam_checkpoint=None,
                          vit_checkpoint=None) -> bool:
    """True when both checkpoints are on disk (for ``backend="auto"``; their contents are not checked).

    Parameters
    ----------
    sam_type, vit_model : str
        The SAM (v1 or 2.1) and stage-2 (DINOv2 or DINOv3) registry keys.
    cache_dir : str or os.PathLike, optional
        The folder searched instead of the default ones.
    sam_checkpoint, vit_checkpoint : str or os.PathLike, optional
        Explicit files (or folders) that replace the search, as in :func:`resolve_checkpoint`.

    Returns
    -------
    bool
        Whether both files were found.
    """
    return (find_checkpoint(checkpoint_spec("sam", sam_type), sam_checkpoint, cache_dir) is not None
            and find_checkpoint(checkpoint_spec("vit", vit_model), vit_checkpoint, cache_dir) is not None)


def load_state_dict_file(path: str | os.PathLike, what: str, fetch_command: str | None = None) -> dict:
    """``torch.load(path, map_location="cpu", weights_only=True)``; a damaged file raises a one-sentence ValueError.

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


def load_official(family: str, model_type: str, build, fit: tuple, checkpoint=None, cache_dir=None, device=None,
                  convert=None, early: bool = True):
    """Find and read the official file of a registry entry, check that it fits, build the model and load it.

    Parameters
    ----------
    family, model_type : str
        The registry entry.
    build : callable
        ``build()``: the model, randomly initialised.
    fit : tuple
        The family's ``(key, signature, types)`` (:func:`check_fits`).
    checkpoint, cache_dir, device, convert : optional
        As in :func:`resolve_checkpoint` (``path``), :func:`resolve_device` and :func:`load_checked_state_dict`.
    early : bool, default True
        Check the file before building (a big model fails fast); False for a model built smaller than the registry's.

    Returns
    -------
    torch.nn.Module
        The model in eval mode on ``device`` (weights from the file's ``"model"`` entry when it wraps them).
    """
    spec = checkpoint_spec(family, model_type)
    path = resolve_checkpoint(family, model_type, checkpoint, cache_dir)
    state = load_state_dict_file(path, spec.label, spec.fetch_command(cache_dir))
    state = state.get("model", state)
    if early and model_type in fit[2]:
        check_fits(state, fit, fit[2][model_type], path.name, spec.family_label, model_type)
    model = load_checked_state_dict(build(), state, fit, spec.family_label, path.name, model_type, convert)
    return model.to(resolve_device(device)).eval()


def check_fits(state: dict, fit: tuple, own: str, file_label: str, family: str, expected: str) -> None:
    """One-sentence ValueError unless ``state`` is a ``family`` checkpoint with the signature ``own``.

    Parameters
    ----------
    state : dict
        The checkpoint's state dict.
    fit : tuple
        The family's ``(key, signature, types)``: a tensor all its files hold; ``signature(state)``,
        the shapes that tell its variants apart (official and model layouts alike); and registry
        type -> signature.
    own : str
        The signature expected.
    file_label, family, expected : str
        The file, family (``"SAM 2.1"``...) and type (``"sam2.1_hiera_large"``...) that messages name.
    """
    key, signature, _ = fit
    if key not in state:
        raise ValueError(f"{file_label} is not a {family} checkpoint (no {key!r}); expected {family} {expected}")
    found = signature(state)
    if found != own:
        name = known_type(fit, found, None)
        raise ValueError(f"{file_label} holds {family} {name + ' ' if name else ''}weights ({found}), not the "
                         f"expected {family} {expected} ({own})")


def known_type(fit: tuple, signature: str, default: str | None) -> str | None:
    """The registry type of ``fit`` (:func:`check_fits`) with the given ``signature``, else ``default``.

    Parameters
    ----------
    fit : tuple
        The family's ``(key, signature, types)``.
    signature : str
        What ``fit[1]`` gave.
    default : str or None
        The answer when no type matches.

    Returns
    -------
    str or None
        The type.
    """
    return next((name for name, known in fit[2].items() if known == signature), default)


def load_checked_state_dict(model, state: dict, fit: tuple, family: str, file_label: str = "state dict",
                            expected: str | None = None, convert=None):
    """Check that a checkpoint is of ``model``'s family and variant, convert it to its layout, load it strictly.

    Parameters
    ----------
    model : torch.nn.Module
        The model to fill.
    state : dict
        Parameter name -> tensor, in the checkpoint's layout.
    fit : tuple
        The family's ``(key, signature, types)`` (:func:`check_fits`).
    family : str
        The family said in messages (``"SAM"``, ``"SAM 2.1"``, ``"DINOv2"``, ``"DINOv3"``).
    file_label : str, default "state dict"
        How errors name the source (e.g. the file name).
    expected : str, optional
        The type errors name (default: ``model``'s).
    convert : callable, optional
        ``convert(state, model) -> state``, the official layout to the model's (timm's ``checkpoint_filter_fn``).

    Returns
    -------
    torch.nn.Module
        ``model`` itself, with the weights loaded (``strict=True``).

    Raises
    ------
    ValueError
        If the file is of another family or variant, or does not convert, or lacks or adds tensors.
    """
    own = model.state_dict()
    signature = fit[1](own)
    expected = expected or known_type(fit, signature, signature)
    check_fits(state, fit, signature, file_label, family, expected)
    if convert is not None:
        try:
            state = convert(dict(state), model)
        except (RuntimeError, ValueError, AssertionError, KeyError) as exc:
            raise ValueError(f"{file_label} could not be converted to the timm layout of {family} {expected} "
                             f"({type(exc).__name__})") from exc
    missing = [k for k in own if k not in state]
    unexpected = [k for k in state if k not in own]
    wrong = [k for k in own if k in state and tuple(state[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or wrong:
        raise ValueError(f"{file_label} does not fit the expected {family} {expected} model ({len(missing)} missing, "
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


def model_pair_facts(sam_model: str, vit_model: str, image_shape=(480, 640), cache_dir=None) -> ModelPairFacts:
    """What swapping the models behind the roles means for one frame, from the registry (no weights).

    Parameters
    ----------
    sam_model, vit_model : str
        Registry keys as ``PipelineConfig`` takes them (SAM v1 / SAM 2.1, DINOv2 / DINOv3).
    image_shape : tuple of int, default (480, 640)
        The frame (H, W); the descriptor pads it to a multiple of its patch size.
    cache_dir : str or pathlib.Path, optional
        Where to look for the files (``in_cache``, which tables leave out: it depends on the machine).

    Returns
    -------
    ModelPairFacts
        The pair's label, patch size and grid, licences, how to get the weights, whether they
        are cached, and whether it is the paper's pair (the pipeline itself is the same for all).
    """
    specs = [checkpoint_spec("sam", sam_model), checkpoint_spec("vit", vit_model)]
    k = 16 if vit_model in DINOV3_MODELS else 14  # the stage-2 ViT's patch size
    grid = (math.ceil(image_shape[0] / k), math.ceil(image_shape[1] / k))
    licences = " / ".join(dict.fromkeys(s.licence for s in specs))
    weights = "gated: supply the file" if any(s.access for s in specs) else "fetch-models downloads them"
    present = all(find_checkpoint(s, cache_dir=cache_dir) is not None for s in specs)
    return ModelPairFacts(model_pair_label(sam_model, vit_model), k, grid, licences, weights, present,
                          (sam_model, vit_model) == PAPER_PAIR)
