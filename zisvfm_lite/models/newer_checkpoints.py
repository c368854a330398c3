"""Registry entries of the newer foundation models: SAM 2.1 (stages 1 and 3) and DINOv3 (stage 2).

They sit beside the SAM v1 / DINOv2 tables of :mod:`.checkpoints` and are found by the same
functions (``checkpoint_spec``, ``resolve_checkpoint``, ``fetch-models``): a SAM 2.1 type is
a ``sam_model_type`` (family ``"sam"``), a DINOv3 variant a ``dinov2_variant`` (family
``"dinov2"``, the stage-2 role), so ``PipelineConfig(sam_model_type="sam2.1_hiera_large",
dinov2_variant="dinov3_vitb16")`` needs nothing else.

* **SAM 2.1** (facebookresearch/sam2, ``checkpoints/download_ckpts.sh``): public files on
  ``dl.fbaipublicfiles.com/segment_anything_2/092824/``, Apache-2.0. Meta publishes no digest,
  so a download is checked as the DINOv2 files are (the zip archive's CRC-32s).
* **DINOv3** (facebookresearch/dinov3): the weights are **gated** and under the *DINOv3
  License* (not Apache-2.0): Meta e-mails a personal download link after a request at
  :data:`DINOV3_ACCESS_URL` (the Hugging Face copies ``facebook/dinov3-*`` are gated too). No
  public URL exists, so ``fetch-models`` refuses with that explanation, and the loader takes
  a local file: ``dinov2_checkpoint=PATH`` or the official file name in the cache folder.
  The 8-hex suffix of each file name is kept for reference only (torch.hub names files
  with the start of their SHA-256, but Meta does not say which digest it is, and SAM's own
  suffixes are MD5s), so it is not enforced.

This module imports nothing heavy (the pipeline's config validation reads it).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

from .checkpoints import FETCH_COMMAND, CheckpointDownloadError, CheckpointSpec

SAM2_URL = "https://dl.fbaipublicfiles.com/segment_anything_2/092824/"
DINOV3_ACCESS_URL = "https://ai.meta.com/resources/models-and-libraries/dinov3-downloads/"
DINOV3_LICENSE_URL = "https://ai.meta.com/resources/models-and-libraries/dinov3-license/"


@dataclass(frozen=True)
class NewerCheckpointSpec(CheckpointSpec):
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


def _sam2_spec(model_type: str) -> NewerCheckpointSpec:
    _, filename, about = SAM2_MODELS[model_type]
    return NewerCheckpointSpec("sam", model_type, filename, SAM2_URL + filename,
                               description=f"SAM 2.1 {about} parameters (Apache-2.0)",
                               family_label="SAM 2.1", licence="Apache-2.0")


def _dinov3_spec(variant: str) -> NewerCheckpointSpec:
    _, filename, about = DINOV3_MODELS[variant]
    return NewerCheckpointSpec("dinov2", variant, filename, DINOV3_ACCESS_URL,
                               description=f"DINOv3 {about} parameters, 4 registers; GATED (DINOv3 License): "
                                           "pass a local file",
                               family_label="DINOv3", access=_DINOV3_ACCESS, licence="DINOv3 License")


#: SAM 2.1 registry (family "sam"), keyed like ``PipelineConfig.sam_model_type``.
SAM2_CHECKPOINTS: dict[str, NewerCheckpointSpec] = {t: _sam2_spec(t) for t in SAM2_MODELS}

#: DINOv3 registry (family "dinov2", the stage-2 role), keyed like ``PipelineConfig.dinov2_variant``.
DINOV3_CHECKPOINTS: dict[str, NewerCheckpointSpec] = {v: _dinov3_spec(v) for v in DINOV3_MODELS}

#: Both, by family, as :func:`zisvfm_lite.models.checkpoints.checkpoint_spec` looks them up.
NEWER_CHECKPOINTS: dict[str, dict[str, NewerCheckpointSpec]] = {"sam": SAM2_CHECKPOINTS,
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


def newer_specs(family: str | None = None) -> dict[str, NewerCheckpointSpec]:
    """The SAM 2.1 (``family="sam"``) or DINOv3 (``"dinov2"``) entries; both when None.

    Parameters
    ----------
    family : {"sam", "dinov2"}, optional
        Which registry; None gives both, any other value an empty dict.

    Returns
    -------
    dict of str to NewerCheckpointSpec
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
        :class:`CheckpointSpec`, a public :class:`NewerCheckpointSpec`) passes.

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
