"""The one home of every paper constant and kit default (read by ``PipelineConfig`` and the rest).

Each name cites where its value comes from: the paper (/work/shared/paper, Sec. III / IV and
Table I), the authors' released code (Yinmlmaoliang/zisvfm), or the kit's own choice. Change a
value here and every module that uses it follows; docstrings may still quote the number. The
kit's folders outside the package (the bundled scenes, the real samples) are found here too.
"""
from __future__ import annotations

import os
from pathlib import Path

# ---- The two foundation models (Sec. IV-A) ------------------------------------------------------
#: SAM with a ViT-H backbone for stages 1 and 3.
PAPER_SAM_MODEL = "vit_h"
#: DINOv2 ViT-B/14 with registers for stage 2.
PAPER_VIT_MODEL = "vitb14_reg"
#: The pair the published tables come from.
PAPER_PAIR = (PAPER_SAM_MODEL, PAPER_VIT_MODEL)
#: The models the kit can put in each role (``PipelineConfig.sam_model`` / ``vit_model``); their
#: files are in :mod:`zisvfm_lite.models.checkpoints`. Stages 1 and 3: SAM v1 (segment-anything) ...
SAM_V1_MODELS = ("vit_h", "vit_l", "vit_b")
#: ... and SAM 2.1 (facebookresearch/sam2).
SAM2_MODELS = ("sam2.1_hiera_tiny", "sam2.1_hiera_small", "sam2.1_hiera_base_plus", "sam2.1_hiera_large")
#: Stage 2: DINOv2 (patch size 14) ...
DINOV2_MODELS = ("vits14", "vits14_reg", "vitb14", "vitb14_reg", "vitl14", "vitl14_reg", "vitg14", "vitg14_reg")
#: ... and DINOv3 (patch size 16; ViT-7B and the satellite models are left out).
DINOV3_MODELS = ("dinov3_vits16", "dinov3_vits16plus", "dinov3_vitb16", "dinov3_vitl16", "dinov3_vith16plus")

#: ``SamAutomaticMaskGenerator`` settings of the paper (Sec. IV-A): box_nms_thresh 0.5,
#: crop_overlap_ratio 0, min_mask_region_area 0, points_per_batch 64, stability_score_thresh 0.95;
#: every other argument at segment-anything's default (the released ``config/configs.yaml`` agrees).
#: These are every argument the generator takes besides the model.
PAPER_AMG_SETTINGS = {
    "points_per_side": 32, "points_per_batch": 64, "pred_iou_thresh": 0.88, "stability_score_thresh": 0.95,
    "stability_score_offset": 1.0, "box_nms_thresh": 0.5, "crop_n_layers": 0, "crop_nms_thresh": 0.7,
    "crop_overlap_ratio": 0.0, "crop_n_points_downscale_factor": 1, "point_grids": None, "min_mask_region_area": 0,
    "output_mode": "binary_mask",
}
#: The same for SAM 2.1's ``SAM2AutomaticMaskGenerator`` (every argument it takes): SAM v1's names and
#: values, plus its three own settings at what SAM v1 does (fixed mask threshold 0, no mask-to-mask
#: refinement, three masks per grid point).
SAM2_PAPER_AMG_SETTINGS = {**PAPER_AMG_SETTINGS, "mask_threshold": 0.0, "use_m2m": False, "multimask_output": True}

#: The kit's version (pyproject.toml's), also ``zisvfm_lite.__version__``; runs record it.
KIT_VERSION = "0.1.0"

# ---- Stage 1: Algorithm 1 (Sec. III-C) ----------------------------------------------------------
#: theta of Algorithm 1: the IoU above which a mask counts as a union of others (Sec. IV-A).
ALGORITHM1_THETA = 0.8
#: k_max of Algorithm 1: the most masks a union is searched over (Sec. IV-A).
ALGORITHM1_K_MAX = 3

# ---- Stage 2: background removal (Sec. III-D) ---------------------------------------------------
#: tau: a mask whose background score exceeds it is removed (end of Sec. III-D / Sec. IV-A).
PAPER_TAU = 0.47
#: The ViT patch size of DINOv2 ViT-B/14 (Sec. IV-A: "dinov2_vitb14_reg").
PATCH_SIZE = 14
#: The released code's patch-to-mask assignment: a patch goes to the mask covering more than this share.
COVERAGE_THRESHOLD = 0.4

# ---- Stage 3: point prompts (Sec. III-E) --------------------------------------------------------
#: Point prompts per object proposal (K-Medoids centres, Sec. IV-A).
N_POINTS = 3
#: The prompt type of the paper (Sec. III-E, Table V "Cluster centers").
PAPER_PROMPT = "kmedoids"

# ---- Evaluation (Sec. IV-C-1, Table I) ----------------------------------------------------------
#: Table I: "all predicted masks smaller than 500 pixels" are background ...
BASELINE_MIN_AREA = 500
#: ... "and also ... more than 80 %" of the image.
BASELINE_MAX_FRACTION = 0.8

# ---- The released code's extra filters (off by default) -----------------------------------------
#: The released code's depth-noise filter: a mask is kept when the mean of its nearest quarter of
#: depth values reaches this many millimetres (``PipelineConfig.released()``).
RELEASED_NOISE_FILTER_MM = 200.0

# ---- Camera -------------------------------------------------------------------------------------
#: The kit's default pinhole intrinsics (pixels) when a dataset publishes none: an ASUS Xtion /
#: Kinect-class sensor at 640 x 480 (fx = fy = 570, principal point at the image centre).
DEFAULT_FX = 570.0
DEFAULT_FY = 570.0
DEFAULT_CX = 319.5
DEFAULT_CY = 239.5

# ---- The datasets (Sec. IV-B) -------------------------------------------------------------------
#: The number of frames the paper evaluates on each dataset (OCID 2,390, OSD 111, HIOD 74); a
#: dataset root with fewer frames gives figures that are not comparable with the published ones.
PAPER_FRAME_COUNTS = {"ocid": 2390, "osd": 111, "hiod": 74}

# ---- Where the kit's folders outside the package are --------------------------------------------
#: The ``zisvfm_lite`` package itself (its source files are fingerprinted by reproduction runs).
PACKAGE_DIR = Path(__file__).resolve().parent
#: The folder holding the package: the repository root of a source checkout (``./kit`` installs it editable).
CHECKOUT_DIR = PACKAGE_DIR.parent
#: The environment variable naming the bundled-scenes folder (default ``<checkout>/data``) ...
DATA_DIR_ENV = "ZISVFM_DATA_DIR"
#: ... and the one naming the real sample frames' folder (default ``<checkout>/../shared/samples``, the
#: development workspace's; a user's clone has none). Both are read when :mod:`zisvfm_lite.scenes.datasets`
#: is first imported (``BUNDLED_DIR``, ``SHARED_SAMPLES_DIR``): set them before importing the kit.
SHARED_SAMPLES_ENV = "ZISVFM_SHARED_SAMPLES"


def _from_env(name: str, default: Path) -> Path:
    value = os.environ.get(name, "").strip()
    return Path(value).expanduser() if value else default


def data_dir() -> Path:
    """The bundled scenes' folder.

    Returns
    -------
    Path
        ``$ZISVFM_DATA_DIR`` when set (and not empty), otherwise the checkout's ``data/``.
    """
    return _from_env(DATA_DIR_ENV, CHECKOUT_DIR / "data")


def shared_samples_dir() -> Path:
    """The real sample frames' folder (it may not exist: a user's clone has none).

    Returns
    -------
    Path
        ``$ZISVFM_SHARED_SAMPLES`` when set (and not empty), otherwise ``../shared/samples``
        next to the checkout.
    """
    return _from_env(SHARED_SAMPLES_ENV, CHECKOUT_DIR.parent / "shared" / "samples")
