"""Speed of the UOIS evaluation protocol: ``evaluate_frame`` vs. the pair-by-pair reference.

Run ``./kit bench evaluation``. On a seeded 480x640 frame with 20
ground-truth objects and a perturbed prediction it prints the median time of
:func:`zisvfm_lite.evaluation.evaluate_frame` over several runs and that of the reference
transcription of the standard UOIS-Net code (:mod:`tests.support.uois_reference`),
their ratio, and the largest difference between the two results; one thread.
"""
from __future__ import annotations

import time

import cv2
import numpy as np

from zisvfm_lite.evaluation import METRIC_KEYS, evaluate_frame
from tests.support import uois_reference

IMAGE_SHAPE = (480, 640)
N_OBJECTS = 20


def benchmark_frame(seed: int = 0, n_objects: int = N_OBJECTS, image_shape=IMAGE_SHAPE):
    """A seeded ``(prediction, ground_truth)`` pair with ``n_objects`` ground-truth objects.

    Ground truth: ellipses jittered around a grid, later ones occluding (and touching)
    earlier ones, so every object keeps its centre. Prediction: each object grown or shrunk
    by 1-4 px and shifted by up to 4 px under a new random id, one in ten missed, plus one
    spurious blob.

    Parameters
    ----------
    seed : int, default 0
        Seed of the generator.
    n_objects : int, default N_OBJECTS
        Number of ground-truth objects (20).
    image_shape : tuple of int, default IMAGE_SHAPE
        ``(H, W)``, (480, 640).

    Returns
    -------
    prediction : numpy.ndarray of int64, shape (H, W)
        The predicted label map.
    ground_truth : numpy.ndarray of int64, shape (H, W)
        The ground-truth label map, ids 1..``n_objects``.
    """
    rng = np.random.default_rng(seed)
    h, w = image_shape
    rows = int(np.floor(np.sqrt(n_objects * h / w))) or 1
    cols = int(np.ceil(n_objects / rows))
    gt = np.zeros(image_shape, np.int32)
    cells = [(r, c) for r in range(rows) for c in range(cols)][:n_objects]
    for label, (r, c) in enumerate(cells, start=1):
        cy = (r + 0.5) * h / rows + rng.normal(0, 0.1 * h / rows)
        cx = (c + 0.5) * w / cols + rng.normal(0, 0.1 * w / cols)
        axes = (int(rng.uniform(0.3, 0.6) * w / cols), int(rng.uniform(0.3, 0.6) * h / rows))
        cv2.ellipse(gt, (int(cx), int(cy)), axes, float(rng.uniform(0, 180)), 0, 360, label, -1)
    for label, (r, c) in enumerate(cells, start=1):  # keep every object present
        cy, cx = int((r + 0.5) * h / rows), int((c + 0.5) * w / cols)
        gt[cy - 2:cy + 3, cx - 2:cx + 3] = label
    pred = np.zeros(image_shape, np.int32)
    for label in range(1, n_objects + 1):
        if rng.random() < 0.1:
            continue
        mask = (gt == label).astype(np.uint8)
        size = int(rng.integers(2, 5))
        kernel = np.ones((size, size), np.uint8)
        mask = cv2.dilate(mask, kernel) if rng.random() < 0.5 else cv2.erode(mask, kernel)
        mask = np.roll(mask, tuple(int(s) for s in rng.integers(-4, 5, 2)), axis=(0, 1))
        pred[mask > 0] = int(rng.integers(1, 1000))
    pred[10:30, 10:40] = 1000
    return pred.astype(np.int64), gt.astype(np.int64)



def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def run(print_fn=print, seed: int = 0, repeats: int = 21, reference_repeats: int = 3) -> dict:
    """Print (and return) the median times of ``evaluate_frame`` and of the reference.

    Parameters
    ----------
    print_fn : callable, default print
        Where the lines go.
    seed : int, default 0
        Seed of :func:`benchmark_frame`.
    repeats : int, default 21
        Timed runs of ``evaluate_frame``.
    reference_repeats : int, default 3
        Timed runs of the reference.

    Returns
    -------
    dict
        ``fast_s``, ``n_gt``, ``n_pred``, ``reference_s``, ``ratio`` and ``max_abs_diff`` (the
        largest difference between the two results' metrics).
    """
    pred, gt = benchmark_frame(seed)
    evaluate_frame(pred, gt)  # warm-up (imports, caches)
    fast_s = _median_time(lambda: evaluate_frame(pred, gt), repeats)
    result = evaluate_frame(pred, gt)
    row = {"fast_s": fast_s, "n_gt": result["n_gt"], "n_pred": result["n_pred"]}
    print_fn(f"UOIS evaluation on a {IMAGE_SHAPE[0]}x{IMAGE_SHAPE[1]} frame, "
             f"{result['n_gt']} ground-truth / {result['n_pred']} predicted objects, one thread")
    print_fn(f"evaluate_frame: median {fast_s * 1e3:8.2f} ms over {repeats} runs")
    ref_s = _median_time(lambda: uois_reference.reference_metrics(pred, gt), reference_repeats)
    expected = uois_reference.reference_metrics(pred, gt)
    diff = max(abs(result[k] - expected[k]) for k in METRIC_KEYS)
    row.update(reference_s=ref_s, ratio=ref_s / fast_s, max_abs_diff=diff)
    print_fn(f"reference (pair by pair): median {ref_s * 1e3:8.2f} ms over {reference_repeats} "
             f"runs; ratio {ref_s / fast_s:,.1f}x; largest metric difference {diff:.2e}")
    print_fn("figures: " + ", ".join(f"{k}={result[k]:.4f}" for k in METRIC_KEYS))
    return row

