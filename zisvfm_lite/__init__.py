"""zisvfm-lite: a tutorial and reproducibility kit for ZISVFM (zero-shot unseen object instance
segmentation in indoor robot scenes from RGB-D, with SAM and DINOv2).

Layout, lowest layer first (layers import one way: from those listed before them):
  constants.py validation.py camera.py   the paper's numbers and folders, argument checks, the camera
  algorithms/   the weight-free parts of the paper, one function per equation / algorithm
  config.py     PipelineConfig, every setting checked when it is made
  evaluation.py the UOIS protocol (overlap / boundary P, R, F and F@.75)
  models/       the three model roles (interfaces.py) and the real SAM / DINOv2 backends
  standins/     weight-free classical stand-ins for the two models (teaching and tests)
  scenes/       the Scene type, bundled synthetic scenes, OCID / OSD / HIOD loaders
  pipeline.py   ZISVFM, the three stages wired together
  reproduce/    the resumable, sharded reproduction runner for the paper's tables
  robot/        point clouds, the support plane, Contact-GraspNet's input, the grasp export
  lessons/ viz/ what the notebooks call; viz only draws
  cli.py        the one command line, ``python -m zisvfm_lite COMMAND``
"""
from types import ModuleType as _ModuleType

from .validation import lazy_getattr as _lazy_getattr
from .algorithms.background import (attention_entropy, background_patch_index, background_similarity,
                                    cls_softmax_attention, entropy_weights, mask_background_scores,
                                    remove_background_masks)
from .algorithms.depth_colormap import RELEASED_COLORIZATION, colorize_depth
from .algorithms.independent_masks import UnionMaskReport, find_union_masks, make_masks_independent, subtract_overlaps
from .algorithms.label_maps import masks_to_labels
from .algorithms.prompts import box_prompt, kmedoids, sample_point_prompts
from .evaluation import METRIC_KEYS, evaluate_dataset, evaluate_frame, summarize
from .config import PipelineConfig
from .constants import KIT_VERSION as __version__
from .pipeline import SegmentationResult, ZISVFM
from .standins import (DepthProposalGenerator, GrabCutPromptedSegmenter, HandcraftedPatchDescriptor,
                       build_standin_backends)
from .scenes import (BUNDLED_DIR, Intrinsics, Scene, bundled_scenes, generate_scene, list_scenes_report, load_scene,
                     open_dataset, shared_sample_scenes)

#: Every public name: those imported above (not the submodules) and the lazy ones below.
__all__ = [name for name, value in globals().items() if not name.startswith("_") and not isinstance(value, _ModuleType)]

# The real backends need torch, timm and segment-anything: their names resolve on first use
# (PEP 562), so `import zisvfm_lite` stays light for the weight-free parts.
_MODEL_NAMES = ("build_foundation_backends", "fetch_models", "checkpoints_available", "resolve_checkpoint",
                "SamProposalGenerator", "SamPromptedSegmenter", "DinoV2Descriptor", "PAPER_AMG_SETTINGS",
                "load_sam", "load_dinov2", "SAM_CHECKPOINTS", "DINOV2_CHECKPOINTS", "DINOV2_VARIANTS")
# The runner also loads the figures (matplotlib, viz): its names resolve on first use too.
_RUNNER_NAMES = ("run_reproduction", "merge_runs", "tau_sweep")
__all__ += list(_MODEL_NAMES) + list(_RUNNER_NAMES)

__getattr__ = _lazy_getattr(__name__, {**dict.fromkeys(_MODEL_NAMES, ".models"),
                                       **dict.fromkeys(_RUNNER_NAMES, ".reproduce")}, globals())
