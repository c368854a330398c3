"""The UOIS evaluation protocol: overlap and boundary precision / recall / F, and F@.75.

This is the protocol of the paper's Sec. IV-B ("Following Dave et al. ..."), as
implemented by the UOIS-Net evaluation code (Xie et al., ``multilabel_metrics``):

* label 0 is "not an object"; every other label of a label map is one object;
* every (ground-truth object, predicted object) pair gets the overlap F-measure, and the
  objects are matched one-to-one by the Hungarian method maximising the total F
  (``min(n_gt, n_pred)`` pairs, pairs with F = 0 included, as the standard code keeps them);
* overlap P/R/F: the Sec. IV-B equation
  ``P = sum_i |p_i & g(p_i)| / sum_i |p_i|``, ``R = sum_i |p_i & g(p_i)| / sum_j |g_j|``,
  ``F = 2PR / (P + R)``;
* boundary P/R/F: the same sums over one-pixel outer-contour boundary maps, a boundary pixel
  of one side counting as matched where it lies within ``ceil(0.003 * image diagonal)`` pixels
  (a disk) of the matched object's boundary on the other side;
* F@.75: the fraction of ground-truth objects whose matched prediction has overlap F > 0.75;
* edge cases (no prediction, no ground truth, neither) give the standard code's values.

The figures agree with the standard code to floating-point rounding; the one known difference
is the choice between equally good assignments (ties, e.g. among F = 0 pairs), which the
standard code breaks with its own Munkres solver and this module with
``scipy.optimize.linear_sum_assignment``: overlap figures and F@.75 never depend on it, but
boundary figures can move by a few thousandths where an F = 0 pair's objects touch.

Computation is organised for speed rather than transcribed pair by pair: all pairwise
intersections come from one joint histogram, boundaries are traced once per object inside its
bounding box, and boundary matches are counted only for the matched pairs.
"""
from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import NamedTuple

import cv2
import numpy as np
from scipy import ndimage
from scipy.optimize import linear_sum_assignment
from skimage.morphology import disk

from .validation import as_label_map

#: The seven figures of the paper's tables, in table order (values in [0, 1]).
METRIC_KEYS = ("overlap_precision", "overlap_recall", "overlap_f", "boundary_precision", "boundary_recall",
               "boundary_f", "f_at_075")
#: Everything ``evaluate_frame`` returns: the metrics plus the object counts.
RESULT_KEYS = METRIC_KEYS + ("n_pred", "n_gt")

#: Overlap F a matched prediction must exceed to count for F@.75.
F_THRESHOLD = 0.75
#: Boundary tolerance as a fraction of the image diagonal (DAVIS / UOIS ``bound_th``).
BOUNDARY_FRACTION = 0.003


# --------------------------------------------------------------------------------------
# Labels and overlap
# --------------------------------------------------------------------------------------

def compact_labels(label_map: np.ndarray) -> tuple[np.ndarray, int]:
    """Relabel objects as ``1..K`` (int32) by ascending id, 0 staying 0.

    The order matches ``np.unique``, so the pairwise matrices are laid out as in the standard
    code (rows: ground-truth objects, columns: predicted objects, both by ascending id). The
    kit's one renumbering: :func:`zisvfm_lite.scenes.relabel_consecutive` is its map alone.

    Parameters
    ----------
    label_map : numpy.ndarray of int, shape (H, W)
        Instance labels, non-negative (0 = not an object).

    Returns
    -------
    labels : numpy.ndarray of int32, shape (H, W)
        The renumbered map.
    count : int
        K, the number of objects.
    """
    top = int(label_map.max())
    if top <= 4 * label_map.size + 1024:
        # Small ids (the usual case): a bincount lookup table is O(N), unlike np.unique's sort.
        present = np.bincount(label_map.ravel(), minlength=top + 1) > 0
        present[0] = False
        return np.cumsum(present).astype(np.int32)[label_map], int(present.sum())
    ids, inverse = np.unique(label_map, return_inverse=True)
    shift = int(ids[0] != 0)                       # 0 (not an object) keeps label 0
    return (inverse.reshape(label_map.shape) + shift).astype(np.int32), len(ids) - 1 + shift


def f_measure(precision, recall):
    """Harmonic mean ``F = 2PR / (P + R)`` of the paper's Sec. IV-B equation, 0 where P = R = 0.

    Works elementwise on arrays; the formula is evaluated in this exact form (not as
    ``2 tp / (|p| + |g|)``) so that values equal the standard code's bit for bit, which matters
    for the strict ``F > 0.75`` test of F@.75.

    Parameters
    ----------
    precision : float or array_like
        P, in [0, 1].
    recall : float or array_like
        R, in [0, 1]; broadcast against ``precision``.

    Returns
    -------
    float or numpy.ndarray of float64
        F; a float when both inputs are scalars, else an array of the broadcast shape.
    """
    precision = np.asarray(precision, dtype=np.float64)
    recall = np.asarray(recall, dtype=np.float64)
    total = precision + recall
    out = np.zeros(np.broadcast(precision, recall).shape)
    np.divide(2.0 * precision * recall, total, out=out, where=total > 0)
    return out if out.ndim else float(out)


def pairwise_overlap(pred_compact: np.ndarray, n_pred: int, gt_compact: np.ndarray, n_gt: int):
    """Pairwise intersections and object areas from one joint histogram.

    Returns ``(tp, pred_area, gt_area)`` with ``tp[j, i] = |g_j & p_i|`` of shape
    ``(n_gt, n_pred)``: the ``|p_i & g(p_i)|``, ``|p_i|`` and ``|g_j|`` terms of the Sec. IV-B
    equation, for every pair at once (one ``np.bincount`` over ``pred * (n_gt + 1) + gt``).

    Parameters
    ----------
    pred_compact : numpy.ndarray of int32, shape (H, W)
        The prediction relabelled ``0..n_pred`` (0 = not an object).
    n_pred : int
        The number of predicted objects.
    gt_compact : numpy.ndarray of int32, shape (H, W)
        The ground truth relabelled ``0..n_gt``.
    n_gt : int
        The number of ground-truth objects.

    Returns
    -------
    tp : numpy.ndarray of int64, shape (n_gt, n_pred)
        ``tp[j, i] = |g_j & p_i|``.
    pred_area : numpy.ndarray of int64, shape (n_pred,)
        ``|p_i|``.
    gt_area : numpy.ndarray of int64, shape (n_gt,)
        ``|g_j|``.
    """
    # int64: the joint code of two int32 maps can pass 2**31
    joint = np.bincount((pred_compact.astype(np.int64) * (n_gt + 1) + gt_compact).ravel(),
                        minlength=(n_pred + 1) * (n_gt + 1)).reshape(n_pred + 1, n_gt + 1)
    tp = joint[1:, 1:].T
    return tp, joint[1:, :].sum(axis=1), joint[:, 1:].sum(axis=0)


def pairwise_f_measure(tp: np.ndarray, pred_area: np.ndarray, gt_area: np.ndarray) -> np.ndarray:
    """Overlap F-measure of every (ground truth j, prediction i) pair: the matching score.

    Per pair, ``P = |p_i & g_j| / |p_i|`` and ``R = |p_i & g_j| / |g_j|`` (Sec. IV-B), combined
    by :func:`f_measure`; disjoint pairs get 0.

    Parameters
    ----------
    tp : numpy.ndarray, shape (n_gt, n_pred)
        The pairwise intersections (:func:`pairwise_overlap`).
    pred_area : numpy.ndarray, shape (n_pred,)
        The predicted objects' areas (all > 0).
    gt_area : numpy.ndarray, shape (n_gt,)
        The ground-truth objects' areas (all > 0).

    Returns
    -------
    numpy.ndarray of float64, shape (n_gt, n_pred)
        The F-measure of every pair.
    """
    tp = tp.astype(np.float64)
    return f_measure(tp / pred_area[None, :], tp / gt_area[:, None])


def match_objects(f_matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Hungarian matching maximising the total pairwise F (Sec. IV-B, after Dave et al.).

    Pairs with F = 0 are kept, as in the standard code.

    Parameters
    ----------
    f_matrix : numpy.ndarray, shape (n_gt, n_pred)
        The pairwise F-measures (:func:`pairwise_f_measure`).

    Returns
    -------
    gt_index : numpy.ndarray of int, shape (min(n_gt, n_pred),)
        The ground-truth object (row) of every matched pair.
    pred_index : numpy.ndarray of int, shape (min(n_gt, n_pred),)
        The predicted object (column) of every matched pair.
    """
    return linear_sum_assignment(f_matrix, maximize=True)


def overlap_prf(tp: np.ndarray, gt_index, pred_index, pred_total: int, gt_total: int):
    """Overlap P, R, F of the paper's Sec. IV-B equation over the matched pairs.

    Parameters
    ----------
    tp : numpy.ndarray, shape (n_gt, n_pred)
        The pairwise intersections (:func:`pairwise_overlap`).
    gt_index : array_like of int
        The ground-truth side of the matched pairs (:func:`match_objects`).
    pred_index : array_like of int
        The prediction side of the matched pairs.
    pred_total : int
        ``sum_i |p_i|``, the predicted object pixel count (> 0).
    gt_total : int
        ``sum_j |g_j|``, the ground-truth object pixel count (> 0).

    Returns
    -------
    precision, recall, f : float
        Overlap P, R and F.
    """
    hits = float(tp[gt_index, pred_index].astype(np.float64).sum())
    precision = hits / pred_total
    recall = hits / gt_total
    return precision, recall, f_measure(precision, recall)


def f_at_threshold(f_matrix: np.ndarray, gt_index, pred_index, n_gt: int,
                   threshold: float = F_THRESHOLD) -> float:
    """F@.75 (Sec. IV-B): fraction of ground-truth objects whose matched prediction has F > 0.75.

    Parameters
    ----------
    f_matrix : numpy.ndarray, shape (n_gt, n_pred)
        The pairwise F-measures.
    gt_index : array_like of int
        The ground-truth side of the matched pairs.
    pred_index : array_like of int
        The prediction side of the matched pairs.
    n_gt : int
        The number of ground-truth objects (> 0).
    threshold : float, default 0.75
        The F a matched prediction must exceed (:data:`F_THRESHOLD`).

    Returns
    -------
    float
        The fraction, in [0, 1].
    """
    return int(np.count_nonzero(f_matrix[gt_index, pred_index] > threshold)) / n_gt


# --------------------------------------------------------------------------------------
# Boundaries
# --------------------------------------------------------------------------------------

def boundary_radius(image_shape) -> int:
    """Boundary tolerance in pixels: ``ceil(0.003 * image diagonal)`` (DAVIS / UOIS protocol).

    Parameters
    ----------
    image_shape : tuple of int
        (H, W) of the image.

    Returns
    -------
    int
        The radius of the tolerance disk.
    """
    return int(np.ceil(BOUNDARY_FRACTION * np.linalg.norm(image_shape)))


def outer_contour_map(mask: np.ndarray) -> np.ndarray:
    """One-pixel boundary map of a binary mask: its outer contours (UOIS ``seg2bmap``).

    The pixels of the mask that lie on the outer contour of each of its connected components
    (OpenCV ``findContours`` with ``RETR_EXTERNAL``, drawn one pixel wide); boundaries of holes
    are not included.

    Parameters
    ----------
    mask : numpy.ndarray, shape (H, W)
        A binary mask (bool or 0/1).

    Returns
    -------
    numpy.ndarray of bool, shape (H, W)
        The boundary map.
    """
    mask = np.ascontiguousarray(mask, dtype=np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return cv2.drawContours(np.zeros_like(mask), contours, -1, 1, 1).astype(bool)


class _ObjectBoundary(NamedTuple):
    """One object's boundary pixels (image coordinates) and its dilated boundary inside a window."""

    pixels: tuple          # (rows, cols) of the boundary pixels
    origin: tuple          # (top, left) of the window in the image
    dilated: np.ndarray    # bool, window-sized: boundary dilated by the disk


def _object_boundaries(compact: np.ndarray, n_objects: int, radius: int) -> list[_ObjectBoundary]:
    """Boundary and dilated boundary of objects ``1..n_objects``, each traced in its own window.

    The window is the object's bounding box grown by ``radius + 1`` (clipped to the image):
    the extra pixel keeps contour tracing identical to tracing in the full image, and the
    ``radius`` margin holds the whole dilation, so nothing outside the window is lost.
    """
    kernel = disk(radius).astype(np.uint8)
    objects = []
    for label, box in enumerate(ndimage.find_objects(compact, max_label=n_objects), start=1):
        top, left = (max(s.start - radius - 1, 0) for s in box)
        window = compact[top:box[0].stop + radius + 1, left:box[1].stop + radius + 1]
        boundary = outer_contour_map(window == label)
        rows, cols = np.nonzero(boundary)
        objects.append(_ObjectBoundary((rows + top, cols + left), (top, left),
                                       cv2.dilate(boundary.view(np.uint8), kernel).astype(bool)))
    return objects


def _boundary_hits(source: _ObjectBoundary, target: _ObjectBoundary) -> int:
    """Number of ``source`` boundary pixels within the disk of ``target``'s boundary."""
    rows, cols = source.pixels[0] - target.origin[0], source.pixels[1] - target.origin[1]
    height, width = target.dilated.shape
    inside = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
    return int(np.count_nonzero(target.dilated[rows[inside], cols[inside]]))


def boundary_prf(pred_objects, gt_objects, gt_index, pred_index):
    """Boundary P, R, F (Sec. IV-B, DAVIS-style boundary measure as used by UOIS-Net).

    ``P`` = matched prediction boundary pixels lying within the tolerance disk of their matched
    ground-truth boundary / all prediction boundary pixels; ``R`` the same with the roles
    swapped, over all ground-truth boundary pixels; ``F`` their harmonic mean.

    Parameters
    ----------
    pred_objects : list of _ObjectBoundary
        The boundary of every predicted object (built by ``_object_boundaries``).
    gt_objects : list of _ObjectBoundary
        The boundary of every ground-truth object.
    gt_index : array_like of int
        The ground-truth side of the matched pairs (:func:`match_objects`).
    pred_index : array_like of int
        The prediction side of the matched pairs.

    Returns
    -------
    precision, recall, f : float
        Boundary P, R and F.
    """
    precision_hits = recall_hits = 0
    for j, i in zip(gt_index, pred_index):
        precision_hits += _boundary_hits(pred_objects[i], gt_objects[j])
        recall_hits += _boundary_hits(gt_objects[j], pred_objects[i])
    precision = precision_hits / float(sum(o.pixels[0].size for o in pred_objects))
    recall = recall_hits / float(sum(o.pixels[0].size for o in gt_objects))
    return precision, recall, f_measure(precision, recall)


# --------------------------------------------------------------------------------------
# Frames and data sets
# --------------------------------------------------------------------------------------

def _edge_case(n_pred: int, n_gt: int) -> dict:
    """Standard-code values when one side (or both) has no object.

    No prediction: P = 1, R = 0, F = 0 (overlap and boundary), F@.75 = 0. No ground truth:
    P = 0, R = 1, F = 0, F@.75 = 0. Neither: everything 1.
    """
    p, r, f = (1.0, 1.0, 1.0) if n_pred == n_gt == 0 else (float(n_pred == 0), float(n_gt == 0), 0.0)
    return dict(zip(RESULT_KEYS, (p, r, f, p, r, f, f, n_pred, n_gt)))


def evaluate_frame(prediction, ground_truth) -> dict:
    """UOIS metrics of one frame (paper Sec. IV-B).

    Parameters
    ----------
    prediction : array_like of int, shape (H, W)
        The predicted instance label map of non-negative integers: 0 = not an object, each
        other id = one object (ids need not be consecutive).
    ground_truth : array_like of int, shape (H, W)
        The ground-truth label map, of the same shape and form.

    Returns
    -------
    dict
        The :data:`RESULT_KEYS`: the seven metrics (float, in [0, 1]) and the object counts
        ``n_pred`` and ``n_gt`` (int).
    """
    prediction = as_label_map(prediction, "prediction")
    ground_truth = as_label_map(ground_truth, "ground_truth", image_shape=prediction.shape)
    pred_compact, n_pred = compact_labels(prediction)
    gt_compact, n_gt = compact_labels(ground_truth)
    if n_pred == 0 or n_gt == 0:
        return _edge_case(n_pred, n_gt)

    tp, pred_area, gt_area = pairwise_overlap(pred_compact, n_pred, gt_compact, n_gt)
    f_matrix = pairwise_f_measure(tp, pred_area, gt_area)
    gt_index, pred_index = match_objects(f_matrix)
    op, orec, of = overlap_prf(tp, gt_index, pred_index, int(pred_area.sum()), int(gt_area.sum()))

    radius = boundary_radius(prediction.shape)
    pred_objects = _object_boundaries(pred_compact, n_pred, radius)
    gt_objects = _object_boundaries(gt_compact, n_gt, radius)
    bp, br, bf = boundary_prf(pred_objects, gt_objects, gt_index, pred_index)

    f75 = f_at_threshold(f_matrix, gt_index, pred_index, n_gt)
    return dict(zip(RESULT_KEYS, (op, orec, of, bp, br, bf, f75, n_pred, n_gt)))


def summarize(records) -> dict:
    """Data-set figures: the mean over frames of every per-frame figure (UOIS protocol).

    ``records`` are per-frame dicts as returned by :func:`evaluate_frame`; each must hold the
    :data:`METRIC_KEYS` (``n_pred`` / ``n_gt`` are averaged when every record has them).

    Parameters
    ----------
    records : iterable of dict
        The per-frame results; at least one.

    Returns
    -------
    dict
        The mean (float) of every figure, and ``n_frames`` (int).

    Raises
    ------
    ValueError
        If there is no record, a record is not a mapping, or it lacks a metric key.
    """
    records = list(records)
    if not records:
        raise ValueError("records: expected at least one per-frame result, got none")
    for row, record in enumerate(records):
        if not isinstance(record, Mapping) or not set(METRIC_KEYS) <= set(record):
            raise ValueError(f"records: expected per-frame dicts with the metric keys {list(METRIC_KEYS)}, got "
                             f"{type(record).__name__} {record!r:.200} at index {row}")
    keys = [*METRIC_KEYS, *(k for k in ("n_pred", "n_gt") if all(k in r for r in records))]
    table = np.array([[float(record[k]) for k in keys] for record in records])
    return {**dict(zip(keys, (float(v) for v in table.mean(axis=0)))), "n_frames": len(records)}


def evaluate_dataset(frames: Iterable) -> dict:
    """Data-set UOIS metrics: means over frames of the per-frame figures (Sec. IV-B).

    ``frames`` yields either ``(prediction, ground_truth)`` pairs, evaluated with
    :func:`evaluate_frame`, or per-frame result dicts (mixing both is allowed).

    Parameters
    ----------
    frames : iterable of (array_like, array_like) or dict
        ``(prediction, ground_truth)`` label-map pairs and/or per-frame result dicts; at least one.

    Returns
    -------
    dict
        As :func:`summarize` returns.

    Raises
    ------
    ValueError
        If ``frames`` is not an iterable of such items, or is empty.
    """
    if frames is None or isinstance(frames, (str, bytes, np.ndarray)):
        raise ValueError("frames: expected an iterable of (prediction, ground_truth) pairs or per-frame dicts")
    records = []
    for index, frame in enumerate(frames):
        if not isinstance(frame, Mapping) and not (isinstance(frame, (tuple, list)) and len(frame) == 2):
            raise ValueError(f"frames: item {index} is neither a (prediction, ground_truth) pair "
                             f"nor a per-frame dict (got {type(frame).__name__})")
        records.append(frame if isinstance(frame, Mapping) else evaluate_frame(*frame))
    if not records:
        raise ValueError("frames: expected at least one frame, got none")
    return summarize(records)
