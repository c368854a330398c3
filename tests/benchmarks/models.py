"""Speed of the foundation-model wrappers on one 480x640 frame, with tiny random models on the CPU.

Run ``./kit bench models`` (``./kit bench models --help`` lists the options).
It builds the tiny random SAM / DINOv2 of :mod:`tests.support.tiny_models` (no
weights) and times, on the CPU:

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
  and where each generator's time goes (:func:`official_step_timer` for the official one,
  ``last_timings`` for the kit's). With the 32-wide tiny decoder on the CPU, and on CUDA as
  well when present; then with SAM's real 256-wide decoder (:func:`compare_real_decoder`,
  8 x 8 points by default) at torch's default thread count and at one thread.

Options (``./kit bench models --help``): ``--amg-only`` (comparisons only),
``--real-points N`` / ``--tiny-points N`` (grids; 0 skips), ``--threads default,1`` and
``--thresholds permissive,paper``. The paper's grid with the real decoder, as in issue 17:
``./kit bench models --amg-only --tiny-points 0 --real-points 32``.

The tiny models measure the wrappers' own overhead (resizing, padding, post-processing, the
per-prompt decoding loop), not SAM ViT-H or DINOv2 ViT-B: their compute is in the encoders,
which ``full_size=True`` times with randomly initialised full-size architectures (SAM
``vit_b`` by default, DINOv2 ``vitb14_reg``); the weights do not change the time.

Measured once (moved here from the README), 640 x 480 frame, on the kit's shared 2-core x86-64
CPU machine (other jobs running; absolute seconds vary from run to run, each ratio is one run);
the records were identical in every row::

    decoder, thresholds                  points   threads  official   kit       ratio
    real 256-wide, permissive (quiet)    32 x 32  2        280.5 s    113.3 s   x2.48
    real 256-wide, paper (0.88 / 0.95)   32 x 32  2        107.5 s    102.3 s   x1.05
    real 256-wide, permissive            16 x 16  1        101.1 s     52.9 s   x1.91
    real 256-wide, paper                 16 x 16  1         55.2 s     46.4 s   x1.19
    tiny 32-wide, permissive             32 x 32  1        421.7 s     28.9 s   x14.6
    tiny 32-wide, paper                  32 x 32  1         94.5 s     16.4 s   x5.7

Where the time goes at 32 x 32, permissive, real decoder: official decoder 62 %,
``mask_to_rle_pytorch`` 21 %, ``MaskData.cat`` deep copies 11 %; kit decoder 94 %. Both make the
same decoder calls (about 60 ms per prompt here), so with SAM's real decoder on a CPU the ratio
cannot pass x2.2-2.6; with the tiny decoder the post-processing dominates and the kit gains most.
"""
from __future__ import annotations

import contextlib
import os
import time

import numpy as np

from tests.support import tiny_models

FRAME_SHAPE = (480, 640)



def _timed(fn, repeat: int = 1):
    best, out = float("inf"), None
    for _ in range(repeat):
        start = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - start)
    return best, out


def _frame(seed: int = 0):
    tiny = tiny_models
    rgb = tiny.blob_image(*FRAME_SHAPE, seed=seed)
    rng = np.random.default_rng(seed)
    centres = rng.uniform((40, 40), (FRAME_SHAPE[1] - 40, FRAME_SHAPE[0] - 40), size=(20, 2))
    points = [np.clip(c + rng.normal(0, 10, (3, 2)), 0, np.array(FRAME_SHAPE[::-1]) - 1) for c in centres]
    return tiny, rgb, points


def time_stages(sam, dinov2, rgb, points, print_fn=print, label="tiny", amg_overrides=None) -> dict:
    """Time the three wrappers on one frame.

    Parameters
    ----------
    sam, dinov2 : torch.nn.Module
        The SAM and DINOv2 models.
    rgb : numpy.ndarray
        (H, W, 3) uint8 frame.
    points : list of numpy.ndarray
        Stage-3 prompts, one (K, 2) array per object.
    print_fn : callable
        Where the lines go.
    label : str
        Names the models in the header line.
    amg_overrides : dict, optional
        Stage-1 settings changed from the paper's.

    Returns
    -------
    dict
        Seconds per stage (``stage1_amg``, ``stage2_dinov2``, ``stage3_*``).
    """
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


#: The two threshold settings of the comparison (the paper's are ``paper_amg_settings()``'s).
AMG_THRESHOLDS = {"permissive": {"pred_iou_thresh": 0.0, "stability_score_thresh": 0.0}, "paper": {}}

#: Steps of the official generator timed by :func:`official_step_timer`, with the helpers they wrap
#: (names in ``segment_anything.automatic_mask_generator``; ``upsample`` is ``Sam.postprocess_masks``).
OFFICIAL_STEPS = {"stability_boxes": ("calculate_stability_score", "batched_mask_to_box", "is_box_near_crop_edge",
                                      "uncrop_masks"),
                  "rle": ("mask_to_rle_pytorch",), "nms": ("batched_nms",), "records": ("rle_to_mask", "area_from_rle")}


@contextlib.contextmanager
def official_step_timer(sam):
    """Time the steps of ``SamAutomaticMaskGenerator.generate`` without changing what it computes.

    Wraps, for the duration of the ``with`` block, the module-level helpers the official
    generator calls (:data:`OFFICIAL_STEPS`), ``MaskData.cat`` (the per-batch deep copies),
    ``sam.postprocess_masks`` (upsampling) and, through forward hooks, the image encoder and the
    prompt encoder + mask decoder (``decoder``: the same forward calls as the kit's).

    Parameters
    ----------
    sam : segment_anything.modeling.Sam
        The model the generator runs.

    Yields
    ------
    dict
        ``{step: seconds}``, filled while the block runs.
    """
    import segment_anything.automatic_mask_generator as amg_module
    from segment_anything.utils.amg import MaskData

    seconds, starts, undo = {}, {}, []

    def timed(step, fn):
        def wrapper(*args, **kwargs):
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                seconds[step] = seconds.get(step, 0.0) + time.perf_counter() - start
        return wrapper

    for step, names in OFFICIAL_STEPS.items():
        for name in names:
            undo.append((amg_module, name, getattr(amg_module, name)))
            setattr(amg_module, name, timed(step, getattr(amg_module, name)))
    undo.append((MaskData, "cat", MaskData.cat))
    MaskData.cat = timed("cat_deepcopy", MaskData.cat)
    sam.postprocess_masks = timed("upsample", sam.postprocess_masks)  # instance attribute, deleted below
    for step, module in (("encoder", sam.image_encoder), ("decoder", sam.prompt_encoder),
                         ("decoder", sam.mask_decoder)):
        undo.append(module.register_forward_pre_hook(lambda *_, m=module: starts.__setitem__(m, time.perf_counter())))
        undo.append(module.register_forward_hook(
            lambda *_, m=module, s=step: seconds.__setitem__(s, seconds.get(s, 0.0) + time.perf_counter() - starts[m])))
    try:
        yield seconds
    finally:
        del sam.postprocess_masks
        for item in reversed(undo):
            if isinstance(item, tuple):
                setattr(*item)
            else:
                item.remove()


def _breakdown(steps: dict, total: float) -> str:
    """``step s (share %)`` for each step, largest first, with the untimed rest."""
    steps = {**steps, "rest": max(total - sum(steps.values()), 0.0)}
    ordered = sorted(steps.items(), key=lambda kv: -kv[1])
    return ", ".join(f"{k} {v:.2f} s ({100 * v / total:.0f} %)" for k, v in ordered)


def _kit_steps(kit) -> dict:
    """The kit's ``last_timings`` in the comparison's step names (model, upsample, stability_boxes, ...)."""
    return {("stability_boxes" if k == "filters" else k): v for k, v in kit.last_timings.items()}


def compare_amg(sam, rgb, print_fn=print, label: str = "tiny SAM", points_per_side: int = 32,
                device: str = "cpu", thresholds=("permissive", "paper"), threads: int | None = None) -> dict:
    """Official vs kit stage-1 generator on the same model and frame, in the same run.

    Parameters
    ----------
    sam : segment_anything.modeling.Sam
        The model both generators run.
    rgb : numpy.ndarray
        (H, W, 3) uint8 frame.
    print_fn : callable
        Where the lines go.
    label : str
        Names the model in the header line.
    points_per_side : int
        The point grid (the paper's is 32).
    device : str
        ``"cpu"`` or ``"cuda"``.
    thresholds : sequence of str
        Keys of :data:`AMG_THRESHOLDS`: ``"permissive"`` (predicted IoU and stability at 0: every
        candidate reaches the post-processing, as with trained weights) and/or ``"paper"``.
    threads : int, optional
        CPU threads for this comparison (restored afterwards); default: as set.

    Returns
    -------
    dict
        ``{setting: {"official_s", "kit_s", "ratio", "records", "candidates", "after_filters",
        "identical", "kit_steps", "official_steps"}}`` (steps in seconds).
    """
    import torch

    before = torch.get_num_threads()
    if threads is not None:
        torch.set_num_threads(threads)
    try:
        sam = sam.to(device).eval()
        cpu = f", {torch.get_num_threads()} thread(s)" if device == "cpu" else ""
        print_fn(f"[{label}] stage 1 official vs kit generator, {points_per_side}^2 points, frame "
                 f"{rgb.shape[0]}x{rgb.shape[1]}, {device}{cpu}")
        _warm_up(sam, rgb, device)
        return {name: _compare_one(sam, rgb, print_fn, name, points_per_side, device) for name in thresholds}
    finally:
        torch.set_num_threads(before)


def _warm_up(sam, rgb, device: str) -> None:
    """One untimed one-prompt run, so that neither timed generator pays the first call's set-up."""
    from zisvfm_lite.models.fast_amg import FastAutomaticMaskGenerator

    _timed_generate(FastAutomaticMaskGenerator(sam, points_per_side=1), rgb, device)


def _compare_one(sam, rgb, print_fn, name: str, points_per_side: int, device: str) -> dict:
    from segment_anything import SamAutomaticMaskGenerator

    from zisvfm_lite.models.fast_amg import FastAutomaticMaskGenerator
    from zisvfm_lite.models.sam import paper_amg_settings

    settings = paper_amg_settings(points_per_side=points_per_side, **AMG_THRESHOLDS[name])
    with official_step_timer(sam) as official_steps:
        official_s, official = _timed_generate(SamAutomaticMaskGenerator(sam, **settings), rgb, device)
    kit = FastAutomaticMaskGenerator(sam, **settings)
    kit_s, records = _timed_generate(kit, rgb, device)
    r = {"official_s": official_s, "kit_s": kit_s, "ratio": official_s / kit_s, "records": len(records),
         **{k: kit.last_counts[k] for k in ("candidates", "after_filters")},
         "identical": _records_identical(official, records), "kit_steps": _kit_steps(kit),
         "official_steps": dict(official_steps)}
    print_fn(f"  {name:10s} thresholds: official {official_s:.2f} s, kit {kit_s:.2f} s -> x{r['ratio']:.2f}; "
             f"{r['candidates']} candidates, {r['after_filters']} past the thresholds, {r['records']} records; "
             f"records identical: {r['identical']}")
    print_fn(f"    official: {_breakdown(r['official_steps'], official_s)}")
    print_fn(f"    kit:      {_breakdown(r['kit_steps'], kit_s)}")
    decoder, official_decoder = r["kit_steps"].get("decoder", 0.0), r["official_steps"].get("decoder", 0.0)
    if decoder and official_decoder:
        apart = (" (more than 20 % apart: a busy CPU, or the official post-processing's memory traffic slowing"
                 " its decoder; check the load and rerun)") if abs(official_decoder / decoder - 1) > 0.2 else ""
        print_fn(f"    decoder (the same calls in both): official {official_decoder:.2f} s, kit {decoder:.2f} s"
                 f"{apart}; "
                 f"bound: the kit is never faster than its decoder -> at most x{official_s / decoder:.2f}")
    return r


def default_threads() -> int:
    """The CPUs this process may run on: torch's default thread count (before ``./kit bench`` pins 1).

    Returns
    -------
    int
        ``len(os.sched_getaffinity(0))`` where available, else ``os.cpu_count()``.
    """
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def compare_real_decoder(rgb, print_fn=print, points_per_side: int = 16, thread_counts=None,
                         thresholds=("permissive", "paper"), sam=None) -> dict:
    """:func:`compare_amg` with SAM's real 256-wide mask decoder (``tiny_sam_official``) on the CPU.

    Parameters
    ----------
    rgb : numpy.ndarray
        (H, W, 3) uint8 frame.
    print_fn : callable
        Where the lines go.
    points_per_side : int
        The point grid (16 for development, 32 for the paper's).
    thread_counts : sequence of int, optional
        One comparison per count; default ``(default_threads(), 1)``.
    thresholds : sequence of str
        Keys of :data:`AMG_THRESHOLDS`.
    sam : segment_anything.modeling.Sam, optional
        The model; default the tiny models' ``tiny_sam_official()`` (via :func:`_frame`).

    Returns
    -------
    dict
        ``{threads: compare_amg(...)}``.
    """
    counts = list(dict.fromkeys(thread_counts or (default_threads(), 1)))
    sam = sam if sam is not None else _frame()[0].tiny_sam_official()
    return {n: compare_amg(sam, rgb, print_fn, "tiny encoder + SAM's real 256-wide decoder", points_per_side,
                           "cpu", thresholds, n) for n in counts}


def run(print_fn=print, points_per_side: int = 8, full_size: bool = False, full_sam_type: str = "vit_b",
        amg_points_per_side: int = 32, compare: bool = True, real_points_per_side: int | None = 8,
        real_threads=None, stages: bool = True, thresholds=("permissive", "paper")) -> dict:
    """Print and return per-stage times (seconds) of one 480x640 frame on the CPU.

    Parameters
    ----------
    print_fn : callable
        Where the lines go.
    points_per_side : int
        The stage-1 grid of the per-stage timings.
    full_size : bool
        Also time randomly initialised full-size SAM (``full_sam_type``) and DINOv2 vitb14_reg.
    full_sam_type : str
        ``"vit_b"``, ``"vit_l"`` or ``"vit_h"``.
    amg_points_per_side : int or None
        Grid of :func:`compare_amg` with the 32-wide tiny decoder (CPU, and CUDA when present);
        None skips it.
    compare : bool
        False skips every official-vs-kit comparison.
    real_points_per_side : int or None
        Grid of :func:`compare_real_decoder` (SAM's real decoder, CPU); None skips it.
    real_threads : sequence of int, optional
        Thread counts of the real-decoder comparison (default: torch's default and 1).
    stages : bool
        False skips the per-stage timings (only the comparisons run).
    thresholds : sequence of str
        Threshold settings of the comparisons (:data:`AMG_THRESHOLDS`).

    Returns
    -------
    dict
        Seconds per stage (``"tiny"``, ``"full"``) and the comparisons (``"amg_cpu"``,
        ``"amg_cuda"``, ``"amg_real_decoder"``).
    """
    tiny, rgb, points = _frame()
    results = {}
    if stages:
        results["tiny"] = time_stages(tiny.tiny_sam(), tiny.tiny_dinov2(), rgb, points, print_fn, "tiny models",
                                      amg_overrides={"points_per_side": points_per_side})
        if points_per_side != 32:
            scale = (32 / points_per_side) ** 2
            print_fn(f"  stage 1 at the paper's 32^2 points: at least {results['tiny']['stage1_amg'] * scale:.0f} s "
                     f"(x{scale:.0f}, linear in the number of prompts)")
    if stages and full_size:
        from segment_anything import sam_model_registry

        from zisvfm_lite.models.dinov2 import create_dinov2_model

        sam = sam_model_registry[full_sam_type](checkpoint=None).eval()
        dinov2 = create_dinov2_model("vitb14_reg").eval()
        results["full"] = time_stages(sam, dinov2, rgb, points, print_fn,
                                      f"random-init SAM {full_sam_type} + DINOv2 vitb14_reg",
                                      amg_overrides={"points_per_side": points_per_side})
    if compare and amg_points_per_side:
        import torch

        for device in ("cpu", "cuda") if torch.cuda.is_available() else ("cpu",):
            results[f"amg_{device}"] = compare_amg(tiny.tiny_sam(), rgb, print_fn, "tiny SAM, 32-wide decoder",
                                                   amg_points_per_side, device, thresholds)
    if compare and real_points_per_side:
        results["amg_real_decoder"] = compare_real_decoder(rgb, print_fn, real_points_per_side, real_threads,
                                                           thresholds, tiny.tiny_sam_official())
    return results


def main(argv=None) -> int:
    """``./kit bench models [options]``: the benchmark with chosen comparisons.

    Parameters
    ----------
    argv : list of str, optional
        Options (default ``sys.argv[1:]``); ``--help`` lists them.

    Returns
    -------
    int
        0.
    """
    import argparse

    parser = argparse.ArgumentParser(prog="./kit bench models",
                                     description="Official vs kit stage-1 generator (and the per-stage timings).")
    parser.add_argument("--amg-only", action="store_true", help="only the official-vs-kit stage-1 comparisons")
    parser.add_argument("--real-points", type=int, default=8, metavar="N",
                        help="grid N x N with SAM's real decoder (0: skip; 32 is the paper's; default 8)")
    parser.add_argument("--tiny-points", type=int, default=32, metavar="N",
                        help="grid N x N with the 32-wide tiny decoder (0: skip; default 32)")
    parser.add_argument("--threads", default="default,1",
                        help="thread counts of the real-decoder comparison, comma-separated; 'default' = "
                             f"torch's default ({default_threads()} here); default 'default,1'")
    parser.add_argument("--thresholds", default="permissive,paper", help="permissive and/or paper, comma-separated")
    args = parser.parse_args(argv)
    threads = [default_threads() if t.strip() == "default" else int(t) for t in args.threads.split(",")]
    thresholds = [t.strip() for t in args.thresholds.split(",")]
    unknown = [t for t in thresholds if t not in AMG_THRESHOLDS]
    if unknown or any(n < 1 for n in threads):
        parser.error(f"--thresholds: expected some of {sorted(AMG_THRESHOLDS)}; --threads: positive counts")
    run(stages=not args.amg_only, amg_points_per_side=args.tiny_points, real_points_per_side=args.real_points,
        real_threads=threads, thresholds=thresholds)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
