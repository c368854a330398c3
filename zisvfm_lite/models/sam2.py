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

from ..constants import SAM2_PAPER_AMG_SETTINGS
from ..validation import MissingExtraError, check_choice
from .checkpoints import known_type, load_official, resolve_device
from .sam import SamPromptedSegmenter, SamProposalGenerator, paper_amg_settings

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

#: Trunk width x number of Hiera blocks of each official SAM 2.1 type (recognises a checkpoint).
SAM2_TRUNKS: dict[str, str] = {"sam2.1_hiera_tiny": "trunk 96x12", "sam2.1_hiera_small": "trunk 96x16",
                               "sam2.1_hiera_base_plus": "trunk 112x24", "sam2.1_hiera_large": "trunk 144x48"}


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


def _sam2_signature(state: dict) -> str:
    """Trunk width and number of Hiera blocks of a SAM 2 state dict."""
    blocks = {k.split(".")[3] for k in state if k.startswith("image_encoder.trunk.blocks.")}
    return f"trunk {state['image_encoder.trunk.patch_embed.proj.weight'].shape[0]}x{len(blocks)}"


#: What :func:`~zisvfm_lite.models.checkpoints.check_fits` reads of a SAM 2.1 file (the types: read when called).
_FIT = ("image_encoder.trunk.patch_embed.proj.weight", _sam2_signature, SAM2_TRUNKS)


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
    own = _sam2_signature(_check_sam2(model).state_dict())
    return known_type(_FIT, own, f"custom-{own.split()[-1]}")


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
    return load_official("sam", check_choice(sam_type, "sam_model", SAM2_CONFIGS),
                         lambda: create_sam2_model(sam_type, "cpu", hydra_overrides), _FIT, checkpoint, cache_dir,
                         device, early=hydra_overrides is None)


class Sam2ProposalGenerator(SamProposalGenerator):
    """Stage 1: SAM 2.1's automatic mask generator on the colorized depth (Sec. III-C-2).

    ``Sam2ProposalGenerator(model, **overrides)`` builds
    ``SAM2AutomaticMaskGenerator(model, **SAM2_PAPER_AMG_SETTINGS)`` with any setting overridden;
    ``generate`` returns its records (SAM v1's keys plus ``crop_box``).
    """

    paper = SAM2_PAPER_AMG_SETTINGS

    def __init__(self, sam, device=None, **amg_overrides):
        from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator

        self.sam = _check_sam2(sam).to(resolve_device(device)).eval()
        self.settings = paper_amg_settings(self.paper, **amg_overrides)
        self.generator = SAM2AutomaticMaskGenerator(self.sam, **self.settings)
        self.name = f"SAM 2.1 {sam2_type_of(self.sam)} automatic mask generator (colorized depth)"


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

    def _predict(self, points: np.ndarray | None, boxes: np.ndarray | None, multimask: bool):
        """One batch through ``SAM2ImagePredictor.predict``: (B, C, H, W) bool masks and (B, C) IoUs."""
        prompts = {"point_coords": points, "point_labels": np.ones(points.shape[:2])} if points is not None else \
            {"box": boxes}
        out, iou, _ = self.predictor.predict(**prompts, multimask_output=multimask)
        if out.ndim == 3:  # a batch of one comes back without its batch axis
            out, iou = out[None], iou[None]
        return out > 0.5, iou
