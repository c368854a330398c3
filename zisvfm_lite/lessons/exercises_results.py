"""Checkers of the coding exercises of lessons 04-07: evaluation, ablations, reproduction, robot.

Every checker calls the learner's answer on the lesson's own data and on seeded random inputs
(the same ones on every run), compares it with what the protocol or the pinhole model gives,
and, on a mismatch, names the mistake when the answer behaves exactly like one of the common
ones (precision and recall swapped, ``linear_sum_assignment`` left minimising, millimetres
kept, u and v swapped, ...); otherwise it says on which input and what it expected.

=====  =====================================================================================
04.3   ``f_at_075(F)``: F@.75 from the pairwise F matrix (Hungarian match, F > 0.75 strictly)
04.4   ``greedy_match(F)``: the greedy one-to-one matching the Hungarian method improves on
05.2   ``keep_flags(scores, tau)``: the masks stage 2 keeps (score <= tau; NaN removed)
05.3   ``best_tau(sweep, key)``: the tau with the best figure of a sweep (ties: smallest tau)
06.2   ``difference(ours, paper)``: ours minus the paper's, in percentage points
06.3   ``dataset_means(records)``: the data-set figures, means over frames
07.2   ``project(points, fx, fy, cx, cy)``: camera-frame points (m) to pixels (u, v)
07.3   ``point_map(depth_mm, K)``: every pixel back-projected, (H, W, 3) in metres
=====  =====================================================================================
"""
from __future__ import annotations

from functools import lru_cache, partial

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..camera import Intrinsics, backproject
from ..constants import PAPER_TAU
from ..evaluation import (METRIC_KEYS, compact_labels, evaluate_frame, f_measure, pairwise_f_measure,
                                  pairwise_overlap)
from ..reproduce.published import published_row
from ..reproduce.sweep import best_tau
from ..viz.evaluation import toy_example
from .checking import N_RANDOM, Hint, close, diagnose, exercise, lesson_scene

# ----------------------------------------------------------------------------------------------
# 04: evaluation
# ----------------------------------------------------------------------------------------------

def _pairwise_f(gt: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """The package's pairwise overlap F (n_gt, n_pred) of two label maps."""
    g, n_gt = compact_labels(np.asarray(gt, np.int32))
    p, n_pred = compact_labels(np.asarray(pred, np.int32))
    return pairwise_f_measure(*pairwise_overlap(p, n_pred, g, n_gt))


def random_frame(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random labelled frame and a prediction of it with the usual errors.

    The ground truth is 2-6 rectangles; the prediction finds most of them shifted by up to
    3 pixels, misses some, splits some in two and adds 0-2 false positives.

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of randomness.

    Returns
    -------
    gt, pred : numpy.ndarray of int32, shape (36, 48)
        Label maps, 0 = not an object; every label present in both has at least one pixel.
    """
    (height, width), next_label = (36, 48), 1
    gt, pred = np.zeros((height, width), np.int32), np.zeros((height, width), np.int32)
    for label in range(1, int(rng.integers(2, 7)) + 1):
        h, w = (int(v) for v in rng.integers(4, 14, 2))
        y, x = int(rng.integers(0, height - h)), int(rng.integers(0, width - w))
        gt[y:y + h, x:x + w] = label
        if rng.random() < 0.8:
            dy, dx = (int(v) for v in rng.integers(-3, 4, 2))
            y0, x0 = max(y + dy, 0), max(x + dx, 0)
            pred[y0:y + dy + h, x0:x + dx + w] = next_label
            if rng.random() < 0.25:       # split: the right half is another prediction
                pred[y0:y + dy + h, x0 + w // 2:x + dx + w] = next_label + 1
            next_label += 2
    for _ in range(int(rng.integers(0, 3))):
        y, x = int(rng.integers(0, height - 5)), int(rng.integers(0, width - 5))
        pred[y:y + 5, x:x + 5] = next_label
        next_label += 1
    return gt, pred


@lru_cache(maxsize=None)
def _lesson_04_matrices() -> tuple:
    """The pairwise F matrices of lesson 04: the toy frame, exercise 1's, and one F = 0.75 pair."""
    gt, pred = toy_example()
    more = pred.copy()
    more[4:6, 5:10] = 5
    edge_gt, edge_pred = np.zeros((3, 12), np.int32), np.zeros((3, 12), np.int32)
    edge_gt[0, 0:8], edge_gt[2, 0:4] = 1, 2
    edge_pred[0, 2:10], edge_pred[2, 0:4] = 1, 2      # P = R = 6/8: F = 0.75 exactly
    return (("the lesson's toy frame", _pairwise_f(gt, pred)), ("the lesson's toy frame", _pairwise_f(gt, more)),
            ("a frame with F = 0.75 exactly", _pairwise_f(edge_gt, edge_pred)))


def _f_at_075(f, maximize=True, strict=True, denominator="gt", scale=1.0):
    f = np.asarray(f, dtype=np.float64)
    rows, cols = linear_sum_assignment(f, maximize=maximize)
    found = f[rows, cols] > 0.75 if strict else f[rows, cols] >= 0.75
    n = {"gt": f.shape[0], "pred": f.shape[1]}[denominator]
    return scale * np.count_nonzero(found) / n


@exercise("04.3")
def _check_f_at_075(answer, rng):
    """04.3: F@.75 of a pairwise F matrix (n_gt, n_pred)."""
    cases = [(what, (f,)) for what, f in _lesson_04_matrices()]
    while len(cases) < 3 + N_RANDOM:
        f = _pairwise_f(*random_frame(rng))
        if f.size:
            cases.append((f"random frame {len(cases) - 2} ({f.shape[0]} objects, {f.shape[1]} predictions)", (f,)))
    mistakes = [
        ("linear_sum_assignment minimises by default: pass maximize=True, so that the matching maximises "
         "the total F", partial(_f_at_075, maximize=False)),
        ("a match with F = 0.75 exactly counted: F@.75 counts objects whose F is above 0.75 (F > 0.75)",
         partial(_f_at_075, strict=False)),
        # With more objects than predictions, the pairs are as many as the predictions: one hint for both.
        ("divided by the predictions (or the matched pairs): F@.75 is a share of all ground-truth objects, "
         "the rows of F; an object left without a prediction counts as not found",
         partial(_f_at_075, denominator="pred")),
        ("a percentage: return the share as a fraction in [0, 1]", partial(_f_at_075, scale=100.0)),
    ]
    return diagnose(answer, cases, _f_at_075, mistakes)


def _greedy(f, largest=True, drop_row=True, drop_col=True, swap=False):
    g = np.array(f, dtype=np.float64) * (1.0 if largest else -1.0)   # the smallest F first: the largest -F
    pairs = []
    for _ in range(min(g.shape)):
        j, i = np.unravel_index(np.argmax(g), g.shape)
        if not np.isfinite(g[j, i]):
            break
        pairs.append((j, i))
        g[j, i] = -np.inf
        g[j, :] = -np.inf if drop_row else g[j, :]
        g[:, i] = -np.inf if drop_col else g[:, i]
    rows, cols = np.array(pairs, int).reshape(-1, 2).T
    return (cols, rows) if swap else (rows, cols)


def _pair_set(result, f):
    """The pairs of a (rows, cols) result with F > 0, as a sorted list ("malformed" when it is not one)."""
    if result is None:
        return None
    try:
        rows, cols = (np.asarray(v).astype(int).ravel() for v in result)
        return sorted((int(j), int(i)) for j, i in zip(rows, cols, strict=True) if f[j, i] > 0)
    except (TypeError, ValueError, IndexError):
        return "malformed"


@exercise("04.4")
def _check_greedy_match(answer, rng):
    """04.4: greedy one-to-one matching of a pairwise F matrix, returned as (rows, cols)."""
    cases = [(what, (f,)) for what, f in _lesson_04_matrices()[:1]]
    for k in range(N_RANDOM):
        shape = tuple(int(v) for v in rng.integers(2, 7, 2))
        f = np.where(rng.random(shape) < 0.3, 0.0, rng.random(shape))
        cases.append((f"random F matrix {k + 1} of shape {shape}", (f,)))

    def pairs(function):
        return lambda f: _pair_set(function(f), f)

    mistakes = [
        ("rows and columns swapped: return (ground-truth indices, prediction indices), the rows and "
         "columns of F, as linear_sum_assignment does", pairs(partial(_greedy, swap=True))),
        ("a prediction was matched twice: after taking a pair, remove its column as well as its row "
         "(the matching is one-to-one in both directions)", pairs(partial(_greedy, drop_col=False))),
        ("a ground-truth object was matched twice: after taking a pair, remove its row as well as its "
         "column (the matching is one-to-one in both directions)", pairs(partial(_greedy, drop_row=False))),
        ("you took the smallest F first: greedy takes the largest remaining F each time",
         pairs(partial(_greedy, largest=False))),
    ]
    # A malformed result equals only a mistake's malformed result, never the right one.
    return diagnose(pairs(answer), cases, pairs(_greedy), mistakes, lambda got, want: got == want,
                    shown=lambda r: "no (rows, cols) pair of index arrays" if r == "malformed" else
                    f"the pairs with F > 0 {r}")


# ----------------------------------------------------------------------------------------------
# 05: ablations
# ----------------------------------------------------------------------------------------------

@exercise("05.2")
def _check_keep_flags(answer, rng):
    """05.2: the keep flags of stage 2's threshold: score <= tau, NaN removed."""
    lesson = np.array([0.05, 0.2, 0.45, 0.5, 0.9])
    cases = [("the lesson's five scores", (lesson, tau)) for tau in (0.1, PAPER_TAU, 0.8)]
    cases.append(("scores equal to tau", (np.array([0.3, PAPER_TAU, 0.6, PAPER_TAU]), PAPER_TAU)))
    cases.append(("a mask without a patch (NaN score)", (np.array([0.2, np.nan, 0.9]), PAPER_TAU)))
    for k in range(N_RANDOM):
        scores = np.round(rng.random(int(rng.integers(3, 12))), 2)
        scores[rng.random(scores.size) < 0.15] = np.nan
        tau = float(np.round(rng.random(), 2))
        scores[rng.integers(scores.size)] = tau
        cases.append((f"random scores {k + 1}", (scores, tau)))

    mistakes = [
        ("you kept the background: a mask is background when its score exceeds tau, so keep "
         "score <= tau", lambda s, tau: s > tau),
        ("a mask whose score equals tau was removed: it is background only when its score exceeds "
         "tau, so keep score <= tau", lambda s, tau: np.nan_to_num(s, nan=np.inf) < tau),
        ("a mask with a NaN score (no patch of its own) was kept: remove it, as "
         "remove_background_masks does", lambda s, tau: ~(s > tau)),
    ]
    return diagnose(answer, cases, lambda s, tau: np.nan_to_num(s, nan=np.inf) <= tau, mistakes,
                    lambda got, want: np.asarray(got).dtype == bool and np.array_equal(got, want))


def _best_tau(sweep, key="overlap_f", value=False, largest=False, listed=False, metric=None):
    taus = list(sweep) if listed else sorted(sweep)
    figure = [sweep[t][metric or key] for t in taus]
    winners = [t for t, v in zip(taus, figure) if v == max(figure)]
    return max(figure) if value else winners[-1 if largest else 0]


@exercise("05.3")
def _check_best_tau(answer, rng):
    """05.3: the best tau of a sweep ``{tau: {metric: value}}``, ties to the smallest tau."""
    lesson = {0.1: {"overlap_f": 0.5}, 0.3: {"overlap_f": 0.8}, 0.5: {"overlap_f": 0.8}, 0.7: {"overlap_f": 0.6}}
    cases = [("the lesson's sweep", (lesson, "overlap_f"))]
    keys = ("overlap_f", "boundary_f", "overlap_precision")
    for k in range(N_RANDOM):
        taus = [float(t) for t in rng.choice(np.round(np.arange(0.05, 1.0, 0.05), 2), 6, replace=False)]
        rows = {t: {m: float(np.round(rng.random(), 2)) for m in keys} for t in taus}
        key = keys[k % 2]
        best = max(r[key] for r in rows.values()) + 0.01
        for t in rng.choice(taus, 3, replace=False):     # a three-way tie for the best
            rows[float(t)][key] = best
        rows[taus[int(rng.integers(6))]]["overlap_precision"] = 1.0   # another metric peaks elsewhere
        cases.append((f"random sweep {k + 1} (key {key!r}, taus in random order)", (rows, key)))
    mistakes = [
        ("you returned the best figure: return the tau at which it is reached", partial(_best_tau, value=True)),
        ("on a tie the largest tau won: ties go to the smallest tau", partial(_best_tau, largest=True)),
        ("the sweep's taus are not listed in increasing order: on a tie the smallest tau wins, not "
         "the first one listed (sort the taus)", partial(_best_tau, listed=True)),
        ("another metric was maximised: compare sweep[tau][key], the metric the caller names",
         partial(_best_tau, metric="overlap_f")),
    ]
    return diagnose(answer, cases, best_tau, mistakes)   # the kit's one rule (lessons 05 and 06)


# ----------------------------------------------------------------------------------------------
# 06: reproducing the paper
# ----------------------------------------------------------------------------------------------

def _difference(ours, paper, sign=1.0, ours_scale=100.0, paper_scale=1.0):
    shared = [k for k in ours if k in paper]
    return {k: sign * (ours_scale * float(ours[k]) - paper_scale * float(paper[k])) for k in shared}


@exercise("06.2")
def _check_difference(answer, rng):
    """06.2: ours (fractions) minus the paper's (percent), in percentage points, shared metrics only."""
    def paper_row(table, row):
        return {k: v for k, v in published_row(table, "ocid", row).items() if k in METRIC_KEYS}

    lesson_ours = {"overlap_precision": 0.905, "overlap_recall": 0.921, "overlap_f": 0.908,
                   "boundary_precision": 0.862, "boundary_recall": 0.830, "boundary_f": 0.834, "f_at_075": 0.861}
    cases = [("Table I's ZISVFM row", (lesson_ours, paper_row("I", "ZISVFM"))),
             ("Table IV's \"w\" row (overlap only)", (lesson_ours, paper_row("IV", "w")))]
    for k in range(N_RANDOM):
        ours = {m: float(rng.random()) for m in METRIC_KEYS}
        paper = {m: float(np.round(100 * rng.random(), 1)) for m in METRIC_KEYS if rng.random() < 0.8}
        cases.append((f"random row {k + 1}", (ours, paper)))
    mistakes = [
        ("the paper minus ours: the tables show ours minus the paper's (positive: we score higher)",
         partial(_difference, sign=-1.0)),
        ("ours is a fraction and the paper's a percentage: multiply ours by 100 before subtracting",
         partial(_difference, ours_scale=1.0)),
        ("a difference of fractions: the tables give it in percentage points (ours x 100 minus the paper's)",
         partial(_difference, ours_scale=1.0, paper_scale=0.01)),
    ]
    try:
        return diagnose(answer, cases, _difference, mistakes, lambda got, want: isinstance(got, dict)
                        and set(got) == set(want) and all(close(got[k], want[k], 0.1 + 1e-9) for k in want))
    except KeyError as missing:
        raise Hint(f"the paper's row has no {missing}: compare only the metrics both rows have") from None


def _frame_records(rng) -> list:
    """Per-frame results of the toy frame and of random frames, as ``evaluate_frame`` returns them."""
    toy = evaluate_frame(*toy_example()[::-1])
    frames = [evaluate_frame(pred, gt) for gt, pred in (random_frame(rng) for _ in range(4 * N_RANDOM))]
    return [[toy] + frames[:2]] + [frames[4 * k:4 * k + int(rng.integers(2, 5))] for k in range(N_RANDOM)]


def _means(records, pooled_f=(), weight=None):
    w = np.ones(len(records)) if weight is None else np.array([float(r[weight]) for r in records])
    out = {k: float(np.average([float(r[k]) for r in records], weights=w)) for k in METRIC_KEYS}
    for kind in pooled_f:
        out[f"{kind}_f"] = f_measure(out[f"{kind}_precision"], out[f"{kind}_recall"])
    return out


@exercise("06.3")
def _check_dataset_means(answer, rng):
    """06.3: the data-set figures, the plain mean over frames of every per-frame figure."""
    groups = _frame_records(rng)
    cases = [("the lesson's toy frame with two more", (groups[0],))]
    cases += [(f"random data set {k} ({len(g)} frames)", (g,)) for k, g in enumerate(groups[1:], start=1)]
    pooled = ("a data-set F computed from the mean P and R: it is the mean of the frames' F (every "
              "figure is averaged over frames)")
    mistakes = [(pooled, partial(_means, pooled_f=kinds))
                for kinds in (("overlap",), ("boundary",), ("overlap", "boundary"))]
    mistakes += [(f"frames weighted by their {what}: every frame counts once (a plain mean over frames)",
                  partial(_means, weight=weight)) for what, weight in (("objects", "n_gt"),
                                                                                 ("predictions", "n_pred"))]
    return diagnose(answer, cases, _means, mistakes, lambda got, want: isinstance(got, dict)
                    and all(k in got and close(got[k], want[k]) for k in METRIC_KEYS))


# ----------------------------------------------------------------------------------------------
# 07: from masks to grasps
# ----------------------------------------------------------------------------------------------

def _random_camera(rng):
    return tuple(map(float, rng.uniform([300, 300, 100, 80], [900, 900, 400, 300])))   # fx, fy, cx, cy


def _project(points, fx, fy, cx, cy, swap=False, divide=True, sign=1.0, shift=0.0, swap_f=False):
    p = np.asarray(points, dtype=np.float64)
    z = p[:, 2] if divide else 1.0
    fx, fy = (fy, fx) if swap_f else (fx, fy)
    u = fx * p[:, 0] / z + sign * cx + shift
    v = fy * p[:, 1] / z + sign * cy + shift
    return np.stack([v, u] if swap else [u, v], axis=1)


@exercise("07.2")
def _check_project(answer, rng):
    """07.2: pinhole projection of camera-frame points (metres) to pixels (u, v)."""
    scene = lesson_scene("tabletop_stacked")
    k = scene.intrinsics
    points, _ = backproject(scene.depth, k, scene.labels == 3)
    cases = [("the lesson's object 3", (points, k.fx, k.fy, k.cx, k.cy))]
    for n in range(N_RANDOM):
        xyz = np.column_stack([rng.uniform(-0.5, 0.5, 30), rng.uniform(-0.4, 0.4, 30), rng.uniform(0.3, 3.0, 30)])
        cases.append((f"random points {n + 1}", (xyz, *_random_camera(rng))))
    mistakes = [
        ("(v, u) returned: give (u, v) = (column, row), x first", partial(_project, swap=True)),
        ("divide by the depth: u = f_x X / Z + c_x, v = f_y Y / Z + c_y", partial(_project, divide=False)),
        ("the principal point was subtracted: projection adds it back, u = f_x X / Z + c_x",
         partial(_project, sign=-1.0)),
        ("f_x and f_y swapped: u uses f_x, v uses f_y", partial(_project, swap_f=True)),
    ]
    half = "off by half a pixel: the kit's pixel centres are at whole numbers, u = f_x X / Z + c_x exactly"
    one = "off by one pixel: pixel indices start at 0 (u = column index), not at 1"
    mistakes += [(half if abs(d) < 1 else one, partial(_project, shift=d)) for d in (0.5, -0.5, 1.0, -1.0)]
    return diagnose(answer, cases, _project, mistakes, lambda got, want: close(got, want, 1e-6))


def _point_map(depth_mm, K, unit=1000.0, swap_c=False, swap_uv=False, swap_f=False, shift=0.0, hole=0.0):
    d = np.asarray(depth_mm)
    K = np.asarray(K, dtype=np.float64)
    v, u = np.mgrid[0:d.shape[0], 0:d.shape[1]]
    u, v = (v, u) if swap_uv else (u, v)
    fx, fy = (K[1, 1], K[0, 0]) if swap_f else (K[0, 0], K[1, 1])
    cx, cy = (K[1, 2], K[0, 2]) if swap_c else (K[0, 2], K[1, 2])
    z = d / unit
    out = np.stack([(u + shift - cx) * z / fx, (v + shift - cy) * z / fy, z], axis=-1).astype(np.float64)
    out[d <= 0] = hole
    return out


@exercise("07.3")
def _check_point_map(answer, rng):
    """07.3: the organised point map (H, W, 3) in metres of a depth image and a 3 x 3 K."""
    scene = lesson_scene("tabletop_stacked")
    cases = [("the lesson's depth image", (scene.depth, scene.intrinsics.matrix))]
    for n in range(N_RANDOM):
        d = rng.uniform(300, 3000, (int(rng.integers(8, 30)), int(rng.integers(8, 40)))).astype(np.float32)
        d[rng.random(d.shape) < 0.1] = 0.0
        cases.append((f"random depth image {n + 1} of shape {d.shape}", (d, Intrinsics(*_random_camera(rng)).matrix)))
    mistakes = [
        ("values 1000 times too large: depth is in millimetres, the point map in metres (divide by 1000)",
         partial(_point_map, unit=1.0)),
        ("c_x and c_y swapped: c_x = K[0, 2] (row 0 is x), c_y = K[1, 2]", partial(_point_map, swap_c=True)),
        ("u and v swapped: u is the column index (x), v the row index (y)", partial(_point_map, swap_uv=True)),
        ("f_x and f_y swapped: f_x = K[0, 0], f_y = K[1, 1]", partial(_point_map, swap_f=True)),
        ("off by half a pixel: the kit's pixel centres are at whole numbers (no + 0.5)",
         partial(_point_map, shift=0.5)),
        ("off by one pixel: pixel indices start at 0, not at 1", partial(_point_map, shift=1.0)),
        ("holes (depth 0) should give the point (0, 0, 0), not NaN", partial(_point_map, hole=np.nan)),
    ]
    return diagnose(answer, cases, _point_map, mistakes, lambda got, want: close(got, want, 1e-6))
