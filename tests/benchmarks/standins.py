"""Speed and quality of the weight-free STAND-IN pipeline (not the paper's SAM / DINOv2).

Run ``./kit bench standins``. On every bundled synthetic scene, on the
stand-ins' tuning set (``zisvfm_lite.scenes.synthetic.STRESS``: the seeded
``household_clutter`` recipe with touching, thin, dark and reflective objects and a far
wall, and ``fruit_on_dark_table`` with a pile of touching fruit, balls on a box, dark
objects on a dark table and the table's front edge) and on the real samples in
``../shared/samples`` (when present) it runs
``ZISVFM(PipelineConfig(backend="standin")).segment(rgb, depth, scene.intrinsics)`` on one
thread and prints

* the configuration the numbers were measured with (tau, mask scoring rule, stand-in
  options);
* the time of every stage per scene (the first frame is run once beforehand, so imports
  and first-call setup are not counted) and the CPU time of the whole frame (``cpu``:
  ``time.process_time``, which a loaded machine does not inflate as it does wall time),
  and any warning the stand-ins raised on the frame (e.g.
  "no depth measured in this frame");
* overlap and boundary P / R / F and F@.75 per scene and averaged per scene group;
* the ablation that shows what each stage earns, from the same run: the independent
  proposals of stage 1 + Algorithm 1 ("raw"), after stage 2's background removal
  ("- bg"), and after stage 3's prompted masks ("+ prompts", the final output).

Every number printed is stand-in output; the paper's figures come from SAM + DINOv2.
"""
from __future__ import annotations

import time
import warnings

import numpy as np

from zisvfm_lite.algorithms.label_maps import masks_to_labels
from zisvfm_lite.evaluation import evaluate_frame
from zisvfm_lite.pipeline import PipelineConfig, ZISVFM
from zisvfm_lite.scenes import bundled_scenes, shared_sample_scenes
from zisvfm_lite.scenes.synthetic import STRESS, generate_scene

STAGES = ("raw", "- bg", "+ prompts")
STAGE_TITLES = {"raw": "raw (stage 1 + Alg. 1)", "- bg": "- bg (after stage 2)", "+ prompts": "+ prompts (stage 3)"}
METRICS = ("overlap_precision", "overlap_recall", "overlap_f", "boundary_precision", "boundary_recall",
           "boundary_f", "f_at_075")
SHORT = ("OP", "OR", "OF", "BP", "BR", "BF", "F@.75")
TIMING_KEYS = ("stage1_proposals", "algorithm1", "stage2_descriptor", "stage2_scoring", "stage3_prompts", "total",
               "cpu")


def evaluate_scene(model, scene) -> tuple[dict, dict]:
    """Run one scene through the pipeline and score every stage.

    Parameters
    ----------
    model : ZISVFM
        A pipeline (here with the stand-in backends).
    scene : Scene
        The frame and its labels.

    Returns
    -------
    (metrics, timings)
        {stage: metrics, "counts", "warnings"} and the pipeline's per-stage wall
        times plus ``cpu``, the CPU time of the whole frame (s).
    """
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        cpu = time.process_time()
        result = model.segment(scene.rgb, scene.depth, scene.intrinsics)
        cpu = time.process_time() - cpu
    gt = np.asarray(scene.labels)
    metrics = {
        "raw": evaluate_frame(masks_to_labels(result.independent_proposals), gt),
        "- bg": evaluate_frame(masks_to_labels(result.kept_proposals), gt),
        "+ prompts": evaluate_frame(result.labels, gt),
    }
    metrics["counts"] = result.counts()
    metrics["warnings"] = sorted({str(w.message) for w in caught})
    return metrics, {**result.timings, "cpu": cpu}


def scene_groups():
    """[(title, scenes)]: the bundled scenes, the synthetic tuning set and the real samples when present."""
    groups = [("bundled (synthetic)", bundled_scenes()),
              ("tuning set (synthetic, household_clutter 0-3, fruit_on_dark_table 0-2)",
               [generate_scene(recipe, seed, name=name) for name, (recipe, seed) in STRESS.items()])]
    real = shared_sample_scenes()
    if real:
        groups.append(("real samples (../shared/samples)", real))
    return groups


def _row(name: str, m: dict) -> str:
    return f"  {name:28s}" + "".join(f"{100 * m[k]:7.1f}" for k in METRICS)


def run(print_fn=print, groups=None) -> dict:
    """Print the timing and quality tables.

    Parameters
    ----------
    print_fn : callable
        Where the lines go (default ``print``).
    groups : list of (title, scenes) or None
        The scene groups (default: bundled, tuning set, real samples when present).

    Returns
    -------
    dict
        {group: {scene: {stage: metrics}}}.
    """
    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    print_fn("STAND-IN pipeline (weight-free classical models, NOT the paper's SAM/DINOv2)")
    print_fn(model.backends.label())
    c = model.config
    print_fn(f"config: tau = {c.tau}, patch_assignment = {c.patch_assignment!r} (coverage > {c.coverage_threshold}), "
             f"entropy_weighting = {c.entropy_weighting}, prompt_type = {c.prompt_type!r}, "
             f"standin_options = {c.standin_options or 'defaults'}")
    groups = groups if groups is not None else scene_groups()
    if groups and groups[0][1]:
        model.segment(groups[0][1][0].rgb, groups[0][1][0].depth)     # warm-up: imports, caches
    results: dict = {}
    timings_all = []
    for title, scenes in groups:
        print_fn(f"\n== {title}: {len(scenes)} scenes")
        print_fn(f"  {'seconds per stage':26s}" + "  ".join(f"{k:>17s}" for k in TIMING_KEYS) + "   counts")
        per_scene = {}
        for scene in scenes:
            metrics, timings = evaluate_scene(model, scene)
            per_scene[scene.name] = metrics
            timings_all.append(timings["cpu"])
            print_fn(f"  {scene.name:26s}" + "  ".join(f"{timings.get(k, float('nan')):17.2f}" for k in TIMING_KEYS)
                     + f"   {metrics['counts']}")
            for message in metrics["warnings"]:
                print_fn(f"    warning on {scene.name}: {message}")
        results[title] = per_scene
        print_fn(f"\n  final output (+ prompts), per scene, % {'':5s}" + "".join(f"{s:>7s}" for s in SHORT))
        for name, metrics in per_scene.items():
            print_fn(_row(name, metrics["+ prompts"]))
        print_fn(_row("average", _mean([m["+ prompts"] for m in per_scene.values()])))
        print_fn(f"\n  ablation (average over scenes), % {'':12s}" + "".join(f"{s:>7s}" for s in SHORT))
        for stage in STAGES:
            print_fn(_row(STAGE_TITLES[stage], _mean([m[stage] for m in per_scene.values()])))
    if timings_all:
        print_fn(f"\nwhole stand-in pipeline, one thread, CPU time: median {np.median(timings_all):.2f} s, "
                 f"max {np.max(timings_all):.2f} s per frame, {sum(t > 3.0 for t in timings_all)} of "
                 f"{len(timings_all)} frames over 3 s (stand-in output; the per-stage wall times above grow "
                 "with the machine's load)")
    return results


def _mean(records: list[dict]) -> dict:
    return {k: float(np.mean([r[k] for r in records])) for k in METRICS}

