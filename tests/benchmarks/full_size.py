"""What one 640x480 frame costs with the real architectures: ``./kit bench models --full-size``.

Each model is built at full size with **random weights** (no download: the compute does not
depend on the weight values) and timed per stage on one frame of the bundled scenes, in its
own child process so that its peak memory is its own:

* SAM v1 (``vit_b``, ``vit_h``) and SAM 2.1 (``sam2.1_hiera_tiny``, ``sam2.1_hiera_large``):

  - ``encoder``: the image encoder on the colorized depth. A frame runs it twice (stage 1 on
    the colorized depth, stage 3 on the RGB image, same input size), so the per-frame total
    counts it twice; it is timed once, and its embedding serves both decoders below;
  - ``prompted``: stage 3's decoder for 20 objects x 3 point prompts, batched;
  - ``generator``: the automatic mask generator's decoding of the point grid and its
    post-processing (filtering, NMS, RLE) with the paper's settings, the encoder excluded.
    Its cost grows with the number of masks that survive the quality filters, so the row
    states them (candidates decoded -> records kept). Random weights keep few masks;
    ``--survive-all`` adds a run with both quality thresholds at 0 (every candidate reaches
    NMS), the upper bound of post-processing. ``--points-per-side`` below 32 times a coarser
    grid and scales it to the paper's 32 x 32 (decoding is linear in the prompts, which run in
    batches of 64): SAM v1's generator takes minutes per frame on one CPU thread. For SAM v1
    the pipeline's default generator is timed (the kit's exact rewrite, ``fast_amg``);
    ``--official-amg`` adds segment-anything's own ``SamAutomaticMaskGenerator``.

* DINOv2 (``vits14_reg``, ``vitb14_reg``) and DINOv3 (``dinov3_vits16``, ``dinov3_vitb16``):
  ``descriptor``, the stage-2 forward pass with the last block's attention read.

Figures: wall-clock seconds of one run (``--repeat`` takes the best of several; descriptors,
and every model on CUDA, are warmed up on a small image first); peak memory of the stage
above what the process held before it: the resident set on the CPU (sampled every 5 ms from
``/proc/self/statm``), ``torch.cuda.max_memory_allocated`` on a GPU. ``--threads`` sets
``torch.set_num_threads`` (default 1: "one core"). CUDA is timed too when present (``--devices``).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from .measure import PeakMemory, measure

ROOT = Path(__file__).resolve().parents[2]

#: Benchmark key -> (family, registry key).
MODELS: dict[str, tuple[str, str]] = {
    "sam_vit_b": ("sam", "vit_b"), "sam_vit_l": ("sam", "vit_l"), "sam_vit_h": ("sam", "vit_h"),
    **{t: ("sam2", t) for t in ("sam2.1_hiera_tiny", "sam2.1_hiera_small", "sam2.1_hiera_base_plus",
                                "sam2.1_hiera_large")},
    **{f"dinov2_{v}": ("dinov2", v) for v in ("vits14_reg", "vitb14_reg", "vitl14_reg")},
    **{v: ("dinov3", v) for v in ("dinov3_vits16", "dinov3_vitb16", "dinov3_vitl16")},
}

#: The models of the cost table in lesson 06 ("What a frame costs").
DEFAULT_MODELS = ("sam_vit_b", "sam_vit_h", "sam2.1_hiera_tiny", "sam2.1_hiera_large", "dinov2_vits14_reg",
                  "dinov2_vitb14_reg", "dinov3_vits16", "dinov3_vitb16")

N_OBJECTS, N_POINTS = 20, 3


def benchmark_frame():
    """(rgb, colorized depth, point prompts): the first bundled scene (640x480) and 20 objects x 3 points.

    Returns
    -------
    rgb : numpy.ndarray of uint8, shape (480, 640, 3)
        The scene's colour image (C-contiguous).
    colorized : numpy.ndarray of uint8, shape (480, 640, 3)
        Its depth colorized with viridis.
    points : list of numpy.ndarray, each shape (3, 2)
        ``N_OBJECTS`` seeded groups of ``N_POINTS`` (x, y) pixel prompts.
    """
    from zisvfm_lite.algorithms.depth_colormap import colorize_depth
    from zisvfm_lite.scenes import bundled_scenes

    scene = bundled_scenes()[0]
    rgb = np.ascontiguousarray(scene.rgb)
    colorized = colorize_depth(scene.depth, "viridis")
    height, width = rgb.shape[:2]
    rng = np.random.default_rng(0)
    centres = rng.uniform((40, 40), (width - 40, height - 40), size=(N_OBJECTS, 2))
    points = [np.clip(c + rng.normal(0, 10, (N_POINTS, 2)), 0, np.array([width, height]) - 1) for c in centres]
    return rgb, colorized, points


def build_model(family: str, key: str, device: str):
    """A randomly initialised full-size model (seeded, eval mode, on ``device``).

    Parameters
    ----------
    family : str
        ``"sam"``, ``"sam2"``, ``"dinov2"`` or ``"dinov3"`` (the first entry of a :data:`MODELS` value).
    key : str
        The registry key within the family, e.g. ``"vit_b"`` or ``"vits14_reg"``.
    device : str
        ``"cpu"`` or ``"cuda"``.

    Returns
    -------
    torch.nn.Module
        The model, with random weights (``torch.manual_seed(0)``).
    """
    import torch

    torch.manual_seed(0)
    if family == "sam":
        from segment_anything import sam_model_registry

        return sam_model_registry[key](checkpoint=None).to(device).eval()
    if family == "sam2":
        from zisvfm_lite.models.sam2 import create_sam2_model

        return create_sam2_model(key, device)
    if family == "dinov2":
        from zisvfm_lite.models.dinov2 import create_dinov2_model

        return create_dinov2_model(key).to(device).eval()
    from zisvfm_lite.models.dinov3 import create_dinov3_model

    return create_dinov3_model(key).to(device).eval()


def _generator(family: str, model, overrides: dict, impl: str = "official"):
    """The automatic mask generator with the paper's settings (and ``overrides``).

    impl: ``"official"`` (segment-anything's / sam2's own class) or, for SAM v1, ``"fast"``
    (the kit's exact rewrite, :mod:`zisvfm_lite.models.fast_amg`, the pipeline's default).
    """
    if family == "sam":
        from zisvfm_lite.models.sam import paper_amg_settings

        if impl == "fast":
            from zisvfm_lite.models.fast_amg import FastAutomaticMaskGenerator as Generator
        else:
            from segment_anything import SamAutomaticMaskGenerator as Generator
        return Generator(model, **paper_amg_settings(**overrides))
    from sam2.automatic_mask_generator import SAM2AutomaticMaskGenerator

    from zisvfm_lite.models.sam2 import SAM2_PAPER_AMG_SETTINGS, paper_amg_settings

    return SAM2AutomaticMaskGenerator(model, **paper_amg_settings(SAM2_PAPER_AMG_SETTINGS, **overrides))


def _decode_with_embedding(gen, image, device, repeat, embedded: dict):
    """(seconds, peak MiB, records) of ``gen.generate(image)`` on an embedding computed beforehand.

    ``embedded`` is the state (``vars``) of a predictor of the same model right after its
    ``set_image(image)``; it is restored into ``gen.predictor`` before each run and the
    generator's own ``set_image`` call is skipped, so the time is the point-grid decoding and
    post-processing only (``generate`` resets the predictor at its end).
    """
    predictor = gen.predictor
    best, peak, records = float("inf"), 0.0, None
    for _ in range(repeat):
        vars(predictor).update(embedded)
        predictor.set_image = lambda *args, **kwargs: None
        try:
            seconds, mib, records = measure(lambda: gen.generate(image), device)
        finally:
            del predictor.set_image
        best, peak = min(best, seconds), max(peak, mib)
    return best, peak, records


def _generator_row(gen, label, seconds, mib, records, points_per_side):
    n_points = gen.point_grids[0].shape[0]
    candidates = n_points * (3 if getattr(gen, "multimask_output", True) else 1)
    scale = (32 / points_per_side) ** 2
    note = f"{candidates} decoded -> {len(records)} kept"
    if points_per_side != 32:
        note += f"; {points_per_side}x{points_per_side} grid, x{scale:g} = {seconds * scale:.1f} s at 32x32"
    return {"stage": label, "seconds": seconds, "peak_mib": mib, "masks": note, "seconds_32": seconds * scale}


def sam_rows(family, model, colorized, points, device, repeat, points_per_side=32, survive_all=False,
             official_amg=False):
    """Rows of a SAM v1 / SAM 2.1 model: encoder, prompted decode, generator decode + post-processing.

    One embedding (of the colorized depth) serves the prompted decode and the generator: the
    decoders' cost does not depend on which 640x480 image was embedded, and stage 3's second
    encoder pass on the RGB image costs what the encoder row says (counted twice in the total).

    Parameters
    ----------
    family : str
        ``"sam"`` or ``"sam2"``.
    model : torch.nn.Module
        The model (:func:`build_model`).
    colorized : numpy.ndarray of uint8, shape (H, W, 3)
        The image embedded once.
    points : list of numpy.ndarray, each shape (K, 2)
        The prompts of the prompted decode.
    device : str
        ``"cpu"`` or ``"cuda"``.
    repeat : int
        Best of this many runs per stage.
    points_per_side : int, default 32
        The generator's grid; other than 32, its time is also scaled to 32 x 32 (``seconds_32``).
    survive_all : bool, default False
        Add a generator run with both quality thresholds at 0 (not counted in the frame total).
    official_amg : bool, default False
        SAM v1: add segment-anything's own ``SamAutomaticMaskGenerator`` (not counted).

    Returns
    -------
    list of dict
        One per stage: ``stage``, ``seconds``, ``peak_mib``, ``count`` (times per frame) and,
        where it applies, ``masks`` (a note) and ``seconds_32``.
    """
    gen = _generator(family, model, {"points_per_side": points_per_side})
    enc_s, enc_mib, _ = measure(lambda: gen.predictor.set_image(colorized), device, repeat)
    embedded = dict(vars(gen.predictor))  # one embedding for every decoder below
    if family == "sam":
        from zisvfm_lite.models.sam import SamPromptedSegmenter as Segmenter
    else:
        from zisvfm_lite.models.sam2 import Sam2PromptedSegmenter as Segmenter
    segmenter = Segmenter(model, device=device)
    vars(segmenter.predictor).update(embedded)
    segmenter.image_shape = colorized.shape[:2]
    seg_s, seg_mib, masks = measure(lambda: segmenter.segment(points=points), device, repeat)
    rows = [{"stage": "encoder (x2 per frame: depth, RGB)", "seconds": enc_s, "peak_mib": enc_mib, "count": 2},
            {"stage": "prompted", "seconds": seg_s, "peak_mib": seg_mib,
             "masks": f"{len(masks)} objects x {N_POINTS} points"}]
    runs = [("generator", {}, "official", 1)]
    if family == "sam":  # SAM v1: the pipeline's default is the kit's exact rewrite; the official one for reference
        runs = [("generator (kit's fast_amg, the default)", {}, "fast", 1)]
        if official_amg:
            runs.append(("generator (official SamAutomaticMaskGenerator)", {}, "official", 0))
    if survive_all:
        runs.append(("generator, thresholds 0", {"pred_iou_thresh": 0.0, "stability_score_thresh": 0.0},
                     "fast" if family == "sam" else "official", 0))  # an upper bound, not in the total
    for label, extra, impl, count in runs:
        generator = _generator(family, model, {"points_per_side": points_per_side, **extra}, impl)
        timed = _decode_with_embedding(generator, colorized, device, repeat, embedded)
        rows.append({**_generator_row(generator, label, *timed, points_per_side), "count": count})
    return rows


def time_descriptor(family, model, rgb, device, repeat):
    """The stage-2 row: the descriptor's forward pass with the last block's attention read.

    Parameters
    ----------
    family : str
        ``"dinov2"`` or ``"dinov3"``.
    model : torch.nn.Module
        The ViT (:func:`build_model`).
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image described.
    device : str
        ``"cpu"`` or ``"cuda"``.
    repeat : int
        Best of this many runs.

    Returns
    -------
    list of dict
        One row: ``stage``, ``seconds``, ``peak_mib``, ``masks`` (the patch grid).
    """
    if family == "dinov2":
        from zisvfm_lite.models.dinov2 import DinoV2Descriptor as Descriptor
    else:
        from zisvfm_lite.models.dinov3 import DinoV3Descriptor as Descriptor
    descriptor = Descriptor(model, device=device)
    seconds, mib, feats = measure(lambda: descriptor.describe(rgb), device, repeat)
    grid = "x".join(map(str, feats.grid_shape))
    return [{"stage": "descriptor", "seconds": seconds, "peak_mib": mib, "masks": f"{grid} patches"}]


def _warm_up(family, model, device):
    """One pass on a small image, so one-time costs (kernel selection, lazy init) are not timed.

    Descriptors always; SAM models on CUDA only, as on the CPU a warm-up would cost a whole
    1024 x 1024 encoder pass while the first-call overhead there is milliseconds.
    """
    small = np.zeros((64, 64, 3), np.uint8)
    if family in ("dinov2", "dinov3"):
        time_descriptor(family, model, small, device, 1)
    elif device == "cuda":
        gen = _generator(family, model, {"points_per_side": 2})
        measure(lambda: gen.generate(small), device)


def run_one(key: str, device: str, threads: int, repeat: int = 1, survive_all: bool = False,
            points_per_side: int = 32, official_amg: bool = False) -> dict:
    """Every row of one model on one device (in this process).

    Parameters
    ----------
    key : str
        A key of :data:`MODELS`.
    device : str
        ``"cpu"`` or ``"cuda"``.
    threads : int
        ``torch.set_num_threads`` value.
    repeat : int, default 1
        Best of this many runs per stage.
    survive_all : bool, default False
        See :func:`sam_rows`.
    points_per_side : int, default 32
        See :func:`sam_rows`.
    official_amg : bool, default False
        See :func:`sam_rows`.

    Returns
    -------
    dict
        ``model``, ``device``, ``threads``, ``params_m`` (millions of parameters),
        ``weights_mib`` (memory of building the model) and ``rows`` (one dict per stage).
    """
    import torch

    torch.set_num_threads(threads)
    family, registry_key = MODELS[key]
    rgb, colorized, points = benchmark_frame()
    with PeakMemory(device) as memory:
        model = build_model(family, registry_key, device)
    params = sum(p.numel() for p in model.parameters())
    _warm_up(family, model, device)
    if family in ("sam", "sam2"):
        rows = sam_rows(family, model, colorized, points, device, repeat, points_per_side, survive_all, official_amg)
    else:
        rows = time_descriptor(family, model, rgb, device, repeat)
    return {"model": key, "device": device, "threads": threads, "params_m": params / 1e6,
            "weights_mib": memory.mib, "rows": rows}


def _child(key, device, threads, repeat, survive_all, points_per_side, official_amg) -> dict:
    """``run_one`` in a fresh interpreter, so the model's peak memory is its own."""
    command = [sys.executable, "-m", "tests.benchmarks.full_size", "--child", key, "--devices", device,
               "--threads", str(threads), "--repeat", str(repeat), "--points-per-side", str(points_per_side)]
    command += (["--survive-all"] if survive_all else []) + (["--official-amg"] if official_amg else [])
    env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads))
    done = subprocess.run(command, capture_output=True, text=True, env=env, cwd=ROOT)  # ROOT: `tests` importable
    for line in done.stdout.splitlines():
        if line.startswith("RESULT "):
            return json.loads(line[len("RESULT "):])
    raise RuntimeError(f"benchmark of {key} on {device} failed:\n{done.stderr[-2000:]}")


def format_rows(result: dict) -> list[str]:
    """Markdown table rows of one model's result.

    Parameters
    ----------
    result : dict
        What :func:`run_one` returns.

    Returns
    -------
    list of str
        One row per stage and a last ``per frame`` row (:func:`frame_seconds`), in the columns
        of :data:`TABLE_HEADER`.
    """
    lines = []
    for row in result["rows"]:
        lines.append(f"| {result['model']} | {result['device']} | {result['threads']} | {row['stage']} | "
                     f"{row['seconds']:.2f} | {row['peak_mib']:.0f} | {row.get('masks', '')} |")
    total = frame_seconds(result)
    lines.append(f"| {result['model']} | {result['device']} | {result['threads']} | **per frame** "
                 f"({result['params_m']:.1f}M params, {result['weights_mib']:.0f} MiB built) | "
                 f"**{total:.2f}** | | at 32x32 |")
    return lines


def frame_seconds(result: dict) -> float:
    """One frame's seconds of a model (generator at 32 x 32, encoder twice, references left out).

    Parameters
    ----------
    result : dict
        What :func:`run_one` returns.

    Returns
    -------
    float
        The sum over rows of ``seconds_32`` (else ``seconds``) times ``count``.
    """
    return sum(r.get("seconds_32", r["seconds"]) * r.get("count", 1) for r in result["rows"])


def pair_lines(results: list[dict]) -> list[str]:
    """Per-frame seconds of every SAM x descriptor pair timed on the same device (stages 1-3, models only).

    Parameters
    ----------
    results : list of dict
        Results of :func:`run_one`.

    Returns
    -------
    list of str
        One line per pair, per device, fastest first.
    """
    lines = []
    for device in dict.fromkeys(r["device"] for r in results):
        here = [r for r in results if r["device"] == device]
        sams = [r for r in here if MODELS[r["model"]][0] in ("sam", "sam2")]
        descs = [r for r in here if MODELS[r["model"]][0] in ("dinov2", "dinov3")]
        pairs = sorted(((frame_seconds(a) + frame_seconds(b), a["model"], b["model"]) for a in sams for b in descs))
        lines += [f"  {device}: {a} + {b}: {total:.1f} s per frame" for total, a, b in pairs]
    return lines


TABLE_HEADER = ["| model | device | threads | stage | seconds | peak MiB | masks / grid |",
                "| --- | --- | --- | --- | --- | --- | --- |"]


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="./kit bench models --full-size",
                                description="Per-stage cost of one 640x480 frame with the real architectures "
                                            "(random weights, no download).")
    p.add_argument("--models", nargs="+", default=list(DEFAULT_MODELS), choices=list(MODELS), metavar="MODEL",
                   help=f"models to time (default: {' '.join(DEFAULT_MODELS)}; known: {' '.join(MODELS)})")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--devices", nargs="+", default=None, choices=["cpu", "cuda"],
                   help="devices (default: cpu, and cuda when present)")
    p.add_argument("--repeat", type=int, default=1, help="best of this many runs per stage (default 1)")
    p.add_argument("--points-per-side", type=int, default=32,
                   help="generator grid (default 32, the paper's); a smaller grid is timed and scaled to 32x32 "
                        "(decoding is linear in the prompts, in batches of 64)")
    p.add_argument("--survive-all", action="store_true",
                   help="also time the generator with both quality thresholds at 0 (every mask reaches NMS)")
    p.add_argument("--official-amg", action="store_true",
                   help="SAM v1: also time segment-anything's own SamAutomaticMaskGenerator (the kit's default is "
                        "its exact rewrite, fast_amg)")
    p.add_argument("--json", default=None, help="also write every result to this JSON file")
    p.add_argument("--list", action="store_true", help="print the plan and exit (builds nothing)")
    p.add_argument("--child", default=None, help=argparse.SUPPRESS)
    return p


def main(argv=None, print_fn=print) -> int:
    """The command line; prints a Markdown table row by row as each model finishes.

    Each model runs in a child process (``--child``), so its peak memory is its own.

    Parameters
    ----------
    argv : list of str, optional
        Command-line options (default: ``sys.argv[1:]``).
    print_fn : callable, default print
        Where the lines go.

    Returns
    -------
    int
        0 (``SystemExit`` for an option below 1; ``RuntimeError`` when a child fails).
    """
    args = _parser().parse_args(argv)
    if args.threads < 1 or args.repeat < 1 or args.points_per_side < 1:
        raise SystemExit("--threads, --repeat and --points-per-side: expected integers >= 1")
    if args.child:
        print("RESULT " + json.dumps(run_one(args.child, args.devices[0], args.threads, args.repeat,
                                             args.survive_all, args.points_per_side, args.official_amg)),
              flush=True)
        return 0
    devices = args.devices
    if devices is None:
        import torch

        devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    plan = [(m, d) for d in devices for m in args.models]
    print_fn(f"full-size models, random weights, 640x480 frame; {len(plan)} runs: "
             + ", ".join(f"{m}@{d}" for m, d in plan))
    if args.list:
        return 0
    print_fn("\n".join(TABLE_HEADER))
    results = []
    for key, device in plan:
        result = _child(key, device, args.threads, args.repeat, args.survive_all, args.points_per_side,
                        args.official_amg)
        results.append(result)
        print_fn("\n".join(format_rows(result)))
        sys.stdout.flush()
        if args.json:
            with open(args.json, "w") as handle:
                json.dump(results, handle, indent=1)
    print_fn("model pairs, fastest first (stage 1 + 2 + 3 models; Algorithm 1 and scoring not included):")
    print_fn("\n".join(pair_lines(results)))
    return 0


def run(print_fn=print, **options) -> int:
    """Entry point of ``./kit bench models --full-size`` (all default models).

    Parameters
    ----------
    print_fn : callable, default print
        Where the lines go.
    **options
        Ignored (the suite interface's other keyword arguments).

    Returns
    -------
    int
        What :func:`main` returns.
    """
    return main([], print_fn=print_fn)


if __name__ == "__main__":
    raise SystemExit(main())
