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

import copy
import functools

import numpy as np

from ..camera import backproject
from ..constants import PAPER_TAU
from ..evaluation import (METRIC_KEYS, compact_labels, evaluate_frame, f_measure, pairwise_f_measure,
                                  pairwise_overlap)
from ..reproduce.published import published_row
from ..reproduce.sweep import best_tau
from ..scenes.datasets import load_scenes, pick_scene
from ..viz.evaluation import toy_example
from .checking import Hint, exercise

#: Random inputs per exercise, on top of the lesson's own.
N_RANDOM = 20


# ----------------------------------------------------------------------------------------------
# The comparison every checker makes
# ----------------------------------------------------------------------------------------------

def _rng(exercise_id: str) -> np.random.Generator:
    """The seeded generator of one exercise's random inputs (the same on every run)."""
    return np.random.default_rng([int(part) for part in exercise_id.split(".")])


def _close(atol: float):
    """A comparison of two numeric results (same shape, equal to ``atol``; NaN equals NaN)."""
    def same(got, want) -> bool:
        try:
            got = np.asarray(got, dtype=np.float64)
        except (TypeError, ValueError):
            return False
        want = np.asarray(want, dtype=np.float64)
        return got.shape == want.shape and bool(np.allclose(got, want, rtol=0.0, atol=atol, equal_nan=True))
    return same


def _diagnose(answer, cases, right, mistakes, same, shown=repr) -> None:
    """Raise :class:`Hint` unless ``answer`` agrees with ``right`` on every case.

    Parameters
    ----------
    answer, right : callable
        The learner's function and the correct one, called as ``f(*args)``.
    cases : list of (str, tuple)
        ``(what the input is, args)``; the lesson's inputs first.
    mistakes : list of (str, callable)
        ``(hint, wrong function)``: the first whose results equal the answer's on every case
        where the answer is wrong gives its hint.
    same : callable
        ``same(got, want) -> bool``.
    shown : callable
        How a result is written in the hint of an unrecognised mistake.
    """
    got = [answer(*copy.deepcopy(args)) for _, args in cases]   # copies: an answer may edit its input
    if all(g is None for g in got):
        raise Hint("your function returns None: replace the `...` with your code and return the result")
    wrong = [i for i, (_, args) in enumerate(cases) if not same(got[i], right(*copy.deepcopy(args)))]
    if not wrong:
        return
    for hint, mistake in mistakes:
        if all(same(got[i], mistake(*copy.deepcopy(cases[i][1]))) for i in wrong):
            raise Hint(hint)
    what, args = cases[wrong[0]]
    raise Hint(f"on {what} expected {shown(right(*args))}, got {shown(got[wrong[0]])}")


def _passed(cases, lesson: str) -> str:
    """The phrase printed after "passed": ``lesson`` (the lesson's inputs) and the random ones."""
    n_random = sum(what.startswith("random") for what, _ in cases)
    return f"on {lesson} and {n_random} random ones"


# ----------------------------------------------------------------------------------------------
# 04: evaluation
# ----------------------------------------------------------------------------------------------

def _pairwise_f(gt: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """The package's pairwise overlap F (n_gt, n_pred) of two label maps."""
    g, n_gt = compact_labels(np.asarray(gt, np.int32))
    p, n_pred = compact_labels(np.asarray(pred, np.int32))
    return pairwise_f_measure(*pairwise_overlap(p, n_pred, g, n_gt))


def random_frame(rng: np.random.Generator, shape=(36, 48)) -> tuple[np.ndarray, np.ndarray]:
    """A random labelled frame and a prediction of it with the usual errors.

    The ground truth is 2-6 rectangles; the prediction finds most of them shifted by up to
    3 pixels, misses some, splits some in two and adds 0-2 false positives.

    Parameters
    ----------
    rng : numpy.random.Generator
        The source of randomness.
    shape : tuple of int, default (36, 48)
        (H, W).

    Returns
    -------
    gt, pred : numpy.ndarray of int32, shape (H, W)
        Label maps, 0 = not an object; every label present in both has at least one pixel.
    """
    height, width = shape
    gt, pred = np.zeros(shape, np.int32), np.zeros(shape, np.int32)
    next_label = 1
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


@functools.lru_cache(maxsize=None)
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


def _f_matrix_cases(exercise_id: str) -> list:
    rng = _rng(exercise_id)
    cases = [(what, (f,)) for what, f in _lesson_04_matrices()]
    while len(cases) < 3 + N_RANDOM:
        f = _pairwise_f(*random_frame(rng))
        if f.size:
            cases.append((f"random frame {len(cases) - 2} ({f.shape[0]} objects, {f.shape[1]} predictions)", (f,)))
    return cases


def _f_at_075(f, maximize=True, strict=True, denominator="gt", scale=1.0):
    from scipy.optimize import linear_sum_assignment

    f = np.asarray(f, dtype=np.float64)
    rows, cols = linear_sum_assignment(f, maximize=maximize)
    found = f[rows, cols] > 0.75 if strict else f[rows, cols] >= 0.75
    n = {"gt": f.shape[0], "pred": f.shape[1]}[denominator]
    return scale * np.count_nonzero(found) / n


@exercise("04.3")
def _check_f_at_075(answer):
    """04.3: F@.75 of a pairwise F matrix (n_gt, n_pred)."""
    cases = _f_matrix_cases("04.3")
    mistakes = [
        ("linear_sum_assignment minimises by default: pass maximize=True, so that the matching maximises "
         "the total F", lambda f: _f_at_075(f, maximize=False)),
        ("a match with F = 0.75 exactly counted: F@.75 counts objects whose F is above 0.75 (F > 0.75)",
         lambda f: _f_at_075(f, strict=False)),
        # With more objects than predictions, the pairs are as many as the predictions: one hint for both.
        ("divided by the predictions (or the matched pairs): F@.75 is a share of all ground-truth objects, "
         "the rows of F; an object left without a prediction counts as not found",
         lambda f: _f_at_075(f, denominator="pred")),
        ("a percentage: return the share as a fraction in [0, 1]", lambda f: _f_at_075(f, scale=100.0)),
    ]
    _diagnose(answer, cases, _f_at_075, mistakes, _close(1e-9))
    return _passed(cases, "the lesson's toy frames, an F = 0.75 tie")


def _greedy(f, largest=True, drop_row=True, drop_col=True, swap=False):
    f = np.array(f, dtype=np.float64)
    pairs = []
    for _ in range(min(f.shape)):
        j, i = np.unravel_index(np.argmax(f) if largest else np.argmin(f), f.shape)
        if not np.isfinite(f[j, i]):
            break
        pairs.append((int(j), int(i)))
        if drop_row:
            f[j, :] = -np.inf if largest else np.inf
        if drop_col:
            f[:, i] = -np.inf if largest else np.inf
        if not (drop_row and drop_col):
            f[j, i] = -np.inf if largest else np.inf
    rows, cols = (np.array([p[k] for p in pairs], int) for k in (0, 1))
    return (cols, rows) if swap else (rows, cols)


def _pair_set(result, f):
    """The pairs of a (rows, cols) result with F > 0, as a sorted list (None when malformed)."""
    try:
        rows, cols = (np.asarray(v).astype(int).ravel() for v in result)
    except (TypeError, ValueError):
        return None
    if len(rows) != len(cols) or (len(rows) and (rows.max() >= f.shape[0] or cols.max() >= f.shape[1])):
        return None
    return sorted((int(j), int(i)) for j, i in zip(rows, cols) if f[j, i] > 0)


@exercise("04.4")
def _check_greedy_match(answer):
    """04.4: greedy one-to-one matching of a pairwise F matrix, returned as (rows, cols)."""
    rng = _rng("04.4")
    cases = [(what, (f,)) for what, f in _lesson_04_matrices()[:1]]
    for k in range(N_RANDOM):
        shape = tuple(int(v) for v in rng.integers(2, 7, 2))
        f = np.where(rng.random(shape) < 0.3, 0.0, rng.random(shape))
        cases.append((f"random F matrix {k + 1} of shape {shape}", (f,)))

    def pairs(function):
        return lambda f: _pair_set(function(f), f)

    mistakes = [
        ("rows and columns swapped: return (ground-truth indices, prediction indices), the rows and "
         "columns of F, as linear_sum_assignment does", pairs(lambda f: _greedy(f, swap=True))),
        ("a prediction was matched twice: after taking a pair, remove its column as well as its row "
         "(the matching is one-to-one in both directions)", pairs(lambda f: _greedy(f, drop_col=False))),
        ("a ground-truth object was matched twice: after taking a pair, remove its row as well as its "
         "column (the matching is one-to-one in both directions)", pairs(lambda f: _greedy(f, drop_row=False))),
        ("you took the smallest F first: greedy takes the largest remaining F each time",
         pairs(lambda f: _greedy(f, largest=False))),
    ]
    # A malformed result (None) equals only a mistake's malformed result, never the right one.
    _diagnose(pairs(answer), cases, pairs(_greedy), mistakes, lambda got, want: got == want,
              shown=lambda r: "no (rows, cols) pair of index arrays" if r is None else f"the pairs with F > 0 {r}")
    return _passed(cases, "the lesson's toy frame")


# ----------------------------------------------------------------------------------------------
# 05: ablations
# ----------------------------------------------------------------------------------------------

@exercise("05.2")
def _check_keep_flags(answer):
    """05.2: the keep flags of stage 2's threshold: score <= tau, NaN removed."""
    lesson = np.array([0.05, 0.2, 0.45, 0.5, 0.9])
    cases = [("the lesson's five scores", (lesson, tau)) for tau in (0.1, PAPER_TAU, 0.8)]
    cases.append(("scores equal to tau", (np.array([0.3, PAPER_TAU, 0.6, PAPER_TAU]), PAPER_TAU)))
    cases.append(("a mask without a patch (NaN score)", (np.array([0.2, np.nan, 0.9]), PAPER_TAU)))
    rng = _rng("05.2")
    for k in range(N_RANDOM):
        scores = np.round(rng.random(int(rng.integers(3, 12))), 2)
        scores[rng.random(scores.size) < 0.15] = np.nan
        tau = float(np.round(rng.random(), 2))
        scores[rng.integers(scores.size)] = tau
        cases.append((f"random scores {k + 1}", (scores, tau)))

    def flags(test):
        return lambda s, tau: test(np.asarray(s, np.float64), tau)

    right = flags(lambda s, tau: np.nan_to_num(s, nan=np.inf) <= tau)
    mistakes = [
        ("you kept the background: a mask is background when its score exceeds tau, so keep "
         "score <= tau", flags(lambda s, tau: s > tau)),
        ("a mask whose score equals tau was removed: it is background only when its score exceeds "
         "tau, so keep score <= tau", flags(lambda s, tau: np.nan_to_num(s, nan=np.inf) < tau)),
        ("a mask with a NaN score (no patch of its own) was kept: remove it, as "
         "remove_background_masks does", flags(lambda s, tau: ~(s > tau))),
    ]

    def same(got, want):
        got = np.asarray(got)
        return got.shape == want.shape and got.dtype == bool and bool(np.array_equal(got, want))

    _diagnose(answer, cases, right, mistakes, same, shown=lambda r: np.asarray(r).tolist())
    return _passed(cases, "the lesson's scores, ties and NaN")


def _best_tau(sweep, key="overlap_f", value=False, ties="smallest", order="sorted", metric=None):
    taus = sorted(sweep) if order == "sorted" else list(sweep)
    figure = [sweep[t][metric or key] for t in taus]
    best = max(figure)
    winners = [t for t, v in zip(taus, figure) if v == best]
    if value:
        return best
    return winners[0] if ties == "smallest" else winners[-1]


@exercise("05.3")
def _check_best_tau(answer):
    """05.3: the best tau of a sweep ``{tau: {metric: value}}``, ties to the smallest tau."""
    lesson = {0.1: {"overlap_f": 0.5}, 0.3: {"overlap_f": 0.8}, 0.5: {"overlap_f": 0.8}, 0.7: {"overlap_f": 0.6}}
    cases = [("the lesson's sweep", (lesson, "overlap_f"))]
    rng = _rng("05.3")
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
        ("you returned the best figure: return the tau at which it is reached",
         lambda s, key: _best_tau(s, key, value=True)),
        ("on a tie the largest tau won: ties go to the smallest tau",
         lambda s, key: _best_tau(s, key, ties="largest")),
        ("the sweep's taus are not listed in increasing order: on a tie the smallest tau wins, not "
         "the first one listed (sort the taus)", lambda s, key: _best_tau(s, key, order="listed")),
        ("another metric was maximised: compare sweep[tau][key], the metric the caller names",
         lambda s, key: _best_tau(s, key, metric="overlap_f")),
    ]
    _diagnose(answer, cases, best_tau, mistakes, _close(1e-12))   # the kit's one rule (lessons 05 and 06)
    return _passed(cases, "the lesson's sweep")


# ----------------------------------------------------------------------------------------------
# 06: reproducing the paper
# ----------------------------------------------------------------------------------------------

def _difference(ours, paper, sign=1.0, ours_scale=100.0, paper_scale=1.0):
    shared = [k for k in ours if k in paper]
    return {k: sign * (ours_scale * float(ours[k]) - paper_scale * float(paper[k])) for k in shared}


@exercise("06.2")
def _check_difference(answer):
    """06.2: ours (fractions) minus the paper's (percent), in percentage points, shared metrics only."""
    def paper_row(table, row):
        return {k: v for k, v in published_row(table, "ocid", row).items() if k in METRIC_KEYS}

    rng = _rng("06.2")
    lesson_ours = {"overlap_precision": 0.905, "overlap_recall": 0.921, "overlap_f": 0.908,
                   "boundary_precision": 0.862, "boundary_recall": 0.830, "boundary_f": 0.834, "f_at_075": 0.861}
    cases = [("Table I's ZISVFM row", (lesson_ours, paper_row("I", "ZISVFM"))),
             ("Table IV's \"w\" row (overlap only)", (lesson_ours, paper_row("IV", "w")))]
    for k in range(N_RANDOM):
        ours = {m: float(rng.random()) for m in METRIC_KEYS}
        paper = {m: float(np.round(100 * rng.random(), 1)) for m in METRIC_KEYS if rng.random() < 0.8}
        cases.append((f"random row {k + 1}", (ours, paper)))

    def same(got, want):
        return isinstance(got, dict) and set(got) == set(want) and \
            all(_close(0.1 + 1e-9)(got[k], want[k]) for k in want)

    mistakes = [
        ("the paper minus ours: the tables show ours minus the paper's (positive: we score higher)",
         lambda o, p: _difference(o, p, sign=-1.0)),
        ("ours is a fraction and the paper's a percentage: multiply ours by 100 before subtracting",
         lambda o, p: _difference(o, p, ours_scale=1.0)),
        ("a difference of fractions: the tables give it in percentage points (ours x 100 minus the paper's)",
         lambda o, p: _difference(o, p, ours_scale=1.0, paper_scale=0.01)),
    ]
    try:
        _diagnose(answer, cases, _difference, mistakes, same,
                  shown=lambda r: {k: round(v, 1) for k, v in r.items()} if isinstance(r, dict) else r)
    except KeyError as missing:
        raise Hint(f"the paper's row has no {missing}: compare only the metrics both rows have") from None
    return _passed(cases, "Tables I and IV")


def _frame_records(exercise_id: str) -> list:
    """Per-frame results of the toy frame and of random frames, as ``evaluate_frame`` returns them."""
    rng = _rng(exercise_id)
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
def _check_dataset_means(answer):
    """06.3: the data-set figures, the plain mean over frames of every per-frame figure."""
    groups = _frame_records("06.3")
    cases = [("the lesson's toy frame with two more", (groups[0],))]
    cases += [(f"random data set {k} ({len(g)} frames)", (g,)) for k, g in enumerate(groups[1:], start=1)]

    def same(got, want):
        return isinstance(got, dict) and all(k in got and _close(1e-9)(got[k], want[k]) for k in METRIC_KEYS)

    pooled = ("a data-set F computed from the mean P and R: it is the mean of the frames' F (every "
              "figure is averaged over frames)")
    mistakes = [
        (pooled, lambda r: _means(r, pooled_f=("overlap",))),
        (pooled, lambda r: _means(r, pooled_f=("boundary",))),
        (pooled, lambda r: _means(r, pooled_f=("overlap", "boundary"))),
        ("frames weighted by their objects: every frame counts once (a plain mean over frames)",
         lambda r: _means(r, weight="n_gt")),
        ("frames weighted by their predictions: every frame counts once (a plain mean over frames)",
         lambda r: _means(r, weight="n_pred")),
    ]
    _diagnose(answer, cases, _means, mistakes, same,
              shown=lambda r: {k: round(float(v), 3) for k, v in r.items()} if isinstance(r, dict) else r)
    return _passed(cases, "the lesson's toy frame")


# ----------------------------------------------------------------------------------------------
# 07: from masks to grasps
# ----------------------------------------------------------------------------------------------

@functools.lru_cache(maxsize=None)
def _lesson_07_frame():
    """Lesson 07's frame: the depth (mm), the intrinsics and the ground-truth labels of tabletop_stacked."""
    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    return scene.depth, scene.intrinsics, scene.labels


def _random_camera(rng):
    fx, fy = (float(v) for v in rng.uniform(300, 900, 2))
    cx, cy = float(rng.uniform(100, 400)), float(rng.uniform(80, 300))
    return fx, fy, cx, cy


def _project(points, fx, fy, cx, cy, swap=False, divide=True, sign=1.0, shift=0.0, swap_f=False):
    p = np.asarray(points, dtype=np.float64)
    z = p[:, 2] if divide else 1.0
    if swap_f:
        fx, fy = fy, fx
    u = fx * p[:, 0] / z + sign * cx + shift
    v = fy * p[:, 1] / z + sign * cy + shift
    return np.stack([v, u] if swap else [u, v], axis=1)


@exercise("07.2")
def _check_project(answer):
    """07.2: pinhole projection of camera-frame points (metres) to pixels (u, v)."""
    depth, k, labels = _lesson_07_frame()
    points, _ = backproject(depth, k, labels == 3)
    cases = [("the lesson's object 3", (points, k.fx, k.fy, k.cx, k.cy))]
    rng = _rng("07.2")
    for n in range(N_RANDOM):
        xyz = np.column_stack([rng.uniform(-0.5, 0.5, 30), rng.uniform(-0.4, 0.4, 30), rng.uniform(0.3, 3.0, 30)])
        cases.append((f"random points {n + 1}", (xyz, *_random_camera(rng))))
    mistakes = [
        ("(v, u) returned: give (u, v) = (column, row), x first", lambda *a: _project(*a, swap=True)),
        ("divide by the depth: u = f_x X / Z + c_x, v = f_y Y / Z + c_y", lambda *a: _project(*a, divide=False)),
        ("the principal point was subtracted: projection adds it back, u = f_x X / Z + c_x",
         lambda *a: _project(*a, sign=-1.0)),
        ("f_x and f_y swapped: u uses f_x, v uses f_y", lambda *a: _project(*a, swap_f=True)),
        ("off by half a pixel: the kit's pixel centres are at whole numbers, u = f_x X / Z + c_x exactly",
         lambda *a: _project(*a, shift=0.5)),
        ("off by half a pixel: the kit's pixel centres are at whole numbers, u = f_x X / Z + c_x exactly",
         lambda *a: _project(*a, shift=-0.5)),
        ("off by one pixel: pixel indices start at 0 (u = column index), not at 1",
         lambda *a: _project(*a, shift=1.0)),
        ("off by one pixel: pixel indices start at 0 (u = column index), not at 1",
         lambda *a: _project(*a, shift=-1.0)),
    ]
    _diagnose(answer, cases, _project, mistakes, _close(1e-6), shown=lambda r: np.asarray(r)[:2].tolist())
    return _passed(cases, "the lesson's object 3")


def _point_map(depth_mm, K, unit=1000.0, swap_c=False, swap_uv=False, swap_f=False, shift=0.0, hole=0.0):
    d = np.asarray(depth_mm)
    K = np.asarray(K, dtype=np.float64)
    v, u = np.mgrid[0:d.shape[0], 0:d.shape[1]]
    if swap_uv:
        u, v = v, u
    fx, fy = (K[1, 1], K[0, 0]) if swap_f else (K[0, 0], K[1, 1])
    cx, cy = (K[1, 2], K[0, 2]) if swap_c else (K[0, 2], K[1, 2])
    z = d / unit
    out = np.stack([(u + shift - cx) * z / fx, (v + shift - cy) * z / fy, z], axis=-1).astype(np.float64)
    out[d <= 0] = hole
    return out


@exercise("07.3")
def _check_point_map(answer):
    """07.3: the organised point map (H, W, 3) in metres of a depth image and a 3 x 3 K."""
    depth, k, _ = _lesson_07_frame()
    lesson_k = np.array([[k.fx, 0.0, k.cx], [0.0, k.fy, k.cy], [0.0, 0.0, 1.0]])
    cases = [("the lesson's depth image", (depth, lesson_k))]
    rng = _rng("07.3")
    for n in range(N_RANDOM):
        d = rng.uniform(300, 3000, (int(rng.integers(8, 30)), int(rng.integers(8, 40)))).astype(np.float32)
        d[rng.random(d.shape) < 0.1] = 0.0
        fx, fy, cx, cy = _random_camera(rng)
        cases.append((f"random depth image {n + 1} of shape {d.shape}",
                      (d, np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]))))
    mistakes = [
        ("values 1000 times too large: depth is in millimetres, the point map in metres (divide by 1000)",
         lambda d, K: _point_map(d, K, unit=1.0)),
        ("c_x and c_y swapped: c_x = K[0, 2] (row 0 is x), c_y = K[1, 2]", lambda d, K: _point_map(d, K, swap_c=True)),
        ("u and v swapped: u is the column index (x), v the row index (y)",
         lambda d, K: _point_map(d, K, swap_uv=True)),
        ("f_x and f_y swapped: f_x = K[0, 0], f_y = K[1, 1]", lambda d, K: _point_map(d, K, swap_f=True)),
        ("off by half a pixel: the kit's pixel centres are at whole numbers (no + 0.5)",
         lambda d, K: _point_map(d, K, shift=0.5)),
        ("off by one pixel: pixel indices start at 0, not at 1", lambda d, K: _point_map(d, K, shift=1.0)),
        ("holes (depth 0) should give the point (0, 0, 0), not NaN", lambda d, K: _point_map(d, K, hole=np.nan)),
    ]
    _diagnose(answer, cases, _point_map, mistakes, _close(1e-6), shown=lambda r: np.asarray(r).shape)
    return _passed(cases, "the lesson's depth image")
