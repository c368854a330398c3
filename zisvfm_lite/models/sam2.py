"""SAM 2.1 (the official ``sam2`` package) in the two roles ZISVFM gives SAM.

* :class:`Sam2ProposalGenerator` - stage 1 (Sec. III-C-2): ``SAM2AutomaticMaskGenerator`` on the
  colorized depth, with the paper's settings mapped one to one (:data:`SAM2_PAPER_AMG_SETTINGS`).
* :class:`Sam2PromptedSegmenter` - stage 3 (Sec. III-E): ``SAM2ImagePredictor`` on the RGB image,
  one image embedding per frame, every object's prompts decoded in batches.

Both wrap the official classes unchanged. Select them with
``PipelineConfig(sam_model="sam2.1_hiera_large")`` (or ``_tiny``, ``_small``, ``_base_plus``).

What the paper's settings become (:data:`PAPER_AMG_SETTINGS` of SAM v1, Sec. IV-A): every SAM v1
name exists in ``SAM2AutomaticMaskGenerator`` with the same meaning and takes the paper's value
(SAM 2's own defaults differ: ``pred_iou_thresh`` 0.8, ``crop_overlap_ratio`` 512/1500). SAM 2
adds three settings, set to what SAM v1 does: ``mask_threshold`` 0.0 (SAM v1's fixed
``Sam.mask_threshold``), ``use_m2m`` False (no mask-to-mask refinement pass in SAM v1) and
``multimask_output`` True (SAM v1 decodes three masks per grid point). Without an equivalent
(:data:`SAM2_DIFFERENCES`): the input resize, the calibration of ``predicted_iou``, what
``min_mask_region_area`` does, and stage 3's single-mask fallback.
"""
from __future__ import annotations

import numpy as np
import torch

from .._lazy import MissingExtraError
from ..constants import SAM2_PAPER_AMG_SETTINGS
from ..validation import check_amg_settings, check_choice
from .checkpoints import load_checked_state_dict, checkpoint_spec, load_state_dict_file, resolve_checkpoint, \
    resolve_device
from .sam import SamPromptedSegmenter, changed_amg_settings, generate_records

#: The official hydra config (inside the sam2 package) of each SAM 2.1 type.
SAM2_CONFIGS: dict[str, str] = {f"sam2.1_hiera_{size}": f"configs/sam2.1/sam2.1_hiera_{short}.yaml"
                                for size, short in (("tiny", "t"), ("small", "s"), ("base_plus", "b+"), ("large", "l"))}

#: What has no one-to-one equivalent between SAM v1 (the paper) and SAM 2.1, by setting.
SAM2_DIFFERENCES: dict[str, str] = {
    "input resize": "SAM v1 resizes the longer side to 1024 px and pads (aspect kept); SAM 2 resizes the "
                    "image to 1024 x 1024 (aspect not kept), so a 640x480 frame is stretched vertically",
    "predicted_iou": "SAM 2.1's IoU head ends in a sigmoid (values in [0, 1]), SAM v1's is linear: "
                     "pred_iou_thresh 0.88 is the same number on a differently calibrated score",
    "min_mask_region_area": "SAM v1 removes small islands/holes from each full-size mask after NMS; SAM 2 "
                            "fills holes / removes sprinkles on the low-resolution logits in its predictor "
                            "instead; identical at the paper's value 0 (off in both)",
    "stage 3 single mask": "sam2.build_sam2 (the official builder) enables dynamic_multimask_via_stability: a "
                           "multimask_output=False decode whose mask is unstable falls back to the best of "
                           "the three multimask outputs; SAM v1 has no such fallback",
}

#: Trunk width and number of Hiera blocks of each official SAM 2.1 type (recognises a checkpoint).
SAM2_TRUNKS: dict[str, tuple[int, int]] = {"sam2.1_hiera_tiny": (96, 12), "sam2.1_hiera_small": (96, 16),
                                           "sam2.1_hiera_base_plus": (112, 24), "sam2.1_hiera_large": (144, 48)}


#: How to add the kit's [sam2] extra: the official package, built against the torch already installed
#: (no build isolation, which would fetch another torch) and without its optional CUDA extension.
SAM2_INSTALL = ("SAM2_BUILD_CUDA=0 pip install --no-build-isolation 'zisvfm-lite[sam2]' "
                "(in a clone: SAM2_BUILD_CUDA=0 pip install --no-build-isolation -e '.[sam2]')")


def require_sam2():
    """Import the official ``sam2`` package, or raise ImportError saying how to install it.

    Returns
    -------
    module
        The ``sam2`` package.

    Raises
    ------
    MissingExtraError
        If ``sam2`` is not installed (the message names the [sam2] extra and gives :data:`SAM2_INSTALL`).
    """
    try:
        import sam2
    except ImportError as exc:
        raise MissingExtraError(f"SAM 2.1 needs the official 'sam2' package, the kit's [sam2] extra ({exc}); "
                                f"add it with: {SAM2_INSTALL}") from exc
    return sam2


def _check_sam2(model):
    require_sam2()
    from sam2.modeling.sam2_base import SAM2Base

    if not isinstance(model, SAM2Base):
        raise ValueError(f"sam: expected a sam2 SAM2Base model (SAM 2.1), got {type(model).__name__}")
    return model


def _trunk_of_state(state: dict) -> tuple[int | None, int]:
    """(trunk width, number of Hiera blocks) of a SAM 2 state dict."""
    weight = state.get("image_encoder.trunk.patch_embed.proj.weight")
    width = None if weight is None else int(weight.shape[0])
    blocks = {k.split(".")[3] for k in state if k.startswith("image_encoder.trunk.blocks.")}
    return width, len(blocks)


def sam2_type_of(model) -> str:
    """The SAM 2.1 registry type of a model, read from its Hiera trunk.

    Parameters
    ----------
    model : sam2.modeling.sam2_base.SAM2Base
        A SAM 2 model (anything else raises ValueError).

    Returns
    -------
    str
        ``"sam2.1_hiera_tiny"`` ... ``"sam2.1_hiera_large"``, else ``"custom-<width>x<blocks>"``.
    """
    trunk = _trunk_of_state(_check_sam2(model).state_dict())
    return {v: k for k, v in SAM2_TRUNKS.items()}.get(trunk, f"custom-{trunk[0]}x{trunk[1]}")


def create_sam2_model(sam_type: str = "sam2.1_hiera_large", device="cpu", hydra_overrides: list | None = None):
    """A randomly initialised SAM 2.1 model, built by ``sam2.build_sam.build_sam2`` from its config.

    Parameters
    ----------
    sam_type : str, default "sam2.1_hiera_large"
        A SAM 2.1 registry type (its official hydra config is used).
    device : str or torch.device, default "cpu"
        Where the model is built.
    hydra_overrides : list of str, optional
        Extra ``++model.<key>=value`` overrides of the official config (e.g. a tiny trunk for
        tests); the official builder's post-processing settings are kept.

    Returns
    -------
    sam2.modeling.sam2_base.SAM2Base
        The model in eval mode.
    """
    check_choice(sam_type, "sam_model", SAM2_CONFIGS)
    require_sam2()
    from sam2.build_sam import build_sam2

    return build_sam2(SAM2_CONFIGS[sam_type], ckpt_path=None, device=str(resolve_device(device)),
                      mode="eval", hydra_overrides_extra=list(hydra_overrides or []))


def load_sam2_state_dict(model, state: dict, file_label: str = "state dict", expected: str | None = None):
    """Load a SAM 2 checkpoint into ``model``.

    Parameters
    ----------
    model : sam2.modeling.sam2_base.SAM2Base
        The model to fill.
    state : dict
        ``{"model": state_dict}`` (the official files) or the state dict itself.
    file_label : str, default "state dict"
        The file's name, for messages.
    expected : str, optional
        The type the caller expects (default: read from ``model``).

    Returns
    -------
    SAM2Base
        ``model``. A checkpoint of another type or a damaged one raises a one-sentence ValueError.
    """
    _check_sam2(model)
    expected = expected or sam2_type_of(model)
    state = state.get("model", state)
    _check_trunk(state, _trunk_of_state(model.state_dict()), file_label, expected)
    return load_checked_state_dict(model, state, file_label, f"SAM 2.1 {expected}")


def _check_trunk(state: dict, own: tuple, file_label: str, expected: str) -> None:
    """One-sentence ValueError unless ``state`` is a SAM 2 state dict whose trunk is ``own`` (width, blocks)."""
    width, blocks = _trunk_of_state(state)
    if width is None:
        raise ValueError(f"{file_label} is not a SAM 2 checkpoint (no 'image_encoder.trunk.patch_embed.proj.weight'); "
                         f"expected SAM 2.1 {expected}")
    if (width, blocks) != own:
        found = {v: k for k, v in SAM2_TRUNKS.items()}.get((width, blocks), f"a model of trunk {width}x{blocks}")
        raise ValueError(f"{file_label} holds SAM 2.1 {found} weights, not the expected SAM 2.1 {expected}")


def load_sam2(sam_type: str = "sam2.1_hiera_large", checkpoint=None, device=None, cache_dir=None,
              hydra_overrides: list | None = None):
    """Build the official SAM 2.1 ``sam_type`` and load its checkpoint (``weights_only=True``).

    Parameters
    ----------
    sam_type : str, default "sam2.1_hiera_large"
        A SAM 2.1 registry type (``"sam2.1_hiera_large"``...).
    checkpoint : str or pathlib.Path, optional
        A file (or a folder holding the official file name); default: the cache.
    device : str or torch.device, optional
        Where the model goes (default: CUDA when present, else the CPU).
    cache_dir : str or pathlib.Path, optional
        The cache folder to search instead of the default ones.
    hydra_overrides : list of str, optional
        Overrides of the official config (tests: a tiny trunk of the same architecture).

    Returns
    -------
    SAM2Base
        The model in eval mode. A missing file raises FileNotFoundError with the fetch command,
        a damaged file or one of another type a one-sentence ValueError.
    """
    check_choice(sam_type, "sam_model", SAM2_CONFIGS)
    spec = checkpoint_spec("sam", sam_type)
    path = resolve_checkpoint("sam", sam_type, checkpoint, cache_dir)
    state = load_state_dict_file(path, spec.label, spec.fetch_command(cache_dir))
    state = state.get("model", state)
    if hydra_overrides is None:  # fail before building a big model
        _check_trunk(state, SAM2_TRUNKS[sam_type], path.name, sam_type)
    model = create_sam2_model(sam_type, "cpu", hydra_overrides)
    load_sam2_state_dict(model, state, path.name, sam_type)
    return model.to(resolve_device(device)).eval()


def sam2_paper_amg_settings(**overrides) -> dict:
    """The paper's stage-1 settings for ``SAM2AutomaticMaskGenerator``, with overrides.

    Parameters
    ----------
    **overrides
        Settings to change, by SAM 2's names (names and ``output_mode`` checked as
        ``PipelineConfig.amg_settings`` are; any number is taken).

    Returns
    -------
    dict
        :data:`~zisvfm_lite.constants.SAM2_PAPER_AMG_SETTINGS` with ``overrides`` applied.
    """
    return {**SAM2_PAPER_AMG_SETTINGS, **check_amg_settings(overrides, SAM2_PAPER_AMG_SETTINGS, ranges=False)}


class Sam2ProposalGenerator:
    """Stage 1: SAM 2.1's automatic mask generator on the colorized depth (Sec. III-C-2).

    ``Sam2ProposalGenerator(model, **overrides)`` builds
    ``SAM2AutomaticMaskGenerator(model, **SAM2_PAPER_AMG_SETTINGS)`` with any setting overridden;
    ``generate`` returns its records (SAM v1's keys plus ``crop_box``).
    """

    is_standin = False

    def __init__(self, sam, device=None, **amg_overrides):
        from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator

        self.sam = _check_sam2(sam).to(resolve_device(device)).eval()
        self.settings = sam2_paper_amg_settings(**amg_overrides)
        self.generator = SAM2AutomaticMaskGenerator(self.sam, **self.settings)
        self.name = f"SAM 2.1 {sam2_type_of(self.sam)} automatic mask generator (colorized depth)"

    def changed_settings(self) -> dict:
        """The settings that differ from the paper's (:data:`SAM2_PAPER_AMG_SETTINGS`).

        Returns
        -------
        dict
            ``{name: value}`` (:func:`~zisvfm_lite.models.sam.changed_amg_settings`).
        """
        return changed_amg_settings(self.settings, SAM2_PAPER_AMG_SETTINGS)

    def generate(self, colorized_depth: np.ndarray, depth_mm: np.ndarray | None = None) -> list[dict]:
        """SAM 2 AMG records for ``colorized_depth`` (H, W, 3) uint8; ``depth_mm`` is not used.

        Parameters
        ----------
        colorized_depth : numpy.ndarray of uint8, shape (H, W, 3)
            The colorized depth image.
        depth_mm : numpy.ndarray, optional
            Ignored (part of the :class:`~zisvfm_lite.models.interfaces.ProposalGenerator` interface).

        Returns
        -------
        list of dict
            ``SAM2AutomaticMaskGenerator``'s records (SAM v1's keys plus ``crop_box``).
        """
        return generate_records(self.generator, colorized_depth)


class Sam2PromptedSegmenter(SamPromptedSegmenter):
    """Stage 3: SAM 2.1's image predictor prompted on the RGB image (Sec. III-E; Table V for boxes).

    The same contract and mask choice as :class:`~zisvfm_lite.models.sam.SamPromptedSegmenter`
    (``multimask_output="auto"``: several distinct points or a box -> one mask; a single distinct
    point -> the best of three by predicted IoU; padding of shorter point sets by their own
    points), with ``SAM2ImagePredictor.predict`` decoding each batch of prompts in one call.
    """

    @staticmethod
    def _build(sam, device):
        """(model on ``device`` in eval mode, its image predictor, the segmenter's name)."""
        from sam2.sam2_image_predictor import SAM2ImagePredictor

        sam = _check_sam2(sam).to(resolve_device(device)).eval()
        return sam, SAM2ImagePredictor(sam), f"SAM 2.1 {sam2_type_of(sam)} predictor (prompts on RGB)"

    def _embed(self, image: np.ndarray) -> None:
        self.predictor.set_image(image)  # SAM2ImagePredictor takes RGB only

    def _decode(self, coords: np.ndarray | None, boxes: np.ndarray | None, multimask: bool):
        """Decode prompts (B, n, 2) points or (B, 4) boxes in batches; return masks, scores."""
        total = len(coords) if coords is not None else len(boxes)
        masks = np.zeros((total, *self.image_shape), dtype=bool)
        scores = np.zeros(total, dtype=np.float32)
        with torch.inference_mode():
            for start in range(0, total, self.batch_size):
                stop = min(start + self.batch_size, total)
                if coords is not None:
                    batch = coords[start:stop]
                    out, iou, _ = self.predictor.predict(point_coords=batch, point_labels=np.ones(batch.shape[:2]),
                                                         multimask_output=multimask)
                else:
                    out, iou, _ = self.predictor.predict(box=boxes[start:stop], multimask_output=multimask)
                if out.ndim == 3:  # a batch of one comes back without its batch axis
                    out, iou = out[None], iou[None]
                best = iou.argmax(axis=1)
                rows = np.arange(out.shape[0])
                masks[start:stop] = out[rows, best] > 0.5
                scores[start:stop] = iou[rows, best]
        return masks, scores
