"""The three model roles of ZISVFM, as interfaces that real models and stand-ins share.

The pipeline (``zisvfm_lite.pipeline``) only talks to these three roles, so the
foundation backends (SAM + DINOv2, ``zisvfm_lite.models``) and the weight-free
teaching stand-ins (``zisvfm_lite.standins``) are interchangeable:

* :class:`ProposalGenerator` - stage 1, SAM's automatic mask generator run on the
  colorized depth image (Sec. III-C-2).
* :class:`PatchDescriptor` - stage 2, the last attention block of a DINOv2 ViT run on
  the RGB image (Sec. III-D): per-head CLS-to-patch attention and per-head patch keys.
* :class:`PromptedSegmenter` - stage 3, SAM's predictor prompted with points (or boxes)
  on the RGB image (Sec. III-E).

Every implementation carries ``name`` (said in every figure and printout) and
``is_standin`` (True for the classical stand-ins, which are *not* the paper's models).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass
class PatchFeatures:
    """What stage 2 reads from the descriptor's last layer, for one image.

    attention:  (N_h, N_p) float, CLS-to-patch attention of each head after softmax,
                with the CLS and register columns left out and each row renormalised
                over the patches so it sums to one (Eq. (1) normalises anyway).
    keys:       (N_h, N_p, d) float, key vectors of the patch tokens per head.
    grid_shape: (h, w) patch grid, N_p = h * w, row-major (patch p = r * w + c).
    patch_size: K, the side of a square patch in pixels (14 for DINOv2).
    padded_shape: (H_pad, W_pad), the image size after padding at the bottom and right
                to a multiple of K; patch (r, c) covers pixels [r*K:(r+1)*K, c*K:(c+1)*K]
                of the padded image, so the grid is aligned with the original image.
    head_names: optional human-readable name per head (the stand-in's cues).
    attention_mass: optional (N_h,) share of each head's CLS attention that fell on
                patch tokens before renormalisation (1.0 for the stand-ins).
    """

    attention: np.ndarray
    keys: np.ndarray
    grid_shape: tuple[int, int]
    patch_size: int
    padded_shape: tuple[int, int]
    head_names: list[str] | None = None
    attention_mass: np.ndarray | None = None

    def __post_init__(self):
        n_h, n_p = self.attention.shape
        if self.keys.shape[:2] != (n_h, n_p):
            raise ValueError(f"keys: expected shape ({n_h}, {n_p}, d), got {self.keys.shape}")
        if self.grid_shape[0] * self.grid_shape[1] != n_p:
            raise ValueError(f"grid_shape: {self.grid_shape} does not hold N_p = {n_p} patches")


@runtime_checkable
class ProposalGenerator(Protocol):
    """Stage 1: object-agnostic mask proposals (SAM's automatic mask generator)."""

    name: str
    is_standin: bool

    def generate(self, colorized_depth: np.ndarray, depth_mm: np.ndarray | None = None) -> list[dict]:
        """Return proposals as SAM's ``SamAutomaticMaskGenerator.generate`` records.

        Parameters
        ----------
        colorized_depth : numpy.ndarray of uint8, shape (H, W, 3)
            The output of ``colorize_depth``.
        depth_mm : numpy.ndarray, shape (H, W), optional
            Depth in millimetres; SAM ignores it, a stand-in may use it.

        Returns
        -------
        list of dict
            Each record has at least: ``segmentation`` (H, W) bool, ``area`` int,
            ``bbox`` [x, y, w, h], ``predicted_iou`` float, ``stability_score`` float,
            ``point_coords`` [[x, y]].
        """


@runtime_checkable
class PatchDescriptor(Protocol):
    """Stage 2: last-layer attention and keys of a self-supervised ViT on RGB."""

    name: str
    is_standin: bool
    patch_size: int

    def describe(self, rgb: np.ndarray) -> PatchFeatures:
        """Last-layer attention and patch keys of the ViT on one RGB image.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image.

        Returns
        -------
        PatchFeatures
            Attention and keys on the padded patch grid.
        """


@runtime_checkable
class PromptedSegmenter(Protocol):
    """Stage 3: one mask per object from prompts on the RGB image (SAM's predictor)."""

    name: str
    is_standin: bool

    def set_image(self, rgb: np.ndarray) -> None:
        """Embed the RGB image once; every later ``segment`` call reuses it.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image.
        """

    def segment(self, points: list[np.ndarray] | None = None, boxes: np.ndarray | None = None,
                proposals: np.ndarray | None = None) -> np.ndarray:
        """Return (M, H, W) bool, one mask per object, in prompt order.

        Parameters
        ----------
        points : list of numpy.ndarray, each shape (n_i, 2), optional
            M arrays of positive point prompts as (x, y) pixels.
        boxes : numpy.ndarray, shape (M, 4), optional
            XYXY box prompts (the Table V ablation); used when ``points`` is None.
        proposals : numpy.ndarray of bool, shape (M, H, W), optional
            The depth proposals the prompts came from; SAM ignores them, a stand-in may use
            them as a prior.

        Returns
        -------
        numpy.ndarray of bool, shape (M, H, W)
            One mask per prompt set (or box).
        """


@dataclass
class Backends:
    """One implementation of each role, as the pipeline uses them."""

    proposals: ProposalGenerator
    descriptor: PatchDescriptor
    segmenter: PromptedSegmenter
    notes: list[str] = field(default_factory=list)

    @property
    def is_standin(self) -> bool:
        return any(m.is_standin for m in (self.proposals, self.descriptor, self.segmenter))

    def label(self) -> str:
        """Which implementation plays each role, for printouts.

        Returns
        -------
        str
            A first line saying whether stand-ins or foundation models are used, then one line
            per stage with the model's ``name``.
        """
        kind = "STAND-IN (weight-free teaching models, not the paper's SAM/DINOv2)" if self.is_standin \
            else "foundation models"
        return (f"backend: {kind}\n  stage 1: {self.proposals.name}\n  stage 2: {self.descriptor.name}\n"
                f"  stage 3: {self.segmenter.name}")
