"""Figure and table functions for the tutorial notebooks, one module per notebook topic.

The notebooks stay thin: each code cell calls one or two of these and draws. Every figure
function returns a matplotlib ``Figure``; outputs of the models carry the backend in their
title (``common.STANDIN_TAG`` for the weight-free stand-ins). Tables are :class:`RichTable` (HTML in
JupyterLab, aligned text for ``pytest --nbval``) with rounded numbers, so the outputs are stable.

  common      figure sizes, the label palette, overlays, titles, layout, tables and ``stable_format``
  data        notebook 00: the scene gallery, label conventions, the pipeline at a glance
  stage1      notebook 01: colorized depth, the automatic mask generator, Algorithm 1
  stage2      notebooks 02 and 03: attention heads, Eq. (1)-(5), background scores against tau;
              point / box prompts and what prompting changes
  evaluation  notebook 04: the UOIS metrics on a toy example, per-scene scores, failure cases
  ablations   notebooks 05 and 06: Table IV, Fig. 9, Table V and the reproduction runs beside the
              paper's numbers
  robot       notebook 07: object point clouds and grasp candidates
  interactive the notebooks' set-up (seeds, threads, style, inline PNGs), the figure saver, and the
              sliders (ipywidgets): tau over stored scores, theta / k_max of Algorithm 1

viz only draws. The experiments the lessons run (one run per scene, Table IV / V, Fig. 9, the
reproduction runner over several methods, the real-model exercises) live in
:mod:`zisvfm_lite.lessons`, which returns named result types. The choice of scenes is
:mod:`zisvfm_lite.scenes.datasets`; its names are re-exported here.
"""
from ..scenes.datasets import load_scenes, pick_scene
from .ablations import (comparison_table, model_pairs_table, show_comparison, show_runs, show_tau_sweep,
                        show_worst_frames)
from .common import RichTable, finish, label_image, stable_format
from .interactive import algorithm1_slider, setup_notebook, tau_slider
from .data import (backend_table, label_conventions, ocid_label_demo, scene_summary, show_label_convention,
                   show_pipeline_overview, show_scene, show_scenes)
from .evaluation import (failure_table, match, metrics_table, show_boundaries, show_failure_cases, show_matching,
                         show_predictions, toy_example, toy_hand_computation, worst_scene)
from .stage1 import (algorithm1_counts, point_status_table, show_colorizations, show_overlap_removal, show_point_grid,
                     show_proposal_gallery, show_rgb_vs_depth_edges, show_stability_of, show_union_masks,
                     union_table)
from .stage2 import (edge_change_table, head_weights_table, prompting_gain_table, score_table, show_attention_heads,
                     show_background_patch, show_edge_changes, show_entropy_weights, show_kept_removed,
                     show_point_prompts, show_prompt_comparison, show_scores_vs_tau, show_similarity_map,
                     weights_table)
