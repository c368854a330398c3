"""SAM (``segment-anything``) in the two roles ZISVFM gives it.

* :class:`SamProposalGenerator` - stage 1 (Sec. III-C-2): ``SamAutomaticMaskGenerator`` run on
  the colorized depth image with the paper's settings (:data:`PAPER_AMG_SETTINGS`); by default
  through the kit's exact, faster rewrite (:mod:`zisvfm_lite.models.fast_amg`).
* :class:`SamPromptedSegmenter` - stage 3 (Sec. III-E): ``SamPredictor`` on the RGB image,
  one image embedding per frame, then every object's point (or box) prompts decoded in
  batches through ``predict_torch``.

Both wrap the official classes unchanged; nothing of SAM is re-implemented here.
"""
from __future__ import annotations

import numpy as np
import torch

from ..config import AMG_IMPLS
from ..constants import PAPER_AMG_SETTINGS
from ..validation import as_rgb_image, check_amg_settings, check_choice, check_int, to_numpy
from .checkpoints import known_type, load_checked_state_dict, load_official, resolve_device
from .fast_amg import FastAutomaticMaskGenerator


def _sam_signature(state: dict) -> str:
    """The image encoder's width, which tells the official SAM types apart."""
    return f"encoder width {state['image_encoder.patch_embed.proj.weight'].shape[0]}"


#: What :func:`~zisvfm_lite.models.checkpoints.check_fits` reads of a SAM file: key, signature, the
#: signature of each official type.
_FIT = ("image_encoder.patch_embed.proj.weight", _sam_signature,
        {"vit_h": "encoder width 1280", "vit_l": "encoder width 1024", "vit_b": "encoder width 768"})


def sam_type_of(sam) -> str:
    """``"vit_h"``/``"vit_l"``/``"vit_b"`` from the encoder width, else ``"custom-<dim>"``.

    Parameters
    ----------
    sam : segment_anything.modeling.Sam
        A SAM model (e.g. from ``sam_model_registry``).

    Returns
    -------
    str
        The SAM type.

    Raises
    ------
    ValueError
        If ``sam`` is not a segment-anything ``Sam``.
    """
    own = _sam_signature(_check_sam(sam).state_dict())
    return known_type(_FIT, own, f"custom-{own.split()[-1]}")


def _check_sam(sam):
    from segment_anything.modeling import Sam

    if not isinstance(sam, Sam):
        raise ValueError(f"sam: expected a segment_anything Sam model, got {type(sam).__name__}")
    return sam


def _prepare(sam, device):
    """Move ``sam`` to the device (CUDA when present) and switch it to eval mode."""
    return _check_sam(sam).to(resolve_device(device)).eval()


# ----------------------------------------------------------------------------- loading

def load_sam_state_dict(sam, state, file_label: str = "state dict", expected: str | None = None):
    """Load a SAM ``state_dict`` (the official layout) into ``sam``; one-sentence ValueError on mismatch.

    Parameters
    ----------
    sam : segment_anything.modeling.Sam
        A SAM model (e.g. from ``sam_model_registry``).
    state : dict
        The state dict (parameter name -> tensor).
    file_label : str, default "state dict"
        How the error names the source (e.g. the file name).
    expected : str, optional
        The SAM type the error names (default: read from ``sam``'s encoder width).

    Returns
    -------
    segment_anything.modeling.Sam
        ``sam`` itself, with the weights loaded (``strict=True``).

    Raises
    ------
    ValueError
        If ``state`` is not a SAM state dict, has another encoder width, or does not fit ``sam``.
    """
    return load_checked_state_dict(_check_sam(sam), state, _FIT, "SAM", file_label, expected)


def load_sam(sam_type: str = "vit_h", checkpoint=None, device=None, cache_dir=None):
    """Build ``segment_anything.sam_model_registry[sam_type]`` and load the official weights.

    Loads with ``weights_only=True``; a wrong type or a damaged file raises ValueError, a
    missing one FileNotFoundError with the fetch command.

    Parameters
    ----------
    sam_type : str, default "vit_h"
        ``"vit_h"``, ``"vit_l"`` or ``"vit_b"``.
    checkpoint : str or pathlib.Path, optional
        A file (or a folder holding the official file name); default: the cache
        (see :mod:`zisvfm_lite.models.checkpoints`).
    device : str or torch.device, optional
        Where the model goes (default: CUDA when present, else the CPU).
    cache_dir : str or pathlib.Path, optional
        The checkpoint cache to look in (default: the kit's).

    Returns
    -------
    segment_anything.modeling.Sam
        The model in eval mode on ``device``.

    Raises
    ------
    ValueError
        If the file holds another model or is damaged.
    FileNotFoundError
        If no checkpoint is found.
    """
    from segment_anything import sam_model_registry

    return load_official("sam", check_choice(sam_type, "sam_model", _FIT[2]),
                         lambda: sam_model_registry[sam_type](checkpoint=None), _FIT, checkpoint, cache_dir, device)


# ----------------------------------------------------------------------------- stage 1

def paper_amg_settings(paper: dict = PAPER_AMG_SETTINGS, **overrides) -> dict:
    """The paper's stage-1 settings (Sec. IV-A) with ``overrides`` applied.

    Parameters
    ----------
    paper : dict, default PAPER_AMG_SETTINGS
        The paper's settings by the generator's names: SAM v1's, or SAM 2.1's
        (:data:`~zisvfm_lite.constants.SAM2_PAPER_AMG_SETTINGS`).
    **overrides
        Settings to change, by their ``SamAutomaticMaskGenerator`` names (names and
        ``output_mode`` checked as ``PipelineConfig.amg_settings`` are; any number is taken).

    Returns
    -------
    dict
        The effective settings (a new dict).
    """
    return {**paper, **check_amg_settings(overrides, paper, ranges=False)}


class SamProposalGenerator:
    """Stage 1: SAM's automatic mask generator on the colorized depth (Sec. III-C-2).

    ``SamProposalGenerator(sam, **amg_overrides)`` runs SAM's automatic mask generator with
    ``PAPER_AMG_SETTINGS`` and any setting overridden; ``self.settings`` holds the effective
    ones. ``amg_impl``: ``"fast"`` (default) uses the kit's
    :class:`~zisvfm_lite.models.fast_amg.FastAutomaticMaskGenerator`, which returns the same
    records bit for bit, faster; ``"official"`` uses ``SamAutomaticMaskGenerator`` itself.
    """

    is_standin = False
    paper = PAPER_AMG_SETTINGS  # what changed_settings compares with

    def __init__(self, sam, device=None, amg_impl: str = "fast", **amg_overrides):
        from segment_anything import SamAutomaticMaskGenerator

        check_choice(amg_impl, "amg_impl", AMG_IMPLS)
        self.sam = _prepare(sam, device)
        self.settings = paper_amg_settings(**amg_overrides)
        self.amg_impl = amg_impl
        self.generator = (FastAutomaticMaskGenerator if amg_impl == "fast" else SamAutomaticMaskGenerator)(
            self.sam, **self.settings)
        self.name = f"SAM {sam_type_of(self.sam)} automatic mask generator (colorized depth)"

    def changed_settings(self) -> dict:
        """The settings that differ from the paper's (``self.paper``).

        Returns
        -------
        dict
            ``{name: value}`` of the differing settings (custom point grids shown as "custom grids").
        """
        paper = self.paper
        return {key: "custom grids" if key == "point_grids" else value for key, value in self.settings.items()
                if (value is not paper[key] if value is None or paper[key] is None else value != paper[key])}

    def generate(self, colorized_depth: np.ndarray, depth_mm: np.ndarray | None = None) -> list[dict]:
        """SAM AMG records for ``colorized_depth`` (H, W, 3) uint8; ``depth_mm`` is not used by SAM.

        Parameters
        ----------
        colorized_depth : numpy.ndarray of uint8, shape (H, W, 3)
            The colorized depth image.
        depth_mm : numpy.ndarray, optional
            Ignored (part of the :class:`~zisvfm_lite.models.interfaces.ProposalGenerator` interface).

        Returns
        -------
        list of dict
            The generator's records (``segmentation``, ``area``, ``bbox``, ``predicted_iou``,
            ``point_coords``, ``stability_score``, ``crop_box``), run under ``torch.inference_mode``.
        """
        image = as_rgb_image(colorized_depth, "colorized_depth")
        with torch.inference_mode():
            return self.generator.generate(np.ascontiguousarray(image))


# ----------------------------------------------------------------------------- stage 3

def pad_point_sets(point_sets: list[np.ndarray], n_points: int | None = None) -> np.ndarray:
    """Stack point sets of different lengths into ``(M, n, 2)`` by repeating each set's points.

    SAM's ``predict_torch`` decodes a batch of prompts that all have the same number of
    points. A mask that gave fewer than ``n`` K-Medoids points (a tiny region) is padded by
    cycling through its own points, so the padded prompt contains only points of that
    object (``n`` defaults to the longest set).

    Parameters
    ----------
    point_sets : list of numpy.ndarray, each shape (n_i, 2)
        The (x, y) points of each object, at least one set.
    n_points : int, optional
        ``n`` (default: the longest set's length; longer sets are cut).

    Returns
    -------
    numpy.ndarray of float64, shape (M, n, 2)
        The padded sets.
    """
    n = max(len(p) for p in point_sets) if n_points is None else n_points
    return np.stack([np.resize(np.asarray(p, dtype=np.float64), (n, 2)) for p in point_sets])


class SamPromptedSegmenter:
    """Stage 3: SAM's predictor prompted on the RGB image (Sec. III-E; Table V for boxes).

    ``set_image`` computes the image embedding once per frame; ``segment`` then decodes all
    objects' prompts in batches of ``batch_size`` through ``SamPredictor.predict_torch``
    (coordinates mapped with ``predictor.transform.apply_coords_torch``), not one call per object.

    Which mask is kept (``multimask_output``):

    * ``"auto"`` (default): a prompt set with two or more distinct points, or a box, is
      decoded with ``multimask_output=False`` and its single mask is kept. SAM's authors
      recommend this for unambiguous prompts ("for non-ambiguous prompts, such as multiple
      input prompts, multimask_output=False can give better results", ``SamPredictor.predict``),
      and the paper's K-Medoids prompts are several points spread over one object. A set
      with a single distinct point (a region too small for more medoids) is the ambiguous
      single-click case; it is decoded as that one point with ``multimask_output=True`` and
      the mask with the highest predicted IoU is kept, as SAM's README does for one click.
    * ``False`` / ``True``: the same rule for every prompt (True: highest predicted IoU of three).

    Point sets shorter than the longest are padded by repeating their own points
    (:func:`pad_point_sets`). ``self.last_scores`` holds SAM's predicted IoU of each returned mask.
    """

    is_standin = False

    def __init__(self, sam, device=None, batch_size: int = 64, multimask_output="auto"):
        if multimask_output not in ("auto", True, False):
            raise ValueError(f"multimask_output: expected 'auto', True or False, got {multimask_output!r}")
        self.sam, self.predictor, self.name = self._build(sam, device)
        self.batch_size = check_int(batch_size, "batch_size", 1)
        self.multimask_output = multimask_output
        self.image_shape: tuple[int, int] | None = None
        self.last_scores: np.ndarray | None = None

    @staticmethod
    def _build(sam, device):
        """(model on ``device`` in eval mode, its image predictor, the segmenter's name)."""
        from segment_anything import SamPredictor

        sam = _prepare(sam, device)
        return sam, SamPredictor(sam), f"SAM {sam_type_of(sam)} predictor (prompts on RGB)"

    def _embed(self, image: np.ndarray) -> None:
        self.predictor.set_image(image, image_format="RGB")

    def set_image(self, rgb: np.ndarray) -> None:
        """Embed the RGB image (H, W, 3) uint8 once; later ``segment`` calls reuse it.

        Parameters
        ----------
        rgb : numpy.ndarray of uint8, shape (H, W, 3)
            The colour image.
        """
        image = as_rgb_image(rgb, "rgb")
        with torch.inference_mode():
            self._embed(np.ascontiguousarray(image))
        self.image_shape = image.shape[:2]

    # -- input checks
    def _check_points(self, points) -> list[np.ndarray]:
        if not isinstance(points, (list, tuple)) and not (isinstance(points, np.ndarray) and points.ndim == 3):
            raise TypeError(f"points: expected a list of (n_i, 2) arrays, got {type(points).__name__}")
        height, width = self.image_shape
        checked = [to_numpy(p, f"points[{i}]").astype(np.float64) for i, p in enumerate(points)]
        for i, p in enumerate(checked):
            if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] == 0:
                raise ValueError(f"points[{i}]: expected shape (n, 2) with n >= 1 (x, y pixels), got {p.shape}")
            if not (np.isfinite(p).all() and (p >= 0).all() and (p <= [width - 1, height - 1]).all()):
                raise ValueError(f"points[{i}]: expected finite (x, y) inside the {width}x{height} image, got "
                                 f"{p.tolist()} (are the columns swapped?)")
        return checked

    def _check_boxes(self, boxes) -> np.ndarray:
        b = to_numpy(boxes, "boxes").astype(np.float64)
        if b.ndim != 2 or b.shape[1] != 4:
            raise ValueError(f"boxes: expected shape (M, 4) XYXY, got {b.shape}")
        if not np.all(np.isfinite(b)) or (b[:, 2] < b[:, 0]).any() or (b[:, 3] < b[:, 1]).any():
            raise ValueError("boxes: expected finite XYXY boxes with x1 >= x0 and y1 >= y0")
        return b

    # -- decoding
    def _decode(self, coords: np.ndarray | None, boxes: np.ndarray | None, multimask: bool):
        """Decode prompts (B, n, 2) points or (B, 4) boxes in batches; return masks, scores."""
        prompts = coords if coords is not None else boxes
        masks = np.zeros((len(prompts), *self.image_shape), dtype=bool)
        scores = np.zeros(len(prompts), dtype=np.float32)
        with torch.inference_mode():
            for start in range(0, len(prompts), self.batch_size):
                batch = prompts[start:start + self.batch_size]
                out, iou = self._predict(*((batch, None) if coords is not None else (None, batch)), multimask)
                best, rows = iou.argmax(axis=1), np.arange(len(batch))  # a single column when multimask is False
                masks[start:start + len(batch)], scores[start:start + len(batch)] = out[rows, best], iou[rows, best]
        return masks, scores

    def _predict(self, points: np.ndarray | None, boxes: np.ndarray | None, multimask: bool):
        """One batch through ``SamPredictor.predict_torch``: (B, C, H, W) bool masks and (B, C) IoUs, numpy."""
        device, transform, size = self.predictor.device, self.predictor.transform, self.image_shape
        point_t = label_t = box_t = None
        if points is not None:
            point_t = transform.apply_coords_torch(torch.as_tensor(points, dtype=torch.float, device=device), size)
            label_t = torch.ones(point_t.shape[:2], dtype=torch.int, device=device)
        else:
            box_t = transform.apply_boxes_torch(torch.as_tensor(boxes, dtype=torch.float, device=device), size)
        out, iou, _ = self.predictor.predict_torch(point_t, label_t, box_t, multimask_output=multimask)
        return out.cpu().numpy(), iou.float().cpu().numpy()

    def segment(self, points: list[np.ndarray] | None = None, boxes: np.ndarray | None = None,
                proposals: np.ndarray | None = None) -> np.ndarray:
        """Return (M, H, W) bool, one mask per prompt set, in prompt order.

        ``self.last_scores`` is set to SAM's predicted IoU of each returned mask.

        Parameters
        ----------
        points : list of numpy.ndarray, each shape (n_i, 2), optional
            M arrays of positive (x, y) pixel prompts, inside the image.
        boxes : numpy.ndarray, shape (M, 4), optional
            XYXY box prompts, used when ``points`` is None.
        proposals : numpy.ndarray, optional
            Ignored (SAM needs no prior).

        Returns
        -------
        numpy.ndarray of bool, shape (M, H, W)
            One mask per prompt set (or box).

        Raises
        ------
        RuntimeError
            If :meth:`set_image` was not called first.
        ValueError
            If neither prompt is given, or the prompts have the wrong shape or lie outside the image.
        """
        if self.image_shape is None:
            raise RuntimeError("SamPromptedSegmenter.segment: call set_image(rgb) first")
        if points is None and boxes is None:
            raise ValueError("points, boxes: expected point prompts or box prompts, got neither")
        if points is None:
            masks, scores = self._decode(None, self._check_boxes(boxes), multimask=self.multimask_output is True)
        else:
            sets = self._check_points(points)
            masks = np.zeros((len(sets), *self.image_shape), dtype=bool)
            scores = np.zeros(len(sets), dtype=np.float32)
            single = np.array([self.multimask_output == "auto" and len(np.unique(p, axis=0)) == 1 for p in sets], bool)
            for flag in (True, False):
                idx = np.flatnonzero(single == flag)
                if len(idx):  # ambiguous sets ("auto"): their one distinct point, best of three; others: padded
                    group = pad_point_sets([sets[i][:1] if flag else sets[i] for i in idx])
                    masks[idx], scores[idx] = self._decode(group, None, flag or self.multimask_output is True)
        self.last_scores = scores
        return masks
