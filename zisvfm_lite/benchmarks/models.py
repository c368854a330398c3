"""Speed of the foundation-model wrappers on one 480x640 frame, with tiny random models on the CPU.

Run ``python -m zisvfm_lite.benchmarks.models`` (or ``python -m zisvfm_lite.bench models``).
It builds the tiny random SAM / DINOv2 of ``tests/tiny_models.py`` (only in a source
checkout; no weights) and times, on the CPU:

* stage 1: ``SamProposalGenerator`` (the kit's generator, its default) with the paper's settings
  except the point grid: 8 x 8 = 64 prompts by default (``points_per_side``). The time grows
  linearly with the number of prompts, and the extrapolation to 32 x 32 is printed;
* stage 2: ``DinoV2Descriptor.describe`` (padded to 490 x 644, 35 x 46 patches);
* stage 3: ``SamPromptedSegmenter``: ``set_image`` once, then 20 objects x 3 points,
  batched through ``predict_torch`` versus one ``SamPredictor.predict`` call per object.

* stage 1, official vs kit generator (:func:`compare_amg`): ``SamAutomaticMaskGenerator`` and
  :class:`~zisvfm_lite.models.fast_amg.FastAutomaticMaskGenerator` on the same model, frame
  and settings, in the same run, at the paper's 32 x 32 points: once with permissive thresholds
  (predicted IoU and stability at 0, so every candidate reaches the post-processing, as with
  trained weights) and once with the paper's thresholds (random weights pass few: decoder
  bound). It prints both times, the ratio, the mask counts, whether the records are identical
  and the kit's time per step. On the CPU, and on CUDA as well when present.

The tiny models measure the wrappers' own overhead (resizing, padding, post-processing, the
per-prompt decoding loop), not SAM ViT-H or DINOv2 ViT-B: their compute is in the encoders,
which ``full_size=True`` times with randomly initialised full-size architectures (SAM
``vit_b`` by default, DINOv2 ``vitb14_reg``); the weights do not change the time.
"""
from __future__ import annotations

import time

import numpy as np
from . import load_test_module

FRAME_SHAPE = (480, 640)



def _timed(fn, repeat: int = 1):
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def _frame(seed: int = 0):
    tiny = load_test_module("tiny_models", required=True)
    rgb = tiny.blob_image(*FRAME_SHAPE, seed=seed)
    rng = np.random.default_rng(seed)
    centres = rng.uniform((40, 40), (FRAME_SHAPE[1] - 40, FRAME_SHAPE[0] - 40), size=(20, 2))
    points = [np.clip(c + rng.normal(0, 10, (3, 2)), 0, np.array(FRAME_SHAPE[::-1]) - 1) for c in centres]
    return tiny, rgb, points


def time_stages(sam, dinov2, rgb, points, print_fn=print, label="tiny", amg_overrides=None) -> dict:
    """Time the three wrappers on one frame; returns seconds per stage."""
    import torch

    from zisvfm_lite.models.dinov2 import DinoV2Descriptor
    from zisvfm_lite.models.sam import SamPromptedSegmenter, SamProposalGenerator

    times = {}
    generator = SamProposalGenerator(sam, device="cpu", **(amg_overrides or {}))
    times["stage1_amg"], records = _timed(lambda: generator.generate(rgb))
    descriptor = DinoV2Descriptor(dinov2, device="cpu")
    times["stage2_dinov2"], feats = _timed(lambda: descriptor.describe(rgb), repeat=2)
    segmenter = SamPromptedSegmenter(sam, device="cpu")
    times["stage3_set_image"], _ = _timed(lambda: segmenter.set_image(rgb))
    times["stage3_batched_20"], _ = _timed(lambda: segmenter.segment(points=points), repeat=2)
    predictor = segmenter.predictor  # the same image embedding, decoded one object at a time

    def per_object():
        with torch.inference_mode():
            return [predictor.predict(point_coords=p, point_labels=np.ones(len(p)), multimask_output=False)
                    for p in points]

    times["stage3_loop_20"], _ = _timed(per_object, repeat=2)
    grid = "x".join(map(str, feats.grid_shape))
    print_fn(f"[{label}] frame {FRAME_SHAPE[0]}x{FRAME_SHAPE[1]}, CPU, {torch.get_num_threads()} thread(s)")
    print_fn(f"  stage 1  AMG {generator.settings['points_per_side']}^2 points: {times['stage1_amg']:.2f} s "
             f"({len(records)} records)")
    print_fn(f"  stage 2  DINOv2 describe ({grid} patches): {times['stage2_dinov2']:.3f} s")
    print_fn(f"  stage 3  set_image: {times['stage3_set_image']:.2f} s; 20 objects x 3 points batched: "
             f"{times['stage3_batched_20']:.3f} s vs one call per object: {times['stage3_loop_20']:.3f} s")
    return times


def _records_identical(official: list, kit: list) -> bool:
    if len(official) != len(kit):
        return False
    for ref, rec in zip(official, kit):
        if list(ref) != list(rec) or not np.array_equal(ref["segmentation"], rec["segmentation"]):
            return False
        if any(ref[k] != rec[k] or type(ref[k]) is not type(rec[k]) for k in ref if k != "segmentation"):
            return False
    return True


def _timed_generate(generator, rgb, device) -> tuple[float, list]:
    import torch

    def call():
        with torch.inference_mode():
            out = generator.generate(rgb)
        if device == "cuda":
            torch.cuda.synchronize()
        return out

    return _timed(call)


def compare_amg(sam, rgb, print_fn=print, label: str = "tiny SAM", points_per_side: int = 32,
                device: str = "cpu") -> dict:
    """Official vs kit stage-1 generator on the same model and frame, permissive and paper thresholds.

    Returns ``{setting: {"official_s", "kit_s", "ratio", "records", "candidates",
    "after_filters", "identical", "kit_steps"}}``.
    """
    import torch
    from segment_anything import SamAutomaticMaskGenerator

    from zisvfm_lite.models.fast_amg import FastAutomaticMaskGenerator
    from zisvfm_lite.models.sam import paper_amg_settings

    sam = sam.to(device).eval()
    threads = f", {torch.get_num_threads()} thread(s)" if device == "cpu" else ""
    print_fn(f"[{label}] stage 1 official vs kit generator, {points_per_side}^2 points, frame "
             f"{rgb.shape[0]}x{rgb.shape[1]}, {device}{threads}")
    results = {}
    for name, thresholds in (("permissive", {"pred_iou_thresh": 0.0, "stability_score_thresh": 0.0}),
                             ("paper", {})):
        settings = paper_amg_settings(points_per_side=points_per_side, **thresholds)
        official_s, official = _timed_generate(SamAutomaticMaskGenerator(sam, **settings), rgb, device)
        kit = FastAutomaticMaskGenerator(sam, **settings)
        kit_s, records = _timed_generate(kit, rgb, device)
        steps = {k: round(v, 2) for k, v in sorted(kit.last_timings.items(), key=lambda kv: -kv[1])}
        results[name] = {"official_s": official_s, "kit_s": kit_s, "ratio": official_s / kit_s,
                         "records": len(records), **{k: kit.last_counts[k] for k in ("candidates", "after_filters")},
                         "identical": _records_identical(official, records), "kit_steps": steps}
        r = results[name]
        print_fn(f"  {name:10s} thresholds: official {official_s:.2f} s, kit {kit_s:.2f} s -> x{r['ratio']:.1f}; "
                 f"{r['candidates']} candidates, {r['after_filters']} past the thresholds, {r['records']} records; "
                 f"records identical: {r['identical']}")
        print_fn(f"             kit time per step (s): {steps}")
    return results


def run(print_fn=print, points_per_side: int = 8, full_size: bool = False, full_sam_type: str = "vit_b",
        amg_points_per_side: int = 32, compare: bool = True) -> dict:
    """Print and return per-stage times (seconds) of one 480x640 frame on the CPU.

    ``compare``: also run :func:`compare_amg` (official vs kit stage 1) at
    ``amg_points_per_side`` points per side on the CPU, and on CUDA when present.
    """
    tiny, rgb, points = _frame()
    results = {"tiny": time_stages(tiny.tiny_sam(), tiny.tiny_dinov2(), rgb, points, print_fn, "tiny models",
                                   amg_overrides={"points_per_side": points_per_side})}
    if points_per_side != 32:
        scale = (32 / points_per_side) ** 2
        print_fn(f"  stage 1 at the paper's 32^2 points: at least {results['tiny']['stage1_amg'] * scale:.0f} s "
                 f"(x{scale:.0f}, linear in the number of prompts)")
    if full_size:
        from segment_anything import sam_model_registry

        from zisvfm_lite.models.dinov2 import create_dinov2_model

        sam = sam_model_registry[full_sam_type](checkpoint=None).eval()
        dinov2 = create_dinov2_model("vitb14_reg").eval()
        results["full"] = time_stages(sam, dinov2, rgb, points, print_fn,
                                      f"random-init SAM {full_sam_type} + DINOv2 vitb14_reg",
                                      amg_overrides={"points_per_side": points_per_side})
    if compare:
        import torch

        results["amg_cpu"] = compare_amg(tiny.tiny_sam(), rgb, print_fn, "tiny SAM, 32-wide decoder",
                                         amg_points_per_side, "cpu")
        if torch.cuda.is_available():
            results["amg_cuda"] = compare_amg(tiny.tiny_sam(), rgb, print_fn, "tiny SAM, 32-wide decoder",
                                              amg_points_per_side, "cuda")
    return results


if __name__ == "__main__":
    run()
