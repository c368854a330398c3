"""Figures and tables for notebook 04: the UOIS metrics on a toy example, per-scene scores,
and the failure cases of Sec. IV-F (over- and under-segmentation)."""
from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from matplotlib.patches import Rectangle
from skimage.morphology import disk
from skimage.segmentation import relabel_sequential

from ..evaluation import (METRIC_KEYS, boundary_radius, evaluate_frame, match_objects, outer_contour_map,
                                  pairwise_f_measure, pairwise_overlap)
from ..validation import as_label_map
from .common import (RichTable, colorbar, finish, hide_axes, instance_colors, label_image, overlay_labels, subplots,
                     titled)
from .style import stable_format

#: Short column titles of the seven figures, in the paper's table order.
METRIC_TITLES = {"overlap_precision": "O-P", "overlap_recall": "O-R", "overlap_f": "O-F",
                 "boundary_precision": "B-P", "boundary_recall": "B-R", "boundary_f": "B-F",
                 "f_at_075": "F@.75"}


def toy_example() -> tuple[np.ndarray, np.ndarray]:
    """A 6 x 10 ground truth (3 objects) and prediction (4 objects) small enough to score by hand.

    ground truth: 1 = rows 0-3 x cols 0-2 (12 px), 2 = rows 0-3 x cols 4-6 (12 px),
    3 = rows 4-5 x cols 5-9 (10 px).
    prediction: 1 = rows 0-3 x cols 0-3 (16 px, object 1 plus a column of background),
    2 = rows 0-2 x cols 4-6 (9 px) and 3 = row 3 x cols 4-6 (3 px) split object 2,
    4 = rows 4-5 x cols 0-3 (8 px) lies on background; object 3 is missed.

    Returns
    -------
    gt : numpy.ndarray of int32, shape (6, 10)
        The ground-truth label map.
    pred : numpy.ndarray of int32, shape (6, 10)
        The predicted label map.
    """
    gt = np.zeros((6, 10), np.int32)
    gt[0:4, 0:3] = 1
    gt[0:4, 4:7] = 2
    gt[4:6, 5:10] = 3
    pred = np.zeros((6, 10), np.int32)
    pred[0:4, 0:4] = 1
    pred[0:3, 4:7] = 2
    pred[3, 4:7] = 3
    pred[4:6, 0:4] = 4
    return gt, pred


@dataclass
class Matching:
    """The pairwise overlap of every (ground truth j, prediction i) pair and the Hungarian match."""

    gt_ids: np.ndarray
    pred_ids: np.ndarray
    tp: np.ndarray            # (n_gt, n_pred) |g_j & p_i|
    pred_area: np.ndarray
    gt_area: np.ndarray
    f: np.ndarray             # (n_gt, n_pred) pairwise overlap F
    pairs: list = field(default_factory=list)   # [(gt index, pred index)]


def match(prediction, ground_truth) -> Matching:
    """Pairwise intersections, pairwise F and the Hungarian matching of two label maps.

    Uses the metric module's own functions, with the original label ids kept for the drawings.

    Parameters
    ----------
    prediction : array_like of int, shape (H, W)
        Predicted instance label map, 0 = not an object.
    ground_truth : array_like of int, shape (H, W)
        Ground-truth instance label map, 0 = not an object.

    Returns
    -------
    Matching
        The ids, intersections, areas, pairwise F and the matched ``(gt index, pred index)`` pairs.
    """
    pred = as_label_map(prediction, "prediction")
    gt = as_label_map(ground_truth, "ground_truth", pred.shape)
    pred_ids, gt_ids = np.unique(pred[pred > 0]), np.unique(gt[gt > 0])
    tp, pred_area, gt_area = pairwise_overlap(np.asarray(relabel_sequential(pred)[0], np.int64), len(pred_ids),
                                              np.asarray(relabel_sequential(gt)[0], np.int64), len(gt_ids))
    f = pairwise_f_measure(tp, pred_area, gt_area)
    rows, cols = match_objects(f) if f.size else (np.zeros(0, int), np.zeros(0, int))
    return Matching(gt_ids, pred_ids, tp, pred_area, gt_area, f, [(int(r), int(c)) for r, c in zip(rows, cols)])


def matched_colors(prediction, ground_truth) -> dict:
    """Colours for a prediction's labels that follow the Hungarian matching of ``evaluate_frame``.

    Parameters
    ----------
    prediction, ground_truth : numpy.ndarray
        (H, W) instance label maps, 0 = not an object.

    Returns
    -------
    dict
        ``{prediction label: RGB}``: a prediction matched to ground-truth object ``g`` (with
        overlap F > 0) gets ``g``'s colour in :func:`~zisvfm_lite.viz.common.label_colors`; the
        others get palette colours after the last ground-truth id, so they never look matched.
    """
    m = match(prediction, ground_truth)
    top = int(m.gt_ids.max(initial=0))
    palette = instance_colors(top + len(m.pred_ids))
    paired, spare = {i: j for j, i in m.pairs if m.f[j, i] > 0}, iter(palette[top:])
    return {int(label): palette[int(m.gt_ids[paired[index]]) - 1] if index in paired else next(spare)
            for index, label in enumerate(m.pred_ids)}


def toy_hand_computation(ground_truth, prediction) -> str:
    """The Sec. IV-B formulas written out with the toy example's pixel counts.

    Printed next to what ``evaluate_frame`` returns for the same maps.

    Parameters
    ----------
    ground_truth : array_like of int, shape (H, W)
        Ground-truth instance label map (e.g. from :func:`toy_example`).
    prediction : array_like of int, shape (H, W)
        Predicted instance label map.

    Returns
    -------
    str
        The matched pairs, the overlap P, R, F and F@.75 computed by hand, and a last line with
        ``evaluate_frame``'s seven metrics.
    """
    m = match(prediction, ground_truth)
    lines = ["matched pairs (Hungarian, maximising the sum of pairwise F):"]
    for j, i in m.pairs:
        note = " (0 px shared: as good as unmatched)" if m.tp[j, i] == 0 else ""
        lines.append(f"  gt {m.gt_ids[j]} <-> pred {m.pred_ids[i]}: |g & p| = {m.tp[j, i]}, |p| = {m.pred_area[i]}, "
                     f"|g| = {m.gt_area[j]}, F = {m.f[j, i]:.3f}{note}")
    unmatched = sorted(set(range(len(m.pred_ids))) - {i for _, i in m.pairs})
    if unmatched:
        lines.append("  unmatched predictions: " + ", ".join(f"pred {m.pred_ids[i]} (|p| = {m.pred_area[i]})"
                                                           for i in unmatched))
    hits = sum(int(m.tp[j, i]) for j, i in m.pairs)
    p_tot, g_tot = int(m.pred_area.sum()), int(m.gt_area.sum())
    precision, recall = hits / p_tot, hits / g_tot
    f = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    good = sum(1 for j, i in m.pairs if m.f[j, i] > 0.75)
    lines += [f"P = sum|p & g(p)| / sum|p| = {hits}/{p_tot} = {precision:.3f}",
              f"R = sum|p & g(p)| / sum|g| = {hits}/{g_tot} = {recall:.3f}",
              f"F = 2PR / (P + R) = {f:.3f}",
              f"F@.75 = objects with matched F > 0.75 / objects = {good}/{len(m.gt_ids)} = {good / len(m.gt_ids):.3f}"]
    result = evaluate_frame(prediction, ground_truth)
    lines.append("evaluate_frame: " + ", ".join(f"{METRIC_TITLES[k]} {result[k]:.3f}" for k in METRIC_KEYS[:3]))
    lines.append("                " + ", ".join(f"{METRIC_TITLES[k]} {result[k]:.3f}" for k in METRIC_KEYS[3:]))
    return "\n".join(lines)


def show_matching(ground_truth, prediction, title: str = "Hungarian matching on the toy example"):
    """Draw the Hungarian matching of two label maps.

    Ground truth and prediction with their ids written on every pixel, and the pairwise
    F matrix with the Hungarian pairs outlined.

    Parameters
    ----------
    ground_truth : array_like of int, shape (H, W)
        Ground-truth instance label map.
    prediction : array_like of int, shape (H, W)
        Predicted instance label map.
    title : str, default "Hungarian matching on the toy example"
        The figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (three panels).
    """
    gt = as_label_map(ground_truth, "ground_truth")
    pred = as_label_map(prediction, "prediction", gt.shape)
    m = match(pred, gt)
    fig, axes = subplots(1, 3, figsize=(9.6, 3.4), gridspec_kw={"width_ratios": [1, 1, 1.0]})
    colors = matched_colors(pred, gt)
    for ax, lab, name, table in ((axes[0], gt, "ground truth", None), (axes[1], pred, "prediction", colors)):
        ax.imshow(label_image(lab, table))
        for (r, c), v in np.ndenumerate(lab):
            ax.text(c, r, str(v), ha="center", va="center", color="white" if v == 0 else "black")
        ax.set_title(f"{name}: {len(np.unique(lab[lab > 0]))} objects, 0 = background")
        hide_axes(ax)
    colorbar(axes[2], axes[2].imshow(m.f, cmap="Greens", vmin=0, vmax=1), "overlap F")
    for (j, i), v in np.ndenumerate(m.f):
        axes[2].text(i, j, f"{v:.2f}", ha="center", va="center")
    for j, i in m.pairs:
        # A pair with F = 0 is only an assignment: the solver pairs every object when there are at
        # least as many predictions, but the pair shares no pixel and counts as unmatched.
        useful = m.f[j, i] > 0
        axes[2].add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, ec="red" if useful else "gray",
                                    lw=2.5, ls="-" if useful else "--"))
    axes[2].set_xticks(range(len(m.pred_ids)), [f"p{i}" for i in m.pred_ids])
    axes[2].set_yticks(range(len(m.gt_ids)), [f"g{j}" for j in m.gt_ids])
    axes[2].set_title("pairwise overlap F\n(red: matched; grey: F = 0)")
    fig.suptitle(title)
    return finish(fig)


def metrics_table(evaluations, keys=METRIC_KEYS, mean: bool = True) -> RichTable:
    """Per-scene metrics (in %, one decimal, as the paper's tables), the object counts, and the mean over scenes.

    Parameters
    ----------
    evaluations : list of SceneEvaluation
        Evaluations as :func:`~zisvfm_lite.lessons.evaluate_scenes` returns them
        (``scene``, ``result``, ``metrics``).
    keys : sequence of str, default METRIC_KEYS
        The metrics to show (keys of :data:`METRIC_TITLES`).
    mean : bool, default True
        Add a last row with the mean over scenes.

    Returns
    -------
    RichTable
        One row per scene (and the mean).
    """
    columns = [METRIC_TITLES[k] for k in keys]
    rows = [{"scene": getattr(e.scene, "name", str(e.scene)),
             **{c: 100 * float(e.metrics[k]) for c, k in zip(columns, keys)},
             "#pred": int(e.metrics["n_pred"]), "#gt": int(e.metrics["n_gt"])} for e in evaluations]
    if mean and rows:
        rows.append({"scene": "mean", **{c: float(np.mean([r[c] for r in rows])) for c in columns}})
    return RichTable(rows, ["scene"] + columns + ["#pred", "#gt"])


def show_predictions(evaluations, source=None, max_scenes: int = 6):
    """One row per scene: RGB, ground truth and prediction (with its overlap F and F@.75).

    Every predicted object has the colour of the ground-truth object it is matched to
    (:func:`matched_colors`).

    Parameters
    ----------
    evaluations : list of SceneEvaluation
        Evaluations as :func:`~zisvfm_lite.lessons.evaluate_scenes` returns them
        (``scene``, ``result``, ``metrics``).
    source : object, optional
        What the backend tag of the title is taken from (default: the first result).
    max_scenes : int, default 6
        Draw at most this many scenes (the first ones).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.

    Raises
    ------
    ValueError
        If ``evaluations`` is empty.
    """
    evaluations = list(evaluations)[:max_scenes]
    if not evaluations:
        raise ValueError("evaluations: expected at least one evaluated scene, got none")
    fig, axes = subplots(len(evaluations), 3, figsize=(9.6, 2.9 * len(evaluations)), squeeze=False)
    for row, e in zip(axes, evaluations):
        s, r, mtr = e.scene, e.result, e.metrics
        row[0].imshow(s.rgb)
        row[0].set_title(s.name)
        row[1].imshow(overlay_labels(s.rgb, s.labels))
        row[1].set_title(f"ground truth: {mtr['n_gt']} objects")
        row[2].imshow(overlay_labels(s.rgb, r.labels, colors=matched_colors(r.labels, s.labels)))
        row[2].set_title(f"prediction: {mtr['n_pred']} masks\nO-F {stable_format(mtr['overlap_f'], 1, 100)} %, "
                         f"F@.75 {stable_format(mtr['f_at_075'], 1, 100)} %")
    hide_axes(axes)
    fig.suptitle(titled("ZISVFM on the scenes", source if source is not None else evaluations[0].result))
    return finish(fig)


# ----------------------------------------------------------------------------- failure cases

def failure_cases(prediction, ground_truth, share: float = 0.5, min_part: float = 0.1) -> dict:
    """Classify the errors of one frame, in the categories of Sec. IV-F ("Discussion of Failure Cases").

    * ``over``: ground-truth objects split into >= 2 predictions, each lying mostly
      (> ``share`` of its pixels) inside the object and covering >= ``min_part`` of it;
    * ``under``: predictions covering > ``share`` of each of >= 2 ground-truth objects (merges);
    * ``missed``: ground-truth objects of which predictions cover <= ``share`` in total;
    * ``false_positive``: predictions lying mostly (> 1 - ``share``) on background.

    Parameters
    ----------
    prediction : array_like of int, shape (H, W)
        Predicted instance label map, 0 = not an object.
    ground_truth : array_like of int, shape (H, W)
        Ground-truth instance label map, 0 = not an object.
    share : float, default 0.5
        The "mostly" / "covers" fraction of the rules above.
    min_part : float, default 0.1
        Smallest fraction of an object a part must cover to count for ``over``.

    Returns
    -------
    dict
        Lists of label ids: ``{"over": [gt ids], "under": [(pred id, [gt ids])],
        "missed": [gt ids], "false_positive": [pred ids]}``.
    """
    m = match(prediction, ground_truth)
    pred = as_label_map(prediction, "prediction")
    gt = as_label_map(ground_truth, "ground_truth", pred.shape)
    inside = m.tp / np.maximum(m.pred_area[None, :], 1)        # share of prediction i inside gt j
    covers = m.tp / np.maximum(m.gt_area[:, None], 1)          # share of gt j covered by prediction i
    over = [int(m.gt_ids[j]) for j in range(len(m.gt_ids))
            if np.count_nonzero((inside[j] > share) & (covers[j] >= min_part)) >= 2]
    under = [(int(m.pred_ids[i]), [int(g) for g in m.gt_ids[covers[:, i] > share]])
             for i in range(len(m.pred_ids)) if np.count_nonzero(covers[:, i] > share) >= 2]
    covered = np.array([np.count_nonzero((gt == g) & (pred > 0)) for g in m.gt_ids]) / np.maximum(m.gt_area, 1)
    missed = [int(g) for g, c in zip(m.gt_ids, covered) if c <= share]
    on_background = np.array([np.count_nonzero((pred == p) & (gt == 0)) for p in m.pred_ids]) \
        / np.maximum(m.pred_area, 1)
    false_positive = [int(p) for p, b in zip(m.pred_ids, on_background) if b > 1 - share]
    return {"over": over, "under": under, "missed": missed, "false_positive": false_positive}


def failure_table(evaluations) -> RichTable:
    """One row per scene of the failure categories of :func:`failure_cases`.

    How many objects were over-segmented, under-segmented (merged into one prediction),
    missed, and how many predictions are false positives.

    Parameters
    ----------
    evaluations : list of SceneEvaluation
        Evaluations as :func:`~zisvfm_lite.lessons.evaluate_scenes` returns them
        (``scene``, ``result``, ``metrics``).

    Returns
    -------
    RichTable
        One row per scene.
    """
    columns = {"over-seg.": "over", "under-seg. (merges)": "under", "missed": "missed", "false pos.": "false_positive"}
    rows = [{"scene": e.scene.name, **{c: len(f[k]) for c, k in columns.items()}, "gt objects": e.scene.num_objects}
            for e, f in ((e, failure_cases(e.result.labels, e.scene.labels)) for e in evaluations)]
    return RichTable(rows, ["scene", *columns, "gt objects"])


def show_failure_cases(evaluation, source=None):
    """The failure categories of one scene drawn on the image.

    Four panels: over-segmented objects (their predictions), merges, missed objects and
    false positives (:func:`failure_cases`).

    Parameters
    ----------
    evaluation : SceneEvaluation
        One evaluation (``scene``, ``result``, ``metrics``) as
        :func:`~zisvfm_lite.lessons.evaluate_scenes` returns it.
    source : object, optional
        What the backend tag of the title is taken from (default: the result).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (2 x 2 panels).
    """
    s, r = evaluation.scene, evaluation.result
    f = failure_cases(r.labels, s.labels)
    def only(labels, ids):
        return np.where(np.isin(labels, ids), labels, 0)

    over_preds = np.unique(r.labels[np.isin(s.labels, f["over"]) & (r.labels > 0)])
    panels = [(f"over-segmented: {len(f['over'])}", only(r.labels, over_preds)),
              (f"under-segmented (merges): {len(f['under'])}", only(r.labels, [p for p, _ in f["under"]])),
              (f"missed objects: {len(f['missed'])}", only(s.labels, f["missed"])),
              (f"false positives: {len(f['false_positive'])}", only(r.labels, f["false_positive"]))]
    fig, axes = subplots(2, 2, figsize=(7.2, 6.4))
    colors = matched_colors(r.labels, s.labels)
    for ax, (name, lab), table in zip(axes.ravel(), panels, (colors, colors, None, colors)):
        ax.imshow(overlay_labels(s.rgb, lab, alpha=0.65, colors=table))
        ax.set_title(name)
    hide_axes(axes)
    fig.suptitle(titled(f"{s.name}: failure cases (Sec. IV-F)", source if source is not None else r))
    return finish(fig)


def worst_scene(evaluations, key: str = "overlap_f"):
    """The evaluation with the lowest ``key`` (ties: the first).

    Parameters
    ----------
    evaluations : list of SceneEvaluation
        Evaluations as :func:`~zisvfm_lite.lessons.evaluate_scenes` returns them
        (``scene``, ``result``, ``metrics``).
    key : str, default "overlap_f"
        The metric to compare.

    Returns
    -------
    SceneEvaluation
        One of ``evaluations``.

    Raises
    ------
    ValueError
        If ``evaluations`` is empty.
    """
    evaluations = list(evaluations)
    if not evaluations:
        raise ValueError("evaluations: expected at least one evaluated scene, got none")
    return evaluations[int(np.argmin([e.metrics[key] for e in evaluations]))]


def show_boundaries(ground_truth, prediction, title: str = "boundary P / R: contours within a tolerance"):
    """Draw the boundary P / R measure on one frame.

    One-pixel outer contours of the ground truth and prediction (``outer_contour_map``), and
    the tolerance ``boundary_radius`` around the ground truth's (a predicted contour pixel
    inside it counts for precision).

    Parameters
    ----------
    ground_truth : array_like of int, shape (H, W)
        Ground-truth instance label map.
    prediction : array_like of int, shape (H, W)
        Predicted instance label map.
    title : str, default "boundary P / R: contours within a tolerance"
        The figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (one panel).
    """
    gt = as_label_map(ground_truth, "ground_truth")
    pred = as_label_map(prediction, "prediction", gt.shape)
    radius = boundary_radius(gt.shape)

    g, p = (np.logical_or.reduce([np.zeros(gt.shape, bool)] + [outer_contour_map(lab == v)
                                                               for v in np.unique(lab[lab > 0])]) for lab in (gt, pred))
    band = cv2.dilate(g.astype(np.uint8), disk(radius).astype(np.uint8)).astype(bool)
    picture = np.zeros(gt.shape + (3,))
    picture[band] = (0.25, 0.25, 0.25)
    picture[g] = (1.0, 1.0, 1.0)
    picture[p & band] = (0.1, 0.9, 0.1)
    picture[p & ~band] = (1.0, 0.1, 0.1)
    fig, ax = subplots(figsize=(6, 4.9))
    ax.imshow(picture)
    ax.set_title(f"white: gt contour; grey: tolerance {radius} px;\npredicted contour inside (green) / "
                 f"outside (red)")
    hide_axes(ax)
    fig.suptitle(title)
    return finish(fig)
