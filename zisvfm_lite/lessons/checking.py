"""The lessons' exercise checker, and the checkers of lessons 00-03 (the data, stages 1-3 of the method).

``check("02.1", answer)`` prints "passed" or a hint, never raises (the learner's errors become hints
too, so Run All works with the stubs untouched). Each exercise's checker, registered with
:func:`exercise`, hands :func:`diagnose` the lesson's data and seeded random inputs: it compares the
learner's function with the package and, on a difference, names the common mistake (a wrong variant
of the answer) that reproduces the learner's output, or says on which input it differs.
The checkers of lessons 04-07 are in :mod:`.exercises_results`.
"""
from __future__ import annotations

import copy
from functools import lru_cache, partial
from typing import Callable

import matplotlib
import numpy as np
from scipy.spatial.distance import cdist

from ..algorithms.background import attention_entropy, mask_background_scores
from ..algorithms.depth_colormap import RELEASED_COLORIZATION, colorize_depth
from ..algorithms.prompts import kmedoids, sample_point_prompts
from ..config import PipelineConfig
from ..pipeline import ZISVFM
from ..scenes.datasets import load_scenes, ocid_instance_labels
from ..scenes.scene import relabel_consecutive
from .experiments import union_demo_masks

#: How many seeded random inputs every checker tries besides the lesson's data.
N_RANDOM = 20
_CHECKERS: dict[str, Callable] = {}


class Hint(Exception):
    """A failed check: the message tells the learner what is probably wrong."""


def exercise(exercise_id: str):
    """Register the decorated ``checker(answer, rng)`` as the checker of ``exercise_id``.

    Parameters
    ----------
    exercise_id : str
        "NN.k": exercise k of lesson NN.

    Returns
    -------
    callable
        The decorator. Each check calls ``checker`` with a new :func:`rng_of` generator, so that its
        random inputs are the same on every call.
    """
    return lambda checker: _CHECKERS.setdefault(exercise_id, lambda answer: checker(answer, rng_of(exercise_id)))


def verdict(exercise_id: str, answer) -> tuple[bool, str]:
    """Run the checker of ``exercise_id`` on ``answer`` without printing.

    Parameters
    ----------
    exercise_id : str
        The exercise's id, e.g. ``"02.1"``.
    answer : object
        The learner's answer.

    Returns
    -------
    tuple of (bool, str)
        Whether it passed, and the line :func:`check` prints.
    """
    checker = _CHECKERS.get(exercise_id)
    if checker is None:
        return False, f"{exercise_id}: no such exercise (known: {', '.join(sorted(_CHECKERS))})"
    try:
        what = checker(answer)
    except Hint as hint:
        return False, f"{exercise_id}: not yet - {hint}"
    except NotImplementedError:
        return False, f"{exercise_id}: not yet - the stub is not filled in"
    except Exception as error:  # the learner's code failed: say how, and keep Run All going
        return False, f"{exercise_id}: not yet - your code raised {type(error).__name__}: {error}"
    return True, f"{exercise_id}: passed {what}"


def check(exercise_id: str, answer) -> None:
    """Check a learner's answer to a lesson exercise and print one line: "passed ..." or a hint.

    Parameters
    ----------
    exercise_id : str
        The exercise's id as the lesson gives it, e.g. ``"02.1"``.
    answer : object
        What the exercise asks for, usually the learner's function.

    Notes
    -----
    Returns nothing, so a check cell shows only its line; it never raises: a failing answer prints
    its hint instead. :func:`verdict` gives the result without printing.
    """
    print(verdict(exercise_id, answer)[1])


# --------------------------------------------------------------------------- the one comparison

def rng_of(exercise_id: str) -> np.random.Generator:
    """The seeded generator of one exercise's random inputs (the same on every run).

    Parameters
    ----------
    exercise_id : str
        "NN.k".

    Returns
    -------
    numpy.random.Generator
        Seeded with (NN, k).
    """
    return np.random.default_rng([int(part) for part in exercise_id.split(".")])


def close(got, want, tol: float = 1e-9) -> bool:
    """Whether ``got`` is numeric, of ``want``'s shape and equal to it within ``tol`` (NaN equals NaN).

    Parameters
    ----------
    got, want : array_like
        The learner's result and the right one.
    tol : float, default 1e-9
        The absolute tolerance (the relative one is 1e-9).

    Returns
    -------
    bool
        Whether they agree.
    """
    try:
        got = np.asarray(got, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return got.shape == np.shape(want) and bool(np.allclose(got, want, rtol=1e-9, atol=tol, equal_nan=True))


def _brief(result) -> str:
    """A result as a hint writes it: short, on one line (a dict's numbers rounded, an array's summarised)."""
    try:
        if isinstance(result, dict):
            return str({k: round(float(v), 3) for k, v in result.items()})
        a = np.asarray(result)
        text = repr(a.item()) if a.ndim == 0 else np.array2string(a.ravel(), threshold=6, edgeitems=3, precision=4)
        return text if a.ndim <= 1 else f"shape {a.shape}: {text}"
    except (TypeError, ValueError):
        return repr(result)[:80]


def _matches(same, got, wrong, args) -> bool:
    try:
        return bool(same(got, wrong(*copy.deepcopy(args))))
    except Exception:  # a mistake that cannot run on this input (or gives another shape) is not it
        return False


def diagnose(answer, cases, right, mistakes, same=close, shown=_brief) -> str:
    """Compare ``answer(*args)`` with ``right(*args)`` on every case; raise :class:`Hint` on a difference.

    Parameters
    ----------
    answer, right : callable
        The learner's function and the correct one.
    cases : iterable of (str, tuple)
        ``(what the input is, args)``; a description starting with "random" marks a random input.
    mistakes : list of (str, callable)
        ``(hint, wrong function)``: the first that gives the answer's results wherever it is wrong names it.
    same : callable, default :func:`close`
        ``same(got, want) -> bool``; it may raise :class:`Hint` itself (a wrong shape, dtype...).
    shown : callable
        How the hint of an unrecognised mistake writes a result.

    Returns
    -------
    str
        The phrase printed after "passed": how many inputs of the lesson and random ones.
    """
    failures, n_random, n = [], 0, 0
    for n, (what, args) in enumerate(cases, 1):
        n_random += what.startswith("random")
        try:
            got = answer(*copy.deepcopy(args))   # a copy: an answer may edit its input
        except Exception:
            if failures:        # a later input breaks the code: judge by the differences so far
                break
            raise
        if got is None:
            raise Hint("your function returned None: fill in the stub and return the result")
        want = right(*copy.deepcopy(args))
        if not same(got, want):
            failures.append((what, got, want, {k for k, (_, f) in enumerate(mistakes) if _matches(same, got, f, args)}))
    if failures:
        common = set.intersection(*(found for *_, found in failures))
        if common:
            raise Hint(mistakes[min(common)][0])
        what, got, want, _ = failures[0]
        raise Hint(f"on {what} expected {shown(want)}, got {shown(got)}")
    return f"on the lesson's data ({n - n_random} inputs) and {n_random} random ones"


def _then(random_cases: list, lesson: Callable):
    """The random cases, then ``lesson()``'s: the lesson's data loads only if the answer gets that far."""
    yield from random_cases
    yield from lesson()


def _shaped(meaning: str, tol: float = 1e-9, problem: Callable = lambda got: "") -> Callable:
    """``same`` for :func:`diagnose`: :func:`close`, after a :class:`Hint` on a wrong shape or ``problem(got)``."""
    def same(got, want):
        if np.shape(got) != np.shape(want):
            raise Hint(f"expected {meaning}, shape {np.shape(want)}; got shape {np.shape(got)}")
        if problem(got):
            raise Hint(problem(got))
        return close(got, want, tol)
    return same


@lru_cache(maxsize=None)
def _scenes() -> tuple:
    return tuple(load_scenes("bundled"))


def lesson_scene(name: str):
    """The bundled scene ``name``, the lessons' data (loaded once).

    Parameters
    ----------
    name : str
        The scene's name, e.g. ``"tabletop_stacked"``.

    Returns
    -------
    Scene
        The scene.
    """
    return next(s for s in _scenes() if s.name == name)


def _blobs(rng, n_masks: int, shape: tuple[int, int]) -> np.ndarray:
    """Random rectangles (some overlapping) as a mask stack."""
    masks = np.zeros((n_masks,) + tuple(shape), bool)
    for m in masks:
        y0, x0 = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        m[y0:y0 + rng.integers(1, shape[0]), x0:x0 + rng.integers(1, shape[1])] = True
    return masks


# --------------------------------------------------------------------------- lesson 00

def _objects_and_holes(labels, depth, count=lambda lab: len(np.unique(lab[lab > 0])), hole=lambda d: d == 0,
                       percent=100.0):
    return count(labels), percent * float(np.mean(hole(depth)))


@exercise("00.2")
def _check_objects_and_holes(answer, rng) -> str:
    """00.2: (number of objects, holes %) from a label map and a depth image."""
    cases = []
    for i in range(N_RANDOM):
        ids = rng.choice(np.arange(1, 30), size=rng.integers(1, 6), replace=False)
        depth = rng.uniform(400, 2500, size=(12, 16)) * (rng.random((12, 16)) > 0.2)
        cases.append((f"random input {i}", (rng.choice(np.append(ids, 0), size=(12, 16)), depth)))
    mistakes = [
        ("label 0 is 'not an object': count only the distinct labels > 0",
         partial(_objects_and_holes, count=lambda x: len(np.unique(x)))),
        ("the labels are not always 1..K without gaps: count the distinct labels > 0 (np.unique), not the "
         "largest one", partial(_objects_and_holes, count=lambda x: int(x.max()))),
        ("'holes %' is a percentage: multiply the fraction of holes by 100", partial(_objects_and_holes, percent=1.0)),
        ("a hole is a pixel of depth 0 (no measurement), not a NaN", partial(_objects_and_holes, hole=np.isnan)),
    ]
    lesson = _then(cases, lambda: [(f"the bundled scene {s.name}", (s.labels, s.depth)) for s in _scenes()])
    return diagnose(answer, lesson, _objects_and_holes, mistakes)


def _ocid_reference(raw, sequence):
    return relabel_consecutive(ocid_instance_labels(raw, sequence))


def _by_appearance(raw, sequence):
    kept = ocid_instance_labels(raw, sequence)
    first = [v for v in dict.fromkeys(kept.ravel().tolist()) if v > 0]
    return np.select([kept == v for v in first], list(range(1, len(first) + 1)), 0)


@exercise("00.3")
def _check_ocid_labels(answer, rng) -> str:
    """00.3: OCID raw labels of a floor or table sequence -> instance labels 1..K."""
    demo = np.array([[0, 1, 1, 2, 2, 2], [1, 1, 3, 3, 2, 5], [1, 1, 3, 3, 2, 5]], np.int32)
    cases = [(f"the lesson's 3 x 6 picture, {seq} sequence", (demo, seq)) for seq in ("floor", "table")]
    for i in range(N_RANDOM - 1):
        objects = rng.choice(np.arange(3, 12), size=3, replace=False)
        raw = rng.choice(np.concatenate([[0, 1, 2], objects]), size=(6, 8)).astype(np.int32)
        cases.append((f"random input {i}", (raw, ("floor", "table")[i % 2])))
    cases.append(("random input: objects only, no background", (rng.choice([4, 9, 7], size=(3, 4)), "table")))
    mistakes = [
        ("in a table sequence label 2 is the table: set 0, 1 and 2 to 0 there (only 0 and 1 in a "
         "floor sequence)", lambda raw, seq: _ocid_reference(raw, "floor")),
        ("in a floor sequence label 2 is an object: only 0 and 1 become 0 there",
         lambda raw, seq: _ocid_reference(raw, "table")),
        ("renumber the objects that remain to 1..K (here they keep their raw labels)", ocid_instance_labels),
        ("subtracting a constant leaves gaps between the object labels: renumber the distinct "
         "remaining labels 1..K in increasing order (np.unique with return_inverse)",
         lambda raw, seq: np.clip(raw - (2 if seq == "floor" else 3) + 1, 0, None)
         * (ocid_instance_labels(raw, seq) > 0)),
        ("number the objects in increasing order of their raw label, not in the order they "
         "appear in the image", _by_appearance),
        ("keep 0 for the background yourself: when no pixel is background, the first value of np.unique is "
         "an object's", lambda raw, seq: np.unique(ocid_instance_labels(raw, seq), return_inverse=True)[1]
         .reshape(raw.shape)),
    ]
    return diagnose(answer, cases, _ocid_reference, mistakes)


# --------------------------------------------------------------------------- lesson 01

def _nms_reference(boxes, scores, threshold):
    import torch
    from torchvision.ops import nms
    return nms(torch.as_tensor(boxes, dtype=torch.float64), torch.as_tensor(scores, dtype=torch.float64),
               float(threshold)).numpy().astype(np.int64)


def _nms_variant(boxes, scores, threshold, plus_one=False, strict=True, all_better=False, sort=True):
    """Greedy NMS with one of the usual mistakes switched on."""
    b, extra = np.asarray(boxes, np.float64), 1.0 if plus_one else 0.0
    area = (b[:, 2] - b[:, 0] + extra) * (b[:, 3] - b[:, 1] + extra)
    keep, seen = [], []
    for i in np.argsort(-np.asarray(scores), kind="stable") if sort else range(len(b)):
        others = seen if all_better else keep
        w = np.clip(np.minimum(b[i, 2], b[others, 2]) - np.maximum(b[i, 0], b[others, 0]) + extra, 0, None)
        h = np.clip(np.minimum(b[i, 3], b[others, 3]) - np.maximum(b[i, 1], b[others, 1]) + extra, 0, None)
        iou = w * h / (area[i] + area[others] - w * h)
        if not ((iou > threshold) if strict else (iou >= threshold)).any():
            keep.append(int(i))
        seen.append(int(i))
    return np.asarray(keep, np.int64)


def _nms_cases(rng):
    """Random boxes (an exact tie and a chain among them), then the lesson's (loaded last)."""
    for i in range(N_RANDOM - 2):
        x0, y0 = rng.integers(0, 16, size=(2, 10))
        b = np.stack([x0, y0, x0 + rng.integers(1, 8, 10), y0 + rng.integers(1, 8, 10)], 1)
        yield f"random input {i}", (b.astype(np.float64), rng.random(10), rng.choice([0.3, 0.5]))
    tie = np.array([[0, 0, 10, 10], [0, 0, 10, 5], [20, 20, 30, 30]], np.float64)
    yield "random input: an IoU of exactly the threshold", (tie, np.array([0.9, 0.8, 0.7]), 0.5)
    chain = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [10, 0, 20, 10]], np.float64)
    yield "random input: a chain of three boxes", (chain, np.array([0.9, 0.8, 0.7]), 0.3)
    masks = union_demo_masks(lesson_scene("floor_clutter"))
    boxes = np.array([[xs.min(), ys.min(), xs.max(), ys.max()] for ys, xs in map(np.nonzero, masks)], np.float64)
    for t in (0.5, 0.7):
        yield f"the boxes of the lesson's masks from the labels, threshold {t}", (boxes, masks.sum((1, 2)) * 1.0, t)


@exercise("01.2")
def _check_box_nms(answer, rng) -> str:
    """01.2: greedy box NMS, as torchvision.ops.nms (SAM's automatic mask generator)."""
    mistakes = [
        ("visit the boxes by decreasing score (np.argsort(-scores)), and return the kept indices in "
         "that order", lambda b, s, t: np.sort(_nms_reference(b, s, t))),
        ("visit the boxes by decreasing score (np.argsort(-scores)), not in input order",
         partial(_nms_variant, sort=False)),
        ("a box is suppressed only when its IoU with a kept box is greater than the threshold; an equal "
         "IoU keeps it", partial(_nms_variant, strict=False)),
        ("the boxes are continuous (x0, y0, x1, y1) coordinates, torchvision's convention: a width is "
         "x1 - x0, with no + 1", partial(_nms_variant, plus_one=True)),
        ("compare each box with the boxes you kept only: a box that was suppressed suppresses nothing",
         partial(_nms_variant, all_better=True)),
    ]
    return diagnose(answer, _nms_cases(rng), _nms_reference, mistakes,
                    lambda got, want: close(np.reshape(got, -1), want))


def _released(depth, **change):
    return colorize_depth(depth, **{**RELEASED_COLORIZATION, **change})


def _released_by_hand(depth, valid_range=False, rounded=False):
    """The released colouring written out, with its range over the valid pixels only or its colours rounded."""
    values = np.where(depth > 0, 1.0 / (depth + 1e-6), 0.0)
    span = values[depth > 0] if valid_range else values
    colours = matplotlib.colormaps["inferno"](np.clip((values - span.min()) / (span.max() - span.min()), 0, 1))
    return (np.round(colours * 255) if rounded else colours * 255).astype(np.uint8)[..., :3]


@exercise("01.3")
def _check_released_colouring(answer, rng) -> str:
    """01.3: the released code's colouring: inferno on 1 / (depth + 1e-6), min-max over all pixels."""
    cases = [(f"random input {i}", (rng.uniform(300, 3000, (24, 32)) * (rng.random((24, 32)) > 0.1 * (i % 3)),))
             for i in range(N_RANDOM)]
    same = _shaped("an RGB image (H, W, 3)", problem=lambda got: "" if np.asarray(got).dtype == np.uint8 else
                   f"return uint8 colours, (cmap(x) * 255).astype(np.uint8), got dtype {np.asarray(got).dtype}")

    holes = "the released code min-max normalises over all pixels, the holes (value 0) included"
    mistakes = [
        ("the released code colours with 'inferno', not 'viridis'", partial(_released, colormap="viridis")),
        ("the released code colours the inverse depth 1 / (d + 1e-6) of the valid pixels, not d",
         partial(_released, inverse=False)),
        (holes, partial(_released_by_hand, valid_range=True)),
        (holes, partial(_released, holes_in_range=False)),
        ("the released code uses the plain min and max, not the 1-99 percentiles",
         partial(_released, percentiles=(1.0, 99.0))),
        ("truncate, do not round: (cmap(x) * 255).astype(np.uint8)", partial(_released_by_hand, rounded=True)),
    ]
    cases = _then(cases, lambda: [(f"the depth of the bundled scene {s.name}", (s.depth,)) for s in _scenes()])
    return diagnose(answer, cases, _released, mistakes, same)


# --------------------------------------------------------------------------- lesson 02

def _entropy_variant(attention, log=np.log2, axis=1, normalise=True):
    a = np.asarray(attention, np.float64)
    p = a / a.sum(axis=axis, keepdims=True) if normalise else a
    return -np.where(p > 0, p * log(p, where=p > 0, out=np.zeros_like(p)), 0.0).sum(axis=1)   # 0 log 0 = 0


@lru_cache(maxsize=None)
def _standin_run() -> tuple:
    """The stand-in pipeline and its descriptor's output on tabletop_stacked (lesson 02's data)."""
    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    return model, model.backends.descriptor.describe(lesson_scene("tabletop_stacked").rgb)


@exercise("02.2")
def _check_textbook_entropy(answer, rng) -> str:
    """02.2: Eq. (1) with 0 log 0 = 0 (no epsilon): entropy of each head in bits."""
    cases = []
    for i in range(N_RANDOM):
        a = rng.random((rng.integers(2, 7), rng.integers(5, 40))) * rng.uniform(0.1, 5.0)
        a[rng.random(a.shape) < 0.3] = 0.0
        a[0] = 0.0
        a[0, rng.integers(a.shape[1])] = 2.0                       # a one-hot head: entropy 0
        cases.append((f"random input {i}", (a,)))
    nan = "NaN in your entropies: 0 log 0 counts as 0, so leave out the zero probabilities (np.where, or p[p > 0])"
    same = _shaped("one entropy per head", problem=lambda got: np.isnan(np.asarray(got, np.float64)).any() and nan)

    mistakes = [
        ("Eq. (1) counts bits: use np.log2, not the natural log", partial(_entropy_variant, log=np.log)),
        ("normalise each head's row to sum to 1 first (P(a_i) in Eq. (1))", partial(_entropy_variant, normalise=False)),
        ("normalise over the patches of each head (axis=1), not over the heads (axis=0)",
         partial(_entropy_variant, axis=0)),
        ("this exercise is the textbook entropy: no epsilon, 0 log 0 = 0", attention_entropy),
    ]
    cases = _then(cases, lambda: [("the stand-in's attention on tabletop_stacked", (_standin_run()[1].attention,))])
    return diagnose(answer, cases, lambda a: attention_entropy(a, epsilon=0.0), mistakes, same)


def _pixel_variant(masks, s_cos, k, transposed=False, per_patch=False):
    out = np.full(len(masks), np.nan)
    for i, m in enumerate(masks):
        ys, xs = np.nonzero(m)
        r, c = (xs // k, ys // k) if transposed else (ys // k, xs // k)
        if ys.size:
            out[i] = s_cos.reshape(-1)[np.unique(r * s_cos.shape[1] + c)].mean() if per_patch else s_cos[r, c].mean()
    return out


def _score_cases(rng):
    """Random frames (square ones first), then the lesson's objects and S_cos (loaded last)."""
    for i in range(N_RANDOM):   # square frames first: there a transposed index runs (and is named)
        k, h = int(rng.integers(2, 6)), int(rng.integers(3, 7))
        w = h if i < N_RANDOM // 2 else int(rng.integers(3, 7))
        shape = (int(rng.integers((h - 1) * k + 1, h * k + 1)), int(rng.integers((w - 1) * k + 1, w * k + 1)))
        masks = _blobs(rng, 4, (shape[0], shape[0]) if h == w else shape)
        masks[3] = False if i % 4 == 0 else masks[3]
        yield f"random input {i}", (masks, rng.random((h, w)), k)
    (model, f), labels = _standin_run(), lesson_scene("tabletop_stacked").labels
    masks = np.stack([labels == v for v in np.unique(labels)])
    s_cos = model.background_scores(f, masks).similarity.reshape(f.grid_shape)
    yield "the stand-in's S_cos and the objects of tabletop_stacked", (masks, s_cos, f.patch_size)


@exercise("02.3")
def _check_pixel_scores(answer, rng) -> str:
    """02.3: the "pixel" reading of the mask score: mean of S_cos over the mask's pixels."""
    def right(masks, s_cos, k, assignment="pixel"):
        return mask_background_scores(masks, s_cos, s_cos.shape, k, assignment=assignment)

    mistakes = [
        ("an empty mask has no pixel to average: its score is NaN (not 0)",
         lambda m, s, k: np.nan_to_num(right(m, s, k), nan=0.0)),
        ("S_cos is indexed [row, column]: pixel (y, x) lies in patch [y // K, x // K], not [x // K, y // K]",
         partial(_pixel_variant, transposed=True)),
        ("average over the mask's pixels, not over the patches it touches: a patch the mask covers "
         "fully counts K * K times", partial(_pixel_variant, per_patch=True)),
        ("that is the released code's majority reading (patch_assignment='majority'); this exercise "
         "asks for the mean over the mask's pixels", lambda m, s, k: right(m, s, k, "majority")),
    ]
    # 1e-6: the package sums the coverage in float32
    return diagnose(answer, _score_cases(rng), right, mistakes, _shaped("one score per mask", 1e-6))


# --------------------------------------------------------------------------- lesson 03

def _random_clusters(rng) -> np.ndarray:
    """Points in 2-4 clusters of unequal size and spread (distinct points)."""
    parts = [rng.normal(rng.uniform(0, 50, 2), rng.uniform(1, 8), size=(rng.integers(3, 25), 2))
             for _ in range(rng.integers(2, 5))]
    return np.unique(np.round(np.concatenate(parts), 3), axis=0)


def _cost(points, medoids, power=1, reduce_axis=1, nearest=True, total=True):
    d = cdist(points, points[np.asarray(medoids)]) ** power
    per_point = d.min(axis=reduce_axis) if nearest else d.sum(axis=1)
    return float(per_point.sum() if total else per_point.mean())


def _object_cases():
    """Objects 1-4 of tabletop_stacked as (x, y) pixels with the rows the package's medoids are."""
    labels = lesson_scene("tabletop_stacked").labels
    for v in np.unique(labels[labels > 0])[:4]:
        pts = np.argwhere(labels == v)[:, ::-1].astype(np.float64)
        medoids = [int(np.flatnonzero((pts == m).all(axis=1))[0]) for m in kmedoids(pts, 3)]
        yield f"object {v} of tabletop_stacked and the package's medoids", (pts, np.array(medoids))


@exercise("03.2")
def _check_kmedoids_cost(answer, rng) -> str:
    """03.2: the K-Medoids objective: the total distance of the points to their nearest medoid."""
    cases = []
    for i in range(N_RANDOM):
        pts = _random_clusters(rng)
        cases.append((f"random input {i}", (pts, rng.choice(len(pts), int(rng.integers(2, 5)), replace=False))))
    mistakes = [
        ("K-Medoids adds up distances, not squared distances (that is the k-means objective)", partial(_cost, power=2)),
        ("every point counts its distance to its nearest medoid only: the min over the medoids",
         partial(_cost, nearest=False)),
        ("take the min over the medoids (axis=1 of the (n, k) distances): one distance per point",
         partial(_cost, reduce_axis=0)),
        ("the cost is the total over the points (sum), not the mean", partial(_cost, total=False)),
    ]
    return diagnose(answer, _then(cases, _object_cases), _cost, mistakes, _shaped("one number, the total cost"))


def _random_variant(mask, n, seed, yx=False, replace=False, sort=True, legacy=False):
    pixels = np.argwhere(mask) if yx else np.argwhere(mask)[:, ::-1]
    generator = np.random.RandomState(seed) if legacy else np.random.default_rng(seed)  # RandomState:
    pick = generator.choice(len(pixels), size=min(n, len(pixels)), replace=replace)  # what np.random.seed seeds
    return pixels[np.sort(pick) if sort else pick]


@exercise("03.3")
def _check_random_points(answer, rng) -> str:
    """03.3: Table V's "random" prompts: n distinct pixels of the mask, drawn with a seeded generator."""
    def lesson():
        labels = lesson_scene("tabletop_stacked").labels
        return [(f"object {v} of tabletop_stacked, seed {v}", (labels == v, 3, int(v)))
                for v in np.unique(labels[labels > 0])]

    cases = []
    for i in range(N_RANDOM - 1):
        mask = _blobs(rng, 1, (int(rng.integers(5, 30)), int(rng.integers(5, 30))))[0]
        cases.append((f"random input {i}", (mask, int(rng.integers(1, 6)), int(rng.integers(0, 1000)))))
    tiny = np.zeros((4, 4), bool)
    tiny[1, 2] = tiny[3, 0] = True
    cases.append(("random input: a mask of 2 pixels and n = 3", (tiny, 3, 0)))
    mistakes = [
        ("prompts are (x, y) pixel coordinates, as SAM takes them: the column first",
         partial(_random_variant, yx=True)),
        ("draw distinct pixels: rng.choice(..., replace=False)", partial(_random_variant, replace=True)),
        ("sort the drawn indices (np.sort) before taking the pixels, as the package does",
         partial(_random_variant, sort=False)),
        ("use the generator np.random.default_rng(seed), not the global np.random.seed / np.random.choice",
         partial(_random_variant, legacy=True)),
    ]

    def same(got, want):
        if np.ndim(got) != 2 or np.shape(got)[1:] != (2,):
            raise Hint(f"return the points as an (n, 2) array of (x, y); got shape {np.shape(got)}")
        return close(got, want)

    return diagnose(answer, _then(cases, lesson), lambda m, n, s: sample_point_prompts(m, n, "random", seed=s),
                    mistakes, same)
