"""Speed of Algorithm 1 ("Make Masks Independent"): literal oracle vs. the atom-based version.

Run ``./kit bench algorithm1``. For N = 20, 40, 80 SAM-like proposals on a 480x640 image it
prints the time of the literal transcription (:mod:`tests.support.algorithm1_oracle`), of
:func:`zisvfm_lite.algorithms.independent_masks.make_masks_independent`, and their ratio, on one
thread. The oracle is skipped when its estimated time (combinations it
would evaluate x measured time per combination) exceeds ``ORACLE_BUDGET_S``; the
estimate is printed instead.
"""
from __future__ import annotations

import itertools
import time

import numpy as np
from scipy import ndimage

from zisvfm_lite.algorithms.independent_masks import find_union_masks, make_masks_independent
from zisvfm_lite.constants import ALGORITHM1_K_MAX, ALGORITHM1_THETA
from tests.support import algorithm1_oracle

ORACLE_BUDGET_S = 60.0
SIZES = (20, 40, 80)
IMAGE_SHAPE = (480, 640)


# --------------------------------------------------------------------------- scene generator

def _disk(radius: int) -> np.ndarray:
    r = np.arange(-radius, radius + 1)
    return (r[:, None] ** 2 + r[None, :] ** 2) <= radius ** 2


def _jitter(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Move the border by 1-2 px, like two SAM outputs for the same thing."""
    radius = int(rng.integers(1, 3))
    if rng.random() < 0.5:
        return ndimage.binary_dilation(mask, structure=_disk(radius))
    eroded = ndimage.binary_erosion(mask, structure=_disk(radius))
    return eroded if eroded.any() else mask


def _clustered_objects(rng, image_shape, horizon: int, n_objects: int) -> np.ndarray:
    """Objects (ellipses, rectangles, blobs) drawn into a label map below the horizon, in clusters
    so that neighbours touch; later ones occlude earlier ones."""
    h, w = image_shape
    yy, xx = np.mgrid[:h, :w]
    labels = np.zeros(image_shape, dtype=np.int32)
    n_clusters = max(1, n_objects // 4)
    centres = np.column_stack([rng.uniform(horizon + 0.1 * h, 0.92 * h, n_clusters),
                               rng.uniform(0.08 * w, 0.92 * w, n_clusters)])
    scale = np.sqrt(h * w / (30.0 * max(n_objects, 1)))
    for label in range(1, n_objects + 1):
        cy, cx = centres[rng.integers(n_clusters)] + rng.normal(0, 1.6 * scale, 2)
        ry, rx = rng.uniform(0.5, 1.2, 2) * scale
        kind = rng.integers(3)
        if kind == 0:
            shape = ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= 1
        elif kind == 1:
            shape = (np.abs(yy - cy) <= ry) & (np.abs(xx - cx) <= rx)
        else:
            angle = np.arctan2(yy - cy, xx - cx)
            radius = 1 + 0.25 * np.sin(3 * angle + rng.uniform(0, 6.3)) + 0.1 * np.cos(5 * angle)
            shape = ((yy - cy) / ry) ** 2 + ((xx - cx) / rx) ** 2 <= radius ** 2
        labels[shape] = label
    return labels


def sam_like_proposals(n: int, image_shape: tuple[int, int] = IMAGE_SHAPE, seed: int = 0) -> np.ndarray:
    """``n`` SAM-like proposals ``(n, H, W)`` bool, seeded.

    A tabletop scene: a wall and a table plane (with holes where objects stand, and
    one "table with everything on it" mask), objects (ellipses, rectangles, blobs; later
    ones occlude earlier ones, so many touch), parts of objects (an object cut by a
    line), unions of 2-3 touching objects (borders jittered by 1-2 px), near-duplicates
    of objects and a few small noise blobs. Shuffled, as SAM's order carries no meaning.

    Parameters
    ----------
    n : int
        Number of proposals.
    image_shape : tuple of int, default IMAGE_SHAPE
        ``(H, W)``, (480, 640).
    seed : int, default 0
        Seed of the generator (the same seed gives the same masks).

    Returns
    -------
    numpy.ndarray of bool, shape (n, H, W)
        The proposals, in random order.
    """
    rng = np.random.default_rng(seed)
    h, w = image_shape
    yy, xx = np.mgrid[:h, :w]
    horizon = int(h * rng.uniform(0.3, 0.45))
    n_objects = max(3, int(round(n * 0.4)))
    labels = _clustered_objects(rng, image_shape, horizon, n_objects)
    objects = [labels == lab for lab in range(1, n_objects + 1)]
    min_area = max(4, int(h * w * 1e-4))            # 30 px at 480x640
    objects = [m for m in objects if m.sum() >= min_area]
    table = (yy >= horizon) & ~(labels > 0)
    proposals = [yy < horizon, table, yy >= horizon]
    proposals += objects
    # Touching pairs: dilated masks overlap.
    grown = [ndimage.binary_dilation(m, structure=_disk(1)) for m in objects]
    neighbours = {a: [b for b in range(len(objects)) if b != a and (grown[a] & objects[b]).any()]
                  for a in range(len(objects))}
    while len(proposals) < n:
        r = rng.random() if objects else 1.0   # no object big enough: only noise blobs
        a = int(rng.integers(len(objects))) if objects else -1
        if r < 0.35 and neighbours[a]:          # union of 2-3 touching objects
            group = [a, int(rng.choice(neighbours[a]))]
            extra = [b for b in neighbours[group[1]] if b not in group]
            if extra and rng.random() < 0.5:
                group.append(int(rng.choice(extra)))
            union = np.logical_or.reduce([objects[b] for b in group])
            proposals.append(_jitter(union, rng) if rng.random() < 0.7 else union)
        elif r < 0.65:                          # part of an object: cut by a line
            ys, xs = np.nonzero(objects[a])
            angle = rng.uniform(0, np.pi)
            offset = rng.uniform(-0.3, 0.3) * np.sqrt(len(ys))
            side = (np.cos(angle) * (yy - ys.mean()) + np.sin(angle) * (xx - xs.mean())) > offset
            part = objects[a] & side
            if part.sum() >= min_area // 2:
                proposals.append(part)
        elif r < 0.9:                           # near-duplicate of an object
            proposals.append(_jitter(objects[a], rng))
        else:                                   # small noise blob
            cy, cx = rng.uniform(0, h), rng.uniform(0, w)
            proposals.append(((yy - cy) ** 2 + (xx - cx) ** 2) <= rng.uniform(3, 12) ** 2)
    proposals = proposals[:n]
    order = rng.permutation(len(proposals))
    return np.array([proposals[k] for k in order], dtype=bool)


# --------------------------------------------------------------------------- timing


def _seconds_per_combination(masks: np.ndarray, oracle, samples: int = 200) -> float:
    """Time the oracle's inner step (union of a 3-combination + IoU) on these masks."""
    combos = itertools.islice(itertools.combinations(range(1, masks.shape[0]), 3), samples)
    start = time.perf_counter()
    count = 0
    for combo in combos:
        union = np.logical_or.reduce(masks[list(combo)], axis=0)
        oracle.iou_literal(masks[0], union)
        count += 1
    return (time.perf_counter() - start) / max(count, 1)


def _best_of(fn, repeats: int) -> float:
    best = np.inf
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def _oracle_part(masks, report, fast_s: float, oracle_budget_s: float, row: dict) -> str:
    """Time the literal oracle on ``masks`` when its estimate fits the budget; the line's tail."""
    estimate = report.oracle_combination_count * _seconds_per_combination(masks, algorithm1_oracle)
    row["oracle_estimate_s"] = estimate
    if estimate > oracle_budget_s:
        return (f"; oracle skipped (estimated {estimate:.0f} s > {oracle_budget_s:.0f} s), "
                f"estimated ratio {estimate / fast_s:,.0f}x")
    start = time.perf_counter()
    expected = algorithm1_oracle.make_masks_independent_oracle(masks)
    oracle_s = time.perf_counter() - start
    got = make_masks_independent(masks)
    same = expected.shape == got.shape and bool((expected == got).all())
    row.update(oracle_s=oracle_s, ratio=oracle_s / fast_s, identical=same)
    return (f"; oracle {oracle_s:8.2f} s (estimated {estimate:.1f} s); "
            f"ratio {oracle_s / fast_s:,.0f}x; outputs identical: {same}")


def run(print_fn=print, sizes=SIZES, oracle_budget_s: float = ORACLE_BUDGET_S, seed: int = 0) -> list[dict]:
    """Print (and return) oracle time, fast time and ratio for each N in ``sizes``.

    Parameters
    ----------
    print_fn : callable, default print
        Where the lines go.
    sizes : sequence of int, default SIZES
        The numbers N of SAM-like proposals.
    oracle_budget_s : float, default ORACLE_BUDGET_S
        The oracle is skipped (its time estimated) when its estimate exceeds this.
    seed : int, default 0
        The proposals' seed (plus N).

    Returns
    -------
    list of dict
        One row per N: ``fast_s``, ``n_union``, ``oracle_combinations``, the oracle's estimate
        and, when it ran, ``oracle_s``, ``ratio`` and ``identical``.
    """
    results = []
    print_fn(f"Algorithm 1 on {IMAGE_SHAPE[0]}x{IMAGE_SHAPE[1]}, theta={ALGORITHM1_THETA}, "
             f"k_max={ALGORITHM1_K_MAX}, one thread; fast = best of 5 runs, "
             "oracle (tests/support/algorithm1_oracle.py) = one run")
    for n in sizes:
        masks = sam_like_proposals(n, IMAGE_SHAPE, seed=seed + n)
        report = find_union_masks(masks)
        fast_s = _best_of(lambda: make_masks_independent(masks), repeats=5)
        row = {"n": n, "fast_s": fast_s, "n_union": len(report.union_indices),
               "oracle_combinations": report.oracle_combination_count}
        line = (f"N={n:3d}: union masks {len(report.union_indices):2d}, oracle evaluates "
                f"{report.oracle_combination_count:,} combinations; fast {fast_s * 1e3:8.2f} ms")
        print_fn(line + _oracle_part(masks, report, fast_s, oracle_budget_s, row))
        results.append(row)
    return results

