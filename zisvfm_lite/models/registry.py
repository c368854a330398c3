"""The registry of the official checkpoints: SAM v1, SAM 2.1 (stages 1 and 3), DINOv2 and DINOv3 (stage 2).

Each entry names one official file, where it comes from and how it is checked; finding and
loading files is :mod:`.checkpoints`, downloading :mod:`.fetch`. A SAM 2.1 type is a
``sam_model_type`` (family ``"sam"``), a DINOv3 variant a ``dinov2_variant`` (family ``"dinov2"``,
the stage-2 role), so ``PipelineConfig(sam_model_type="sam2.1_hiera_large",
dinov2_variant="dinov3_vitb16")`` needs nothing else.

About the hashes: the suffix in SAM's file names (``sam_vit_h_4b8939.pth``) is the start of
the file's **MD5**, while ``torch.hub``'s ``hash_prefix`` check is on the **SHA-256**; passing
``"4b8939"`` as ``hash_prefix`` would therefore reject the genuine file. The registry pins the
full SHA-256 of each official SAM v1 file and keeps the MD5 prefix for reference. Meta
publishes no digest for the DINOv2 and SAM 2.1 files, so those are checked after download by
testing every member's CRC-32 of the zip archive that ``torch.save`` writes.

* **SAM 2.1** (facebookresearch/sam2, ``checkpoints/download_ckpts.sh``): public files on
  ``dl.fbaipublicfiles.com/segment_anything_2/092824/``, Apache-2.0.
* **DINOv3** (facebookresearch/dinov3): the weights are **gated** and under the *DINOv3
  License* (not Apache-2.0): Meta e-mails a personal download link after a request at
  :data:`DINOV3_ACCESS_URL`. No public URL exists, so ``fetch-models`` refuses with that
  explanation, and the loader takes a local file: ``dinov2_checkpoint=PATH`` or the official
  file name in the cache folder. The 8-hex suffix of each file name is kept for reference only.

This module imports nothing heavy (the pipeline's config validation reads it).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

#: The command that the package's ``__main__`` maps to :func:`fetch_main`.
FETCH_COMMAND = "python -m zisvfm_lite fetch-models"

_SAM_URL = "https://dl.fbaipublicfiles.com/segment_anything/"
_DINOV2_URL = "https://dl.fbaipublicfiles.com/dinov2/"


@dataclass(frozen=True)
class CheckpointSpec:
    """One official checkpoint file.

    Parameters
    ----------
    family : {"sam", "dinov2"}
        ``"sam"`` or ``"dinov2"``.
    model_type : str
        The registry key (``"vit_h"``, ``"vitb14_reg"``...).
    filename : str
        The official file name, looked for in the cache folders.
    url : str
        Where the file comes from.
    sha256 : str, optional
        Full SHA-256 of the file, or None when the publisher gives none.
    md5_prefix : str, optional
        The MD5 start that SAM's file names carry (reference only).
    description : str, default ""
        What the model is, for ``fetch-models --list``.
    size : int, optional
        The file's size in bytes when known (checked for every file already present).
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
        """The exact command that downloads this file.

        Parameters
        ----------
        cache_dir : str or os.PathLike, optional
            A folder to name in the command (``--cache-dir``); None: the default folders.

        Returns
        -------
        str
            E.g. ``"python -m zisvfm_lite fetch-models --sam vit_h"``.
        """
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


SAM2_URL = "https://dl.fbaipublicfiles.com/segment_anything_2/092824/"
DINOV3_ACCESS_URL = "https://ai.meta.com/resources/models-and-libraries/dinov3-downloads/"
DINOV3_LICENSE_URL = "https://ai.meta.com/resources/models-and-libraries/dinov3-license/"


@dataclass(frozen=True)
class SAM2DINOv3Spec(CheckpointSpec):
    """A :class:`CheckpointSpec` that names its own model family and, if gated, how to get it.

    The fields of :class:`CheckpointSpec` come first; these three follow.

    Parameters
    ----------
    family_label : str, default ""
        ``"SAM 2.1"`` or ``"DINOv3"`` (said in messages).
    access : str, optional
        None for a public download, else the sentence that says how to obtain the file (no
        download is tried).
    licence : str, default ""
        The licence of the weights.
    """

    family_label: str = ""
    access: str | None = None
    licence: str = ""

    @property
    def label(self) -> str:
        return f"{self.family_label} {self.model_type}"

    def fetch_command(self, cache_dir: str | os.PathLike | None = None) -> str:
        """The download command, or for a gated file what to do instead.

        Parameters
        ----------
        cache_dir : str or os.PathLike, optional
            A folder to name in the command (public files only; see
            :meth:`CheckpointSpec.fetch_command`).

        Returns
        -------
        str
            The command, or the sentence saying how to obtain the gated file and where to put it.
        """
        if self.access is None:
            return super().fetch_command(cache_dir)
        option = "sam_checkpoint" if self.family == "sam" else "dinov2_checkpoint"
        return (f"no download command: {self.access}; then pass {option}=PATH or put it in the cache folder "
                f"as {self.filename}")


#: SAM 2.1 types: registry key -> (hydra config inside the sam2 package, official file, name and
#: parameters as the sam2 README gives them).
SAM2_MODELS: dict[str, tuple[str, str, str]] = {
    "sam2.1_hiera_tiny": ("configs/sam2.1/sam2.1_hiera_t.yaml", "sam2.1_hiera_tiny.pt", "Hiera-T, 38.9M"),
    "sam2.1_hiera_small": ("configs/sam2.1/sam2.1_hiera_s.yaml", "sam2.1_hiera_small.pt", "Hiera-S, 46M"),
    "sam2.1_hiera_base_plus": ("configs/sam2.1/sam2.1_hiera_b+.yaml", "sam2.1_hiera_base_plus.pt",
                               "Hiera-B+, 80.8M"),
    "sam2.1_hiera_large": ("configs/sam2.1/sam2.1_hiera_l.yaml", "sam2.1_hiera_large.pt", "Hiera-L, 224.4M"),
}

#: DINOv3 variants: registry key -> (timm architecture, official file, parameters). timm's
#: ``_qkvb`` architectures keep the q/v biases of the official checkpoints (the k bias is
#: masked to zero there, as in the official ``LinearKMaskedBias``), so every official file loads
#: exactly. Not listed: ViT-7B/16 (6.7B parameters, too large for this kit) and the
#: satellite (SAT-493M) models.
DINOV3_MODELS: dict[str, tuple[str, str, str]] = {
    "dinov3_vits16": ("vit_small_patch16_dinov3_qkvb", "dinov3_vits16_pretrain_lvd1689m-08c60483.pth",
                      "ViT-S/16, 21M"),
    "dinov3_vits16plus": ("vit_small_plus_patch16_dinov3_qkvb", "dinov3_vits16plus_pretrain_lvd1689m-4057cbaa.pth",
                          "ViT-S+/16, 29M"),
    "dinov3_vitb16": ("vit_base_patch16_dinov3_qkvb", "dinov3_vitb16_pretrain_lvd1689m-73cec8be.pth",
                      "ViT-B/16, 86M"),
    "dinov3_vitl16": ("vit_large_patch16_dinov3_qkvb", "dinov3_vitl16_pretrain_lvd1689m-8aa4cbdd.pth",
                      "ViT-L/16, 300M"),
    "dinov3_vith16plus": ("vit_huge_plus_patch16_dinov3_qkvb", "dinov3_vith16plus_pretrain_lvd1689m-7c1da9a5.pth",
                          "ViT-H+/16, 840M"),
}

#: DINOv3 variant -> timm architecture name.
DINOV3_VARIANTS: dict[str, str] = {k: v[0] for k, v in DINOV3_MODELS.items()}

_DINOV3_ACCESS = (f"DINOv3 weights are gated under the DINOv3 License ({DINOV3_LICENSE_URL}); request the "
                  f"download link at {DINOV3_ACCESS_URL} and download the file yourself")


def _sam2_spec(model_type: str) -> SAM2DINOv3Spec:
    _, filename, about = SAM2_MODELS[model_type]
    return SAM2DINOv3Spec("sam", model_type, filename, SAM2_URL + filename,
                               description=f"SAM 2.1 {about} parameters (Apache-2.0)",
                               family_label="SAM 2.1", licence="Apache-2.0")


def _dinov3_spec(variant: str) -> SAM2DINOv3Spec:
    _, filename, about = DINOV3_MODELS[variant]
    return SAM2DINOv3Spec("dinov2", variant, filename, DINOV3_ACCESS_URL,
                               description=f"DINOv3 {about} parameters, 4 registers; GATED (DINOv3 License): "
                                           "pass a local file",
                               family_label="DINOv3", access=_DINOV3_ACCESS, licence="DINOv3 License")


#: SAM 2.1 registry (family "sam"), keyed like ``PipelineConfig.sam_model_type``.
SAM2_CHECKPOINTS: dict[str, SAM2DINOv3Spec] = {t: _sam2_spec(t) for t in SAM2_MODELS}

#: DINOv3 registry (family "dinov2", the stage-2 role), keyed like ``PipelineConfig.dinov2_variant``.
DINOV3_CHECKPOINTS: dict[str, SAM2DINOv3Spec] = {v: _dinov3_spec(v) for v in DINOV3_MODELS}

#: Both, by family, as :func:`zisvfm_lite.models.checkpoints.checkpoint_spec` looks them up.
NEWER_CHECKPOINTS: dict[str, dict[str, SAM2DINOv3Spec]] = {"sam": SAM2_CHECKPOINTS,
                                                                "dinov2": DINOV3_CHECKPOINTS}


def is_sam2_type(sam_type) -> bool:
    """True for a SAM 2.1 registry key (``"sam2.1_hiera_large"``...).

    Parameters
    ----------
    sam_type : object
        A ``PipelineConfig.sam_model_type``; anything that is not a str gives False.

    Returns
    -------
    bool
    """
    return isinstance(sam_type, str) and sam_type in SAM2_CHECKPOINTS


def is_dinov3_variant(variant) -> bool:
    """True for a DINOv3 registry key (``"dinov3_vitb16"``...).

    Parameters
    ----------
    variant : object
        A ``PipelineConfig.dinov2_variant``; anything that is not a str gives False.

    Returns
    -------
    bool
    """
    return isinstance(variant, str) and variant in DINOV3_CHECKPOINTS


def sam2_dinov3_specs(family: str | None = None) -> dict[str, SAM2DINOv3Spec]:
    """The SAM 2.1 (``family="sam"``) or DINOv3 (``"dinov2"``) entries; both when None.

    Parameters
    ----------
    family : {"sam", "dinov2"}, optional
        Which registry; None gives both, any other value an empty dict.

    Returns
    -------
    dict of str to SAM2DINOv3Spec
        Registry key -> entry.
    """
    if family is None:
        return {**SAM2_CHECKPOINTS, **DINOV3_CHECKPOINTS}
    return NEWER_CHECKPOINTS.get(family, {})


def refuse_gated_download(spec: CheckpointSpec) -> None:
    """Raise :class:`CheckpointDownloadError` saying how to get ``spec`` when it has no public download.

    Parameters
    ----------
    spec : CheckpointSpec
        The entry about to be downloaded; one without an ``access`` sentence (every
        :class:`CheckpointSpec`, a public :class:`SAM2DINOv3Spec`) passes.

    Raises
    ------
    CheckpointDownloadError
        If ``spec.access`` is set (a gated file: DINOv3).
    """
    access = getattr(spec, "access", None)
    if access:
        raise CheckpointDownloadError(f"{spec.label} ({spec.filename}) cannot be fetched by {FETCH_COMMAND}: {access}, "
                         f"then pass it as a local file or put it in the cache folder")


#: The model pair of the paper (Sec. IV-A): the only pair its published numbers are for.


def model_pair_label(sam_model_type: str, dinov2_variant: str) -> str:
    """A short human-readable name of a (stage 1/3 model, stage 2 model) pair, for tables.

    Parameters
    ----------
    sam_model_type : str
        ``PipelineConfig.sam_model_type`` (SAM v1 or SAM 2.1 registry key).
    dinov2_variant : str
        ``PipelineConfig.dinov2_variant`` (DINOv2 or DINOv3 registry key).

    Returns
    -------
    str
        E.g. ``"SAM vit_h + DINOv2 vitb14_reg"`` or ``"SAM 2.1 hiera_large + DINOv3 vitb16"``.
    """
    sam = (f"SAM 2.1 {sam_model_type.removeprefix('sam2.1_')}" if is_sam2_type(sam_model_type)
           else f"SAM {sam_model_type}")
    desc = (f"DINOv3 {dinov2_variant.removeprefix('dinov3_')}" if is_dinov3_variant(dinov2_variant)
            else f"DINOv2 {dinov2_variant}")
    return f"{sam} + {desc}"


def checkpoint_spec(family: str, model_type: str) -> CheckpointSpec:
    """The registry entry of ``family`` (``"sam"``/``"dinov2"``) and ``model_type``.

    Parameters
    ----------
    family : {"sam", "dinov2"}
        The role: SAM (stages 1 and 3; SAM v1 or SAM 2.1) or the stage-2 descriptor (DINOv2
        or DINOv3).
    model_type : str
        A key of :data:`SAM_CHECKPOINTS` / :data:`DINOV2_CHECKPOINTS` or of the SAM 2.1 /
        DINOv3 registries below.

    Returns
    -------
    CheckpointSpec
        The registry entry.

    Raises
    ------
    ValueError
        If ``family`` or ``model_type`` is not in the registry.
    """
    table = {"sam": SAM_CHECKPOINTS, "dinov2": DINOV2_CHECKPOINTS}.get(family)
    if table is None:
        raise ValueError(f"family: expected 'sam' or 'dinov2', got {family!r}")
    table = {**table, **sam2_dinov3_specs(family)}
    if model_type not in table:
        raise ValueError(f"{'sam_type' if family == 'sam' else 'dinov2_variant'}: expected one of "
                         f"{sorted(table)}, got {model_type!r}")
    return table[model_type]
