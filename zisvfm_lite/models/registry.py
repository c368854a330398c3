"""The registry of the official checkpoints: SAM v1, SAM 2.1 (stages 1 and 3), DINOv2 and DINOv3 (stage 2).

Each entry names one official file, where it comes from and how it is checked; finding and
loading files is :mod:`.checkpoints`, downloading :mod:`.fetch`. The keys are the values of
``PipelineConfig.sam_model`` (family ``"sam"``) and ``PipelineConfig.vit_model`` (family
``"vit"``, the stage-2 role), listed in :mod:`zisvfm_lite.constants`; so
``PipelineConfig(sam_model="sam2.1_hiera_large", vit_model="dinov3_vitb16")`` needs nothing else.

About the hashes: the suffix in SAM's file names (``sam_vit_h_4b8939.pth``) is the start of
the file's **MD5**, while ``torch.hub``'s ``hash_prefix`` check is on the **SHA-256**; passing
``"4b8939"`` as ``hash_prefix`` would therefore reject the genuine file. The registry pins the
full SHA-256 of each official SAM v1 file. Meta publishes no digest for the DINOv2 and SAM 2.1
files, so those are checked after download by testing every member's CRC-32 of the zip archive
that ``torch.save`` writes.

* **SAM 2.1** (facebookresearch/sam2, ``checkpoints/download_ckpts.sh``): public files on
  ``dl.fbaipublicfiles.com/segment_anything_2/092824/``, Apache-2.0.
* **DINOv3** (facebookresearch/dinov3): the weights are **gated** and under the *DINOv3
  License* (not Apache-2.0): Meta e-mails a personal download link after a request at
  :data:`DINOV3_ACCESS_URL`. No public URL exists, so ``fetch-models`` refuses with that
  explanation, and the loader takes a local file: ``vit_checkpoint=PATH`` or the official
  file name in the cache folder.

This module imports nothing heavy (``backend="auto"`` and the lessons read it without torch).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from ..constants import DINOV2_MODELS, DINOV3_MODELS, PAPER_VIT_MODEL, SAM2_MODELS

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
        None for a public download, else the sentence that says how to obtain the file (no
        download is tried).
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
        """The exact command that downloads this file, or for a gated file what to do instead.

        Parameters
        ----------
        cache_dir : str or os.PathLike, optional
            A folder to name in the command (``--cache-dir``); None: the default folders.

        Returns
        -------
        str
            E.g. ``"python -m zisvfm_lite fetch-models --sam vit_h"``.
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

#: DINOv3 variants: registry key -> (timm architecture, official file's hash suffix, parameters). timm's
#: ``_qkvb`` architectures keep the q/v biases of the official checkpoints (the k bias is masked to
#: zero there, as in the official ``LinearKMaskedBias``), so every official file loads exactly.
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
    """Every registry entry of one role.

    Parameters
    ----------
    family : {"sam", "vit"}
        SAM (stages 1 and 3: SAM v1 then SAM 2.1) or the stage-2 ViT (DINOv2 then DINOv3).

    Returns
    -------
    dict of str to CheckpointSpec
        Registry key -> entry.

    Raises
    ------
    ValueError
        If ``family`` is neither.
    """
    if family == "sam":
        return {**SAM_CHECKPOINTS, **SAM2_CHECKPOINTS}
    if family == "vit":
        return {**DINOV2_CHECKPOINTS, **DINOV3_CHECKPOINTS}
    raise ValueError(f"family: expected 'sam' or 'vit', got {family!r}")


def checkpoint_spec(family: str, model_type: str) -> CheckpointSpec:
    """The registry entry of ``family`` (``"sam"``/``"vit"``) and ``model_type``.

    Parameters
    ----------
    family : {"sam", "vit"}
        The role, as in :func:`all_checkpoints`.
    model_type : str
        A registry key of that role.

    Returns
    -------
    CheckpointSpec
        The registry entry.

    Raises
    ------
    ValueError
        If ``family`` or ``model_type`` is not in the registry.
    """
    table = all_checkpoints(family)
    if model_type not in table:
        raise ValueError(f"{family}_model: expected one of {sorted(table)}, got {model_type!r}")
    return table[model_type]


def model_pair_label(sam_model: str, vit_model: str) -> str:
    """A short human-readable name of a (stage 1/3 model, stage 2 model) pair, for tables.

    Parameters
    ----------
    sam_model : str
        ``PipelineConfig.sam_model`` (SAM v1 or SAM 2.1 registry key).
    vit_model : str
        ``PipelineConfig.vit_model`` (DINOv2 or DINOv3 registry key).

    Returns
    -------
    str
        E.g. ``"SAM vit_h + DINOv2 vitb14_reg"`` or ``"SAM 2.1 hiera_large + DINOv3 vitb16"``.
    """
    sam = f"SAM 2.1 {sam_model.removeprefix('sam2.1_')}" if sam_model in SAM2_MODELS else f"SAM {sam_model}"
    vit = f"DINOv3 {vit_model.removeprefix('dinov3_')}" if vit_model in DINOV3_MODELS else f"DINOv2 {vit_model}"
    return f"{sam} + {vit}"
