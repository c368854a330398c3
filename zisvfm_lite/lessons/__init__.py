"""What the lessons run, beyond the method itself: experiments on a few scenes, the reproduction
runner from a notebook, and the exercise checker.

``check("NN.k", answer)`` checks the learner's answer to exercise k of lesson NN
(:mod:`zisvfm_lite.lessons.checking`; the checkers of each lesson are registered by the
``exercises_*`` modules imported below). :mod:`.experiments` runs Tables IV / V and Fig. 9 in
memory and the real-model exercises; :mod:`.reproduction` runs lesson 06's methods and reads
the runs back as tables. :mod:`zisvfm_lite.viz` draws what they return.
"""
from ..reproduce.sweep import TAUS, TauSweepResult, best_tau
from .checking import Hint, check, exercise, verdict
from .experiments import (BackendComparison, EntropyWeightingResult, HeadWeights, PromptAblationResult, PromptVariant,
                          SceneEvaluation, compare_backends, entropy_weighting_ablation, evaluate_scenes,
                          foundation_head_weights, prompt_ablation, prompt_variants, prompting_gain,
                          real_models_skipped, scene_tau_sweep, union_demo_masks)
from .reproduction import (PAPER_METHODS, published_reference, published_table, reproduction_folder, results_table,
                           run_methods, run_rows, show_run_sweep, stored_tau_sweep, sweep_summary, tau_table)
from . import exercises_stages  # noqa: E402,F401 - registers the checkers of lessons 00-03
from . import exercises_results  # noqa: E402,F401 - registers the checkers of lessons 04-07

__all__ = ["check", "verdict", "exercise", "Hint", "TAUS", "TauSweepResult", "best_tau", "BackendComparison",
           "EntropyWeightingResult", "HeadWeights", "PromptAblationResult", "PromptVariant", "SceneEvaluation",
           "compare_backends", "entropy_weighting_ablation", "evaluate_scenes", "foundation_head_weights",
           "prompt_ablation", "prompt_variants", "prompting_gain", "real_models_skipped", "scene_tau_sweep",
           "union_demo_masks", "PAPER_METHODS", "published_reference", "published_table", "reproduction_folder",
           "results_table", "run_methods", "run_rows", "show_run_sweep", "stored_tau_sweep", "sweep_summary",
           "tau_table"]
