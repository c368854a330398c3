"""Checkers of the coding exercises of lessons 00-03: the data, and stages 1-3 of the method.

Every checker runs the learner's function on the lesson's own data and on 20 seeded random
inputs, and compares it with the package. When they differ it replays the mistakes that
learners really make (each written out below as a wrong variant of the answer) and names the
one that reproduces the learner's output; otherwise the hint says where the two differ.

The lesson's data is the lesson's default scene (``bundled`` scenes, stand-in descriptor for
lesson 02), loaded once per process.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.spatial.distance import cdist

from ..algorithms.background import (attention_entropy, background_similarity, cls_softmax_attention, entropy_weights,
                                     mask_background_scores)
from ..algorithms.depth_colormap import RELEASED_COLORIZATION, colorize_depth
from ..algorithms.prompts import kmedoids, sample_point_prompts
from ..config import PipelineConfig
from ..pipeline import resolve_backends
from ..scenes.datasets import ocid_instance_labels
from ..scenes.scene import relabel_consecutive
from ..scenes.datasets import load_scenes
from .checking import Hint, exercise
from .experiments import union_demo_masks

#: How many fresh random inputs every checker tries after the lesson's data.
N_RANDOM = 20


# --------------------------------------------------------------------------- shared machinery

def _copy(args: tuple) -> tuple:
    return tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)


def _matches(same, got, wrong, args) -> bool:
    try:
        return bool(same(got, wrong(*args)))
    except Exception:  # a mistake that cannot run on this input (or gives another shape) is not it
        return False


def _run_cases(answer, cases, reference, mistakes, same, what) -> str:
    """Compare ``answer(*args)`` with ``reference(*args)`` on every case; raise the best hint.

    A mistake is named when its wrong variant reproduces the learner's output on every case where
    the learner differs from the package (the first such mistake in ``mistakes``).
    """
    n_lesson, failures = 0, []
    for label, args in cases:
        n_lesson += not label.startswith("random")
        try:
            got = answer(*_copy(args))
        except Exception:
            if failures:        # a later input breaks the code: judge by the differences so far
                break
            raise
        if got is None:
            raise Hint("your function returned None: fill in the stub and return the result")
        if same(got, reference(*args)):
            continue
        failures.append((label, {k for k, (_, wrong) in enumerate(mistakes) if _matches(same, got, wrong, args)}))
    if failures:
        common = set.intersection(*(found for _, found in failures))
        if common:
            raise Hint(mistakes[min(common)][0])
        raise Hint(f"on {failures[0][0]} your result differs from the package's ({what})")
    return f"on the lesson's data ({n_lesson} case{'s' * (n_lesson != 1)}) and {N_RANDOM} random inputs"


def _random_then(random_cases: list, lesson):
    """The random cases, then those ``lesson()`` builds: the lesson's data is loaded only when the
    answer has got that far (an untouched stub fails at once)."""
    yield from random_cases
    yield from lesson()


def _arrays_equal(got, want) -> bool:
    got = np.asarray(got)
    return got.shape == np.shape(want) and np.array_equal(got, want)


def _close(got, want, tol: float = 1e-9) -> bool:
    try:
        got = np.asarray(got, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return got.shape == np.shape(want) and np.allclose(got, want, rtol=tol, atol=tol, equal_nan=True)


def _shape_hint(got, want_shape: tuple, meaning: str) -> None:
    shape = np.shape(got)
    if shape != tuple(want_shape):
        raise Hint(f"expected {meaning}, shape {tuple(want_shape)}; got shape {shape}")


@lru_cache(maxsize=None)
def _scenes() -> tuple:
    return tuple(load_scenes("bundled"))


def _scene(name: str):
    return next(s for s in _scenes() if s.name == name)


@lru_cache(maxsize=None)
def _standin_features(name: str = "tabletop_stacked"):
    """The stand-in descriptor's output on a bundled scene (lesson 02's data)."""
    backends = resolve_backends(PipelineConfig(backend="standin"), verbose=False)
    return backends.descriptor.describe(_scene(name).rgb)


def _blobs(rng, n_masks: int, shape: tuple[int, int]) -> np.ndarray:
    """Random rectangles (some overlapping) as a mask stack."""
    masks = np.zeros((n_masks,) + tuple(shape), bool)
    for m in masks:
        y0, x0 = rng.integers(0, shape[0]), rng.integers(0, shape[1])
        m[y0:y0 + rng.integers(1, shape[0]), x0:x0 + rng.integers(1, shape[1])] = True
    return masks


# --------------------------------------------------------------------------- lesson 00

def _objects_and_holes(labels, depth):
    return len(np.unique(labels[labels > 0])), 100.0 * float(np.mean(depth == 0))


def _same_objects_and_holes(got, want) -> bool:
    try:
        objects, holes = got
        return int(objects) == objects and int(objects) == want[0] and math.isclose(
            float(holes), want[1], rel_tol=1e-9, abs_tol=1e-9)
    except (TypeError, ValueError):
        return False


@exercise("00.2")
def _check_objects_and_holes(answer) -> str:
    """00.2: (number of objects, holes %) from a label map and a depth image."""
    cases = []
    rng = np.random.default_rng(2002)
    for i in range(N_RANDOM):
        ids = rng.choice(np.arange(1, 30), size=rng.integers(1, 6), replace=False)
        labels = rng.choice(np.append(ids, 0), size=(12, 16))
        depth = rng.uniform(400, 2500, size=(12, 16)) * (rng.random((12, 16)) > 0.2)
        cases.append((f"random input {i}", (labels, depth)))
    mistakes = [
        ("label 0 is 'not an object': count only the distinct labels > 0",
         lambda lab, d: (len(np.unique(lab)), 100.0 * np.mean(d == 0))),
        ("the labels are not always 1..K without gaps: count the distinct labels > 0 "
         "(np.unique), not the largest one", lambda lab, d: (int(lab.max()), 100.0 * np.mean(d == 0))),
        ("'holes %' is a percentage: multiply the fraction of holes by 100",
         lambda lab, d: (len(np.unique(lab[lab > 0])), float(np.mean(d == 0)))),
        ("a hole is a pixel of depth 0 (no measurement), not a NaN",
         lambda lab, d: (len(np.unique(lab[lab > 0])), 100.0 * np.mean(np.isnan(d)))),
    ]
    lesson = _random_then(cases, lambda: [(f"the bundled scene {s.name}", (s.labels, s.depth)) for s in _scenes()])
    return _run_cases(answer, lesson, _objects_and_holes, mistakes, _same_objects_and_holes,
                      "objects, holes %")


def _ocid_reference(raw, sequence):
    return relabel_consecutive(ocid_instance_labels(raw, sequence))


def _by_appearance(raw, sequence):
    kept = ocid_instance_labels(raw, sequence)
    first = [v for v in dict.fromkeys(kept.ravel().tolist()) if v > 0]
    out = np.zeros_like(kept)
    for new, old in enumerate(first, start=1):
        out[kept == old] = new
    return out


@exercise("00.3")
def _check_ocid_labels(answer) -> str:
    """00.3: OCID raw labels of a floor or table sequence -> instance labels 1..K."""
    demo = np.array([[0, 1, 1, 2, 2, 2], [1, 1, 3, 3, 2, 5], [1, 1, 3, 3, 2, 5]], np.int32)
    cases = [(f"the lesson's 3 x 6 picture, {seq} sequence", (demo, seq)) for seq in ("floor", "table")]
    rng = np.random.default_rng(2003)
    for i in range(N_RANDOM):
        objects = rng.choice(np.arange(3, 12), size=3, replace=False)
        raw = rng.choice(np.concatenate([[0, 1, 2], objects]), size=(6, 8)).astype(np.int32)
        cases.append((f"random input {i}", (raw, ("floor", "table")[i % 2])))
    cases[-1] = ("random input: objects only, no background", (rng.choice([4, 9, 7], size=(3, 4)), "table"))
    mistakes = [
        ("in a table sequence label 2 is the table: set 0, 1 and 2 to 0 there (only 0 and 1 in a "
         "floor sequence)", lambda raw, seq: _ocid_reference(raw, "floor")),
        ("in a floor sequence label 2 is an object: only 0 and 1 become 0 there",
         lambda raw, seq: _ocid_reference(raw, "table")),
        ("renumber the objects that remain to 1..K (here they keep their raw labels)",
         lambda raw, seq: ocid_instance_labels(raw, seq)),
        ("subtracting a constant leaves gaps between the object labels: renumber the distinct "
         "remaining labels 1..K in increasing order (np.unique with return_inverse)",
         lambda raw, seq: np.clip(raw - (2 if seq == "floor" else 3) + 1, 0, None)
         * (ocid_instance_labels(raw, seq) > 0)),
        ("number the objects in increasing order of their raw label, not in the order they "
         "appear in the image", _by_appearance),
        ("keep 0 for the background yourself: when no pixel is background, the first value of "
         "np.unique is an object's", lambda raw, seq: np.unique(ocid_instance_labels(raw, seq),
                                                                return_inverse=True)[1].reshape(raw.shape)),
    ]
    return _run_cases(answer, cases, _ocid_reference, mistakes, _arrays_equal, "instance labels")


# --------------------------------------------------------------------------- lesson 01

def _nms_reference(boxes, scores, threshold):
    import torch
    from torchvision.ops import nms
    keep = nms(torch.as_tensor(boxes, dtype=torch.float64), torch.as_tensor(scores, dtype=torch.float64),
               float(threshold))
    return keep.numpy().astype(np.int64)


def _nms_variant(boxes, scores, threshold, plus_one=False, strict=True, all_better=False, sort=True):
    """Greedy NMS with one of the usual mistakes switched on."""
    b = np.asarray(boxes, np.float64)
    extra = 1.0 if plus_one else 0.0
    area = (b[:, 2] - b[:, 0] + extra) * (b[:, 3] - b[:, 1] + extra)
    order = np.argsort(-np.asarray(scores), kind="stable") if sort else np.arange(len(b))
    keep, seen = [], []
    for i in order:
        others = seen if all_better else keep
        w = np.clip(np.minimum(b[i, 2], b[others, 2]) - np.maximum(b[i, 0], b[others, 0]) + extra, 0, None)
        h = np.clip(np.minimum(b[i, 3], b[others, 3]) - np.maximum(b[i, 1], b[others, 1]) + extra, 0, None)
        iou = w * h / (area[i] + area[others] - w * h)
        suppressed = (iou > threshold).any() if strict else (iou >= threshold).any()
        if not suppressed:
            keep.append(int(i))
        seen.append(int(i))
    return np.asarray(keep, np.int64)


def _mask_boxes(masks) -> np.ndarray:
    boxes = []
    for m in masks:
        ys, xs = np.nonzero(m)
        boxes.append([xs.min(), ys.min(), xs.max(), ys.max()])
    return np.asarray(boxes, np.float64)


def _nms_cases():
    """Random boxes (an exact tie and a chain among them), then the lesson's (loaded last)."""
    cases = []
    tie = np.array([[0, 0, 10, 10], [0, 0, 10, 5], [20, 20, 30, 30]], np.float64)
    chain = np.array([[0, 0, 10, 10], [5, 0, 15, 10], [10, 0, 20, 10]], np.float64)
    rng = np.random.default_rng(2012)
    for i in range(N_RANDOM - 2):
        x0, y0 = rng.integers(0, 16, size=(2, 10))
        b = np.stack([x0, y0, x0 + rng.integers(1, 8, 10), y0 + rng.integers(1, 8, 10)], 1)
        cases.append((f"random input {i}", (b.astype(np.float64), rng.random(10), rng.choice([0.3, 0.5]))))
    cases.append(("random input: an IoU of exactly the threshold", (tie, np.array([0.9, 0.8, 0.7]), 0.5)))
    cases.append(("random input: a chain of three boxes", (chain, np.array([0.9, 0.8, 0.7]), 0.3)))
    yield from cases
    masks = union_demo_masks(_scene("floor_clutter"))
    boxes, scores = _mask_boxes(masks), masks.sum(axis=(1, 2)).astype(np.float64)
    for t in (0.5, 0.7):
        yield f"the boxes of the lesson's masks from the labels, threshold {t}", (boxes, scores, t)


@exercise("01.2")
def _check_box_nms(answer) -> str:
    """01.2: greedy box NMS, as torchvision.ops.nms (SAM's automatic mask generator)."""
    mistakes = [
        ("visit the boxes by decreasing score (np.argsort(-scores)), and return the kept indices in "
         "that order", lambda b, s, t: np.sort(_nms_reference(b, s, t))),
        ("visit the boxes by decreasing score (np.argsort(-scores)), not in input order",
         lambda b, s, t: _nms_variant(b, s, t, sort=False)),
        ("a box is suppressed only when its IoU with a kept box is greater than the threshold; an equal "
         "IoU keeps it", lambda b, s, t: _nms_variant(b, s, t, strict=False)),
        ("the boxes are continuous (x0, y0, x1, y1) coordinates, torchvision's convention: a width is "
         "x1 - x0, with no + 1", lambda b, s, t: _nms_variant(b, s, t, plus_one=True)),
        ("compare each box with the boxes you kept only: a box that was suppressed suppresses nothing",
         lambda b, s, t: _nms_variant(b, s, t, all_better=True)),
    ]
    return _run_cases(answer, _nms_cases(), _nms_reference, mistakes,
                      lambda got, want: _arrays_equal(np.asarray(got, np.int64).reshape(-1), want)
                      and len(np.asarray(got).reshape(-1)) == len(want), "kept box indices")


def _released(depth, **change):
    return colorize_depth(depth, **{**RELEASED_COLORIZATION, **change})


def _released_rounded(depth):
    import matplotlib
    values = np.where(depth > 0, 1.0 / (depth + 1e-6), 0.0)
    x = (values - values.min()) / (values.max() - values.min())
    return np.round(matplotlib.colormaps["inferno"](x) * 255).astype(np.uint8)[..., :3]


def _valid_range_only(depth):
    import matplotlib
    valid = depth > 0
    values = np.where(valid, 1.0 / (depth + 1e-6), 0.0)
    low, high = values[valid].min(), values[valid].max()
    x = np.clip((values - low) / (high - low), 0, 1)
    return matplotlib.colormaps["inferno"](x, bytes=True)[..., :3]


@exercise("01.3")
def _check_released_colouring(answer) -> str:
    """01.3: the released code's colouring: inferno on 1 / (depth + 1e-6), min-max over all pixels."""
    cases = []
    rng = np.random.default_rng(2013)
    for i in range(N_RANDOM):
        depth = rng.uniform(300, 3000, size=(24, 32)) * (rng.random((24, 32)) > 0.1 * (i % 3))
        cases.append((f"random input {i}", (depth,)))

    def same(got, want):
        got = np.asarray(got)
        _shape_hint(got, want.shape, "an RGB image (H, W, 3)")
        if got.dtype != np.uint8:
            raise Hint(f"return uint8 colours, (cmap(x) * 255).astype(np.uint8), got dtype {got.dtype}")
        return np.array_equal(got, want)

    mistakes = [
        ("the released code colours with 'inferno', not 'viridis'", lambda d: _released(d, colormap="viridis")),
        ("the released code colours the inverse depth 1 / (d + 1e-6) of the valid pixels, not d",
         lambda d: _released(d, inverse=False)),
        ("the released code min-max normalises over all pixels, the holes (value 0) included",
         _valid_range_only),
        ("the released code min-max normalises over all pixels, the holes (value 0) included",
         lambda d: _released(d, holes_in_range=False)),
        ("the released code uses the plain min and max, not the 1-99 percentiles",
         lambda d: _released(d, percentiles=(1.0, 99.0))),
        ("truncate, do not round: (cmap(x) * 255).astype(np.uint8)", _released_rounded),
    ]
    cases = _random_then(cases, lambda: [(f"the depth of the bundled scene {s.name}", (s.depth,)) for s in _scenes()])
    return _run_cases(answer, cases, _released, mistakes, same, "RGB colours")


# --------------------------------------------------------------------------- lesson 02

def _textbook_entropy(attention):
    return attention_entropy(attention, epsilon=0.0)


def _entropy_variant(attention, log=np.log2, axis=1, normalise=True):
    a = np.asarray(attention, np.float64)
    p = a / a.sum(axis=axis, keepdims=True) if normalise else a
    terms = np.zeros_like(p)
    np.multiply(p, log(p, where=p > 0, out=np.zeros_like(p)), out=terms, where=p > 0)
    return -terms.sum(axis=1)


@exercise("02.2")
def _check_textbook_entropy(answer) -> str:
    """02.2: Eq. (1) with 0 log 0 = 0 (no epsilon): entropy of each head in bits."""
    cases = []
    rng = np.random.default_rng(2022)
    for i in range(N_RANDOM):
        a = rng.random((rng.integers(2, 7), rng.integers(5, 40))) * rng.uniform(0.1, 5.0)
        a[rng.random(a.shape) < 0.3] = 0.0
        a[0] = 0.0
        a[0, rng.integers(a.shape[1])] = 2.0                       # a one-hot head: entropy 0
        cases.append((f"random input {i}", (a,)))

    def same(got, want):
        got = np.asarray(got, dtype=np.float64)
        _shape_hint(got, want.shape, "one entropy per head")
        if np.isnan(got).any():
            raise Hint("NaN in your entropies: 0 log 0 counts as 0, so leave out the zero probabilities "
                       "(np.where, or p[p > 0])")
        return _close(got, want)

    mistakes = [
        ("Eq. (1) counts bits: use np.log2, not the natural log", lambda a: _entropy_variant(a, log=np.log)),
        ("normalise each head's row to sum to 1 first (P(a_i) in Eq. (1))",
         lambda a: _entropy_variant(a, normalise=False)),
        ("normalise over the patches of each head (axis=1), not over the heads (axis=0)",
         lambda a: _entropy_variant(a, axis=0)),
        ("this exercise is the textbook entropy: no epsilon, 0 log 0 = 0",
         lambda a: attention_entropy(a)),
    ]
    cases = _random_then(cases, lambda: [("the stand-in's attention on tabletop_stacked",
                                          (_standin_features().attention,))])
    return _run_cases(answer, cases, _textbook_entropy, mistakes, same, "entropies in bits, to 1e-9")


def _pixel_scores(masks, s_cos, k):
    return mask_background_scores(masks, s_cos, s_cos.shape, k, assignment="pixel")


def _pixel_variant(masks, s_cos, k, index=lambda y, x, k: (y // k, x // k), per_patch=False):
    out = np.full(len(masks), np.nan)
    for i, m in enumerate(masks):
        ys, xs = np.nonzero(m)
        if ys.size:
            r, c = index(ys, xs, k)
            values = s_cos[r, c]
            out[i] = values.mean() if not per_patch else s_cos.reshape(-1)[np.unique(r * s_cos.shape[1] + c)].mean()
    return out


def _score_cases():
    """Random frames (square ones first), then the lesson's objects and S_cos (loaded last)."""
    cases = []
    rng = np.random.default_rng(2023)
    for i in range(N_RANDOM):   # square frames first: there a transposed index runs (and is named)
        k, h = int(rng.integers(2, 6)), int(rng.integers(3, 7))
        w = h if i < N_RANDOM // 2 else int(rng.integers(3, 7))
        shape = (int(rng.integers((h - 1) * k + 1, h * k + 1)), int(rng.integers((w - 1) * k + 1, w * k + 1)))
        masks = _blobs(rng, 4, (shape[0], shape[0]) if h == w else shape)
        masks[3] = False if i % 4 == 0 else masks[3]
        cases.append((f"random input {i}", (masks, rng.random((h, w)), k)))
    yield from cases
    f = _standin_features()
    a = cls_softmax_attention(f.attention, f.attention_mass)
    weights = entropy_weights(a)
    s_cos = background_similarity(f.keys, weights, int(np.argmin(weights @ a))).reshape(f.grid_shape)
    labels = _scene("tabletop_stacked").labels
    objects = np.stack([labels == v for v in np.unique(labels)])
    yield "the stand-in's S_cos and the objects of tabletop_stacked", (objects, s_cos, f.patch_size)


@exercise("02.3")
def _check_pixel_scores(answer) -> str:
    """02.3: the "pixel" reading of the mask score: mean of S_cos over the mask's pixels."""
    def same(got, want):
        _shape_hint(got, want.shape, "one score per mask")
        return _close(got, want, 1e-6)

    mistakes = [
        ("an empty mask has no pixel to average: its score is NaN (not 0)",
         lambda m, s, k: np.nan_to_num(_pixel_scores(m, s, k), nan=0.0)),
        ("S_cos is indexed [row, column]: pixel (y, x) lies in patch [y // K, x // K], not [x // K, y // K]",
         lambda m, s, k: _pixel_variant(m, s, k, index=lambda y, x, k: (x // k, y // k))),
        ("average over the mask's pixels, not over the patches it touches: a patch the mask covers "
         "fully counts K * K times", lambda m, s, k: _pixel_variant(m, s, k, per_patch=True)),
        ("that is the released code's majority reading (patch_assignment='majority'); this exercise "
         "asks for the mean over the mask's pixels",
         lambda m, s, k: mask_background_scores(m, s, s.shape, k, assignment="majority")),
    ]
    return _run_cases(answer, _score_cases(), _pixel_scores, mistakes, same,
                      "scores, to 1e-6: the package sums the coverage in float32")


# --------------------------------------------------------------------------- lesson 03

@lru_cache(maxsize=None)
def _object_pixels(name: str = "tabletop_stacked", max_points: int = 1500) -> tuple:
    """(x, y) pixels of each object of the scene, subsampled as the package does (seed 0)."""
    labels = _scene(name).labels
    out = []
    for v in np.unique(labels[labels > 0]):
        ys, xs = np.nonzero(labels == v)
        pts = np.stack([xs, ys], 1).astype(np.float64)
        if len(pts) > max_points:
            rng = np.random.default_rng(0)
            pts = pts[np.sort(rng.choice(len(pts), size=max_points, replace=False))]
        out.append(pts)
    return tuple(out)


def _random_clusters(rng) -> np.ndarray:
    """Points in 2-4 clusters of unequal size and spread (distinct points)."""
    parts = [rng.normal(rng.uniform(0, 50, 2), rng.uniform(1, 8), size=(rng.integers(3, 25), 2))
             for _ in range(rng.integers(2, 5))]
    return np.unique(np.round(np.concatenate(parts), 3), axis=0)


def _cost(points, medoids, power=1, reduce_axis=1, nearest=True, total=True):
    d = cdist(points, points[np.asarray(medoids)]) ** power
    per_point = d.min(axis=reduce_axis) if nearest else d.sum(axis=1)
    return float(per_point.sum() if total else per_point.mean())


def _medoid_indices(points, medoids_xy) -> np.ndarray:
    """The rows of ``points`` that the package's medoids are."""
    return np.array([int(np.flatnonzero((points == m).all(axis=1))[0]) for m in medoids_xy])


@exercise("03.2")
def _check_kmedoids_cost(answer) -> str:
    """03.2: the K-Medoids objective: the total distance of the points to their nearest medoid."""
    def lesson():
        return [(f"object {i + 1} of tabletop_stacked and the package's medoids",
                 (pts, _medoid_indices(pts, kmedoids(pts, 3, max_points=None))))
                for i, pts in enumerate(_object_pixels()[:4])]

    cases = []
    rng = np.random.default_rng(2032)
    for i in range(N_RANDOM):
        pts = _random_clusters(rng)
        cases.append((f"random input {i}", (pts, rng.choice(len(pts), int(rng.integers(2, 5)), replace=False))))
    mistakes = [
        ("K-Medoids adds up distances, not squared distances (that is the k-means objective)",
         lambda x, m: _cost(x, m, power=2)),
        ("every point counts its distance to its nearest medoid only: the min over the medoids",
         lambda x, m: _cost(x, m, nearest=False)),
        ("take the min over the medoids (axis=1 of the (n, k) distances): one distance per point",
         lambda x, m: _cost(x, m, reduce_axis=0)),
        ("the cost is the total over the points (sum), not the mean", lambda x, m: _cost(x, m, total=False)),
    ]

    def same(got, want):
        if np.ndim(got) != 0:
            raise Hint(f"return one number, the total cost; got an array of shape {np.shape(got)}")
        return _close(float(got), want)

    return _run_cases(answer, _random_then(cases, lesson), _cost, mistakes, same, "the cost, to 1e-9")


def _random_reference(mask, n, seed):
    return sample_point_prompts(mask, n, "random", seed=seed)


def _random_variant(mask, n, seed, yx=False, replace=False, sort=True, legacy=False):
    ys, xs = np.nonzero(mask)
    pixels = np.stack([ys, xs] if yx else [xs, ys], axis=1)
    size = min(n, len(pixels))
    generator = np.random.RandomState(seed) if legacy else np.random.default_rng(seed)  # RandomState:
    pick = generator.choice(len(pixels), size=size, replace=replace)  # what np.random.seed seeds
    return pixels[np.sort(pick) if sort else pick]


@exercise("03.3")
def _check_random_points(answer) -> str:
    """03.3: Table V's "random" prompts: n distinct pixels of the mask, drawn with a seeded generator."""
    def lesson():
        labels = _scene("tabletop_stacked").labels
        return [(f"object {v} of tabletop_stacked, seed {v}", (labels == v, 3, int(v)))
                for v in np.unique(labels[labels > 0])]

    cases = []
    rng = np.random.default_rng(2033)
    for i in range(N_RANDOM - 1):
        mask = _blobs(rng, 1, (int(rng.integers(5, 30)), int(rng.integers(5, 30))))[0]
        cases.append((f"random input {i}", (mask, int(rng.integers(1, 6)), int(rng.integers(0, 1000)))))
    tiny = np.zeros((4, 4), bool)
    tiny[1, 2] = tiny[3, 0] = True
    cases.append(("random input: a mask of 2 pixels and n = 3", (tiny, 3, 0)))
    mistakes = [
        ("prompts are (x, y) pixel coordinates, as SAM takes them: the column first",
         lambda m, n, s: _random_variant(m, n, s, yx=True)),
        ("draw distinct pixels: rng.choice(..., replace=False)",
         lambda m, n, s: _random_variant(m, n, s, replace=True)),
        ("sort the drawn indices (np.sort) before taking the pixels, as the package does",
         lambda m, n, s: _random_variant(m, n, s, sort=False)),
        ("use the generator np.random.default_rng(seed), not the global np.random.seed / np.random.choice",
         lambda m, n, s: _random_variant(m, n, s, legacy=True)),
    ]

    def same(got, want):
        got = np.asarray(got)
        if got.ndim != 2 or got.shape[1:] != (2,):
            raise Hint(f"return the points as an (n, 2) array of (x, y); got shape {got.shape}")
        return _arrays_equal(got.astype(np.int64), want)

    return _run_cases(answer, _random_then(cases, lesson), _random_reference, mistakes, same, "the drawn pixels")
