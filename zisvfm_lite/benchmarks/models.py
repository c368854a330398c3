"""Speed of the foundation-model wrappers on one 480x640 frame, with tiny random models on the CPU.

Run ``python -m zisvfm_lite.benchmarks.models`` (or ``python -m zisvfm_lite.bench models``).
It builds the tiny random SAM / DINOv2 of ``tests/tiny_models.py`` (only in a source
checkout; no weights) and times, on the CPU:

* stage 1: ``SamProposalGenerator`` with the paper's settings except the point grid: 8 x 8 = 64
  prompts by default (``points_per_side``), as the paper's 32 x 32 = 1024 prompts take about
  3 minutes on one CPU thread even with a tiny model: SAM's ``postprocess_masks`` upsamples
  every candidate mask to 1024 x 1024 and then to the frame, which dominates on a CPU. The time
  grows linearly with the number of prompts, and the extrapolation to 32 x 32 is printed;
* stage 2: ``DinoV2Descriptor.describe`` (padded to 490 x 644, 35 x 46 patches);
* stage 3: ``SamPromptedSegmenter``: ``set_image`` once, then 20 objects x 3 points,
  batched through ``predict_torch`` versus one ``SamPredictor.predict`` call per object.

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


def run(print_fn=print, points_per_side: int = 8, full_size: bool = False, full_sam_type: str = "vit_b") -> dict:
    """Print and return per-stage times (seconds) of one 480x640 frame on the CPU."""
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
    return results


if __name__ == "__main__":
    run()
