"""Reference behaviour, for tests and benchmarks only: the UOIS-Net evaluation protocol, pair by pair.

A deliberately plain transcription of what the standard evaluation code (UOIS-Net,
``multilabel_metrics`` / ``boundary_overlap`` / ``seg2bmap``; Dave et al. 2019 P/R/F) does,
written from its behaviour and used only as a test oracle for
``zisvfm_lite.evaluation``. It does nothing clever: full-image masks, every pair
evaluated separately. Two deliberate departures, both from the task's protocol:

* only label 0 is background (the UOIS-Net code also drops label 1, the "table", of its own
  data sets; the object-only variants of the same code, and this project, drop only 0);
* the Hungarian matching uses ``scipy.optimize.linear_sum_assignment`` on the same cost
  matrix ``F.max() - F`` that the standard code hands to its Munkres solver (the optimum is
  the same; only ties between equally good assignments may be broken differently).

To keep the test suite fast, each object's full-image boundary map and dilated boundary map
are computed once and reused for all its pairs (the standard code recomputes them per pair;
the values are identical).
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy.optimize import linear_sum_assignment
from skimage.morphology import disk

BACKGROUND = 0


def reference_bmap(mask: np.ndarray) -> np.ndarray:
    """seg2bmap of UOIS-Net: outer contours of the mask drawn one pixel wide.

    Parameters
    ----------
    mask : numpy.ndarray, shape (H, W)
        A binary mask (bool or 0/1).

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W)
        The boundary map, 0/1.
    """
    mask = mask.astype(np.uint8)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return cv2.drawContours(np.zeros_like(mask), contours, -1, 1, 1)


def _pairwise_tables(prediction, gt, labels_pred, labels_gt):
    """Per (gt, prediction) pair: overlap F (nan without overlap), true positives, and the boundary
    hits (precision, recall); and every label's boundary map, keyed ("p" | "g", label)."""
    n_gt, n_pred = len(labels_gt), len(labels_pred)
    radius = np.ceil(0.003 * np.linalg.norm(prediction.shape))
    kernel = disk(int(radius))
    bmap, dilated = {}, {}
    for side, image, labels in (("p", prediction, labels_pred), ("g", gt, labels_gt)):
        for v in labels:
            bmap[side, v] = reference_bmap(image == v)
            dilated[side, v] = cv2.dilate(bmap[side, v], kernel, iterations=1)

    F = np.zeros((n_gt, n_pred))
    true_positives = np.zeros((n_gt, n_pred))
    boundary_tp = np.zeros((n_gt, n_pred, 2))  # (precision hits, recall hits)
    for i, g in enumerate(labels_gt):
        g_mask = gt == g
        for j, p in enumerate(labels_pred):
            p_mask = prediction == p
            tp = np.int64(np.count_nonzero(p_mask & g_mask))
            true_positives[i, j] = tp
            prec = tp / np.count_nonzero(p_mask)
            rec = tp / np.count_nonzero(g_mask)
            with np.errstate(invalid="ignore"):
                F[i, j] = (2 * prec * rec) / (prec + rec)  # nan when tp == 0
            boundary_tp[i, j, 0] = np.sum(np.logical_and(bmap["p", p], dilated["g", g]))
            boundary_tp[i, j, 1] = np.sum(np.logical_and(bmap["g", g], dilated["p", p]))
    return F, true_positives, boundary_tp, bmap


def reference_metrics(prediction: np.ndarray, gt: np.ndarray, threshold: float = 0.75,
                      solver=None) -> dict:
    """Reference behaviour of ``multilabel_metrics``, with this project's key names.

    Parameters
    ----------
    prediction : numpy.ndarray of int, shape (H, W)
        The predicted label map, 0 = not an object.
    gt : numpy.ndarray of int, shape (H, W)
        The ground-truth label map.
    threshold : float, default 0.75
        The overlap F a matched prediction must exceed for F@.75.
    solver : callable, optional
        ``solver(cost) -> (rows, cols)`` minimises ``cost``; default: scipy's Hungarian solver
        (``scipy.optimize.linear_sum_assignment``).

    Returns
    -------
    dict
        The seven metrics and ``n_pred`` / ``n_gt``, keyed as
        :data:`zisvfm_lite.evaluation.RESULT_KEYS`.
    """
    solver = solver or linear_sum_assignment
    labels_gt = [v for v in np.unique(gt) if v != BACKGROUND]
    labels_pred = [v for v in np.unique(prediction) if v != BACKGROUND]
    n_gt, n_pred = len(labels_gt), len(labels_pred)

    def result(op, orec, of, bp, br, bf, f75):
        return {"overlap_precision": op, "overlap_recall": orec, "overlap_f": of,
                "boundary_precision": bp, "boundary_recall": br, "boundary_f": bf,
                "f_at_075": f75, "n_pred": n_pred, "n_gt": n_gt}

    # Edge cases, returned before anything is computed.
    if n_pred == 0 and n_gt > 0:
        return result(1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    if n_pred > 0 and n_gt == 0:
        return result(0.0, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0)
    if n_pred == 0 and n_gt == 0:
        return result(1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0)

    F, true_positives, boundary_tp, bmap = _pairwise_tables(prediction, gt, labels_pred, labels_gt)

    prec_denom = 0.0
    for p in labels_pred:
        prec_denom += np.sum(bmap["p", p])
    rec_denom = 0.0
    for g in labels_gt:
        rec_denom += np.sum(bmap["g", g])

    F[np.isnan(F)] = 0
    rows, cols = solver(F.max() - F.copy())
    idx = (np.asarray(rows, dtype=int), np.asarray(cols, dtype=int))

    detected = sum(1 for a in zip(*idx) if F[a] > threshold)

    precision = np.sum(true_positives[idx]) / np.sum(prediction > 0)
    recall = np.sum(true_positives[idx]) / np.sum(gt > 0)
    with np.errstate(invalid="ignore"):
        f = (2 * precision * recall) / (precision + recall)
    if np.isnan(f):
        f = 0.0

    b_precision = np.sum(boundary_tp[idx][:, 0]) / prec_denom
    b_recall = np.sum(boundary_tp[idx][:, 1]) / rec_denom
    with np.errstate(invalid="ignore"):
        bf = (2 * b_precision * b_recall) / (b_precision + b_recall)
    if np.isnan(bf):
        bf = 0.0

    return result(float(precision), float(recall), float(f), float(b_precision),
                  float(b_recall), float(bf), detected / n_gt)
