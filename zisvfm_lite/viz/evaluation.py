"""Figures and tables for notebook 04: the UOIS metrics on a toy example, per-scene scores,
and the failure cases of Sec. IV-F (over- and under-segmentation)."""

from collections import namedtuple

import cv2
import numpy as np
from matplotlib.patches import Rectangle
from skimage.morphology import disk

from ..evaluation import (METRIC_KEYS, boundary_radius, compact_labels, evaluate_frame, f_measure, match_objects,
                          outer_contour_map, pairwise_f_measure, pairwise_overlap)
from ..validation import as_label_map
from .common import (RichTable, finish, instance_colors, label_image, overlay_labels, panels, stable_format,
                     titled)

#: Short column titles of the seven figures, in the paper's table order.
METRIC_TITLES = dict(zip(METRIC_KEYS, ("O-P", "O-R", "O-F", "B-P", "B-R", "B-F", "F@.75")))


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
    gt = np.array([list(row) for row in ["1110222000"] * 4 + ["0000033333"] * 2]).astype(np.int32)
    pred = np.array([list(row) for row in ["1111222000"] * 3 + ["1111333000"] + ["4444000000"] * 2]).astype(np.int32)
    return gt, pred


#: The pairwise overlap of every (ground truth j, prediction i) pair and the Hungarian match: the ids,
#: tp (n_gt, n_pred) = |g_j & p_i|, the areas, the pairwise overlap F and the [(gt index, pred index)] pairs.
Matching = namedtuple("Matching", "gt_ids pred_ids tp pred_area gt_area f pairs")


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
    tp, pred_area, gt_area = pairwise_overlap(*compact_labels(pred), *compact_labels(gt))
    f = pairwise_f_measure(tp, pred_area, gt_area)
    return Matching(np.unique(gt[gt > 0]), np.unique(pred[pred > 0]), tp, pred_area, gt_area, f,
                    [(int(r), int(c)) for r, c in zip(*match_objects(f))])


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
    lines += [f"  gt {m.gt_ids[j]} <-> pred {m.pred_ids[i]}: |g & p| = {m.tp[j, i]}, |p| = {m.pred_area[i]}, "
              f"|g| = {m.gt_area[j]}, F = {m.f[j, i]:.3f}{'' if m.tp[j, i] else ' (0 px shared: as good as unmatched)'}"
              for j, i in m.pairs]
    unmatched = [f"pred {p} (|p| = {area})" for i, (p, area) in enumerate(zip(m.pred_ids, m.pred_area))
                 if i not in {i for _, i in m.pairs}]
    lines += ["  unmatched predictions: " + ", ".join(unmatched)] if unmatched else []
    hits, p_tot, g_tot = sum(int(m.tp[j, i]) for j, i in m.pairs), int(m.pred_area.sum()), int(m.gt_area.sum())
    good = sum(1 for j, i in m.pairs if m.f[j, i] > 0.75)
    result = evaluate_frame(prediction, ground_truth)
    lines += [f"P = sum|p & g(p)| / sum|p| = {hits}/{p_tot} = {hits / p_tot:.3f}",
              f"R = sum|p & g(p)| / sum|g| = {hits}/{g_tot} = {hits / g_tot:.3f}",
              f"F = 2PR / (P + R) = {f_measure(hits / p_tot, hits / g_tot):.3f}",
              f"F@.75 = objects with matched F > 0.75 / objects = {good}/{len(m.gt_ids)} = {good / len(m.gt_ids):.3f}",
              "evaluate_frame: " + ", ".join(f"{METRIC_TITLES[k]} {result[k]:.3f}" for k in METRIC_KEYS[:3]),
              "                " + ", ".join(f"{METRIC_TITLES[k]} {result[k]:.3f}" for k in METRIC_KEYS[3:])]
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
    m = match(prediction, ground_truth)       # checks both maps
    gt, pred = np.asarray(ground_truth), np.asarray(prediction)
    maps = ((gt, "ground truth", None), (pred, "prediction", matched_colors(pred, gt)))
    fig, axes = panels([(f"{name}: {len(np.unique(lab[lab > 0]))} objects, 0 = background", label_image(lab, table))
                        for lab, name, table in maps]
                       + [("pairwise overlap F\n(red: matched; grey: F = 0)", m.f,
                           {"cmap": "Greens", "vmin": 0, "vmax": 1, "label": "overlap F"})], title=title)
    for ax, lab in zip(axes, (gt, pred)):
        for (r, c), v in np.ndenumerate(lab):
            ax.text(c, r, str(v), ha="center", va="center", color="white" if v == 0 else "black")
    axes[2].set_axis_on()                      # the F matrix keeps its ticks: the ids of the pairs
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
    return finish(fig)


def metrics_table(evaluations) -> RichTable:
    """Per-scene metrics (in %, one decimal, as the paper's tables), the object counts, and the mean over scenes.

    Parameters
    ----------
    evaluations : list of SceneEvaluation
        Evaluations as :func:`~zisvfm_lite.lessons.evaluate_scenes` returns them
        (``scene``, ``result``, ``metrics``).

    Returns
    -------
    RichTable
        One row per scene and a last row with the mean over scenes.
    """
    columns = [METRIC_TITLES[k] for k in METRIC_KEYS]
    rows = [{"scene": e.scene.name, **{METRIC_TITLES[k]: 100 * float(e.metrics[k]) for k in METRIC_KEYS},
             "#pred": int(e.metrics["n_pred"]), "#gt": int(e.metrics["n_gt"])} for e in evaluations]
    rows += [{"scene": "mean", **{c: float(np.mean([r[c] for r in rows])) for c in columns}}] if rows else []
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
    entries = [e for s, r, mtr in ((ev.scene, ev.result, ev.metrics) for ev in evaluations) for e in (
        (s.name, s.rgb), (f"ground truth: {mtr['n_gt']} objects", overlay_labels(s.rgb, s.labels)),
        (f"prediction: {mtr['n_pred']} masks\nO-F {stable_format(mtr['overlap_f'], 1, 100)} %, "
         f"F@.75 {stable_format(mtr['f_at_075'], 1, 100)} %",
         overlay_labels(s.rgb, r.labels, colors=matched_colors(r.labels, s.labels))))]
    title = titled("ZISVFM on the scenes", source if source is not None else evaluations[0].result)
    return finish(panels(entries, (len(evaluations), 3), (9.6, 2.9 * len(evaluations)), title)[0])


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
    inside = m.tp / np.maximum(m.pred_area[None, :], 1)        # share of prediction i inside gt j
    covers = m.tp / np.maximum(m.gt_area[:, None], 1)          # share of gt j covered by prediction i
    over = [int(g) for g, share_in, cover in zip(m.gt_ids, inside, covers)
            if np.count_nonzero((share_in > share) & (cover >= min_part)) >= 2]
    under = [(int(p), [int(g) for g in m.gt_ids[cover > share]]) for p, cover in zip(m.pred_ids, covers.T)
             if np.count_nonzero(cover > share) >= 2]
    # label maps are disjoint: the covered part of an object is the sum of its intersections
    missed = [int(g) for g in m.gt_ids[m.tp.sum(axis=1) / np.maximum(m.gt_area, 1) <= share]]
    on_background = (m.pred_area - m.tp.sum(axis=0)) / np.maximum(m.pred_area, 1)
    false_positive = [int(p) for p in m.pred_ids[on_background > 1 - share]]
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
    cases = [(f"over-segmented: {len(f['over'])}", only(r.labels, over_preds)),
              (f"under-segmented (merges): {len(f['under'])}", only(r.labels, [p for p, _ in f["under"]])),
              (f"missed objects: {len(f['missed'])}", only(s.labels, f["missed"])),
              (f"false positives: {len(f['false_positive'])}", only(r.labels, f["false_positive"]))]
    colors = matched_colors(r.labels, s.labels)
    return finish(panels([(name, overlay_labels(s.rgb, lab, alpha=0.65, colors=table))
                          for (name, lab), table in zip(cases, (colors, colors, None, colors))], (2, 2), (7.2, 6.4),
                         titled(f"{s.name}: failure cases (Sec. IV-F)", source if source is not None else r))[0])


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
    if not evaluations:
        raise ValueError("evaluations: expected at least one evaluated scene, got none")
    return min(evaluations, key=lambda e: e.metrics[key])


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
    code = np.select([p & ~band, p & band, g, band], [4, 3, 2, 1], 0)       # the first that holds wins
    picture = np.array([(0, 0, 0), (0.25, 0.25, 0.25), (1, 1, 1), (0.1, 0.9, 0.1), (1, 0.1, 0.1)])[code]
    return finish(panels([(f"white: gt contour; grey: tolerance {radius} px;\npredicted contour inside (green) / "
                           f"outside (red)", picture)], figsize=(6, 4.9), title=title)[0])
