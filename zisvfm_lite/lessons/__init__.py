"""What the lessons run, beyond the method itself: experiments on a few scenes, the reproduction
runner from a notebook, and the exercise checker.

``check("NN.k", answer)`` checks the learner's answer to exercise k of lesson NN
(:mod:`zisvfm_lite.lessons.checking`, with the checkers of lessons 00-03; those of 04-07 are
registered by :mod:`.exercises_results`, imported below). :mod:`.experiments` runs Tables IV / V
and Fig. 9 in memory, the real-model exercises and lesson 06's methods, and reads the runs back
as tables. :mod:`zisvfm_lite.viz` draws what they return.
"""
from ..reproduce.sweep import TAUS, TauSweepResult, best_tau
from .checking import Hint, check, exercise, verdict
from .experiments import (PAPER_METHODS, BackendComparison, HeadWeights, PromptVariant, SceneEvaluation,
                          compare_backends, entropy_weighting_ablation, evaluate_scenes, foundation_head_weights,
                          prompt_ablation, prompt_variants, prompting_gain, published_reference, published_table,
                          real_models_skipped, reproduction_folder, results_table, run_methods, run_rows,
                          scene_tau_sweep, show_run_sweep, stored_tau_sweep, sweep_summary, tau_table,
                          union_demo_masks)
from . import exercises_results  # noqa: E402 - registers the checkers of lessons 04-07
