"""The one home of every paper constant and kit default (read by ``PipelineConfig`` and the rest).

Each name cites where its value comes from: the paper (/work/shared/paper, Sec. III / IV and
Table I), the authors' released code (Yinmlmaoliang/zisvfm), or the kit's own choice. Change a
value here and every module that uses it follows; docstrings may still quote the number.
"""
from __future__ import annotations

# ---- The two foundation models (Sec. IV-A) ------------------------------------------------------
#: SAM with a ViT-H backbone for stages 1 and 3.
PAPER_SAM_MODEL = "vit_h"
#: DINOv2 ViT-B/14 with registers for stage 2.
PAPER_DINOV2_VARIANT = "vitb14_reg"
#: The pair the published tables come from.
PAPER_PAIR = (PAPER_SAM_MODEL, PAPER_DINOV2_VARIANT)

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
