"""Figures for notebook 01, stage 1: colorized depth, the automatic mask generator, Algorithm 1."""

from collections import Counter

import cv2
import numpy as np
import torch
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from segment_anything.utils.amg import build_point_grid, calculate_stability_score

from ..algorithms.depth_colormap import INVERSE_DEPTH_OFFSET, RELEASED_COLORIZATION, colorize_depth
from ..validation import as_mask_stack
from .common import (RichTable, colorbar, depth_colorbar, finish, grid_size, instance_colors, note_figure,
                     overlay_masks, panels, titled)

#: Colours of the point-grid statuses reported by the stand-in generator.
STATUS_COLORS = {"kept": "lime", "nms": "orange", "duplicate": "white", "unstable": "red",
                 "low quality": "magenta", "small": "cyan", "wall": "black"}


def show_colorizations(depth, title: str = "what SAM sees: depth as a colour image"):
    """The depth map as SAM could see it, three ways, each with its colour bar.

    Raw grey values (near dark, far light, holes red), the paper's viridis on depth and the
    released code's inferno on inverse depth (``RELEASED_COLORIZATION``: plain min-max, holes
    counted in the range).

    Parameters
    ----------
    depth : numpy.ndarray, shape (H, W)
        Depth in millimetres, 0 = hole.
    title : str, default "what SAM sees: depth as a colour image"
        The figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (three panels).
    """
    inverse = 1.0 / (np.asarray(depth, np.float64) + INVERSE_DEPTH_OFFSET)
    grey = colorize_depth(depth, "gray", hole_color=(220, 30, 30))
    fig, axes = panels([("raw depth as grey\n(near dark, holes red)", grey),
                        ("paper: viridis on depth\n(holes black)", colorize_depth(depth, "viridis")),
                        ("released code: inferno\non 1/depth", colorize_depth(depth, **RELEASED_COLORIZATION))],
                       figsize=(9.6, 3.0), title=title)
    depth_colorbar(axes[0], depth, "gray")
    depth_colorbar(axes[1], depth)
    colorbar(axes[2], ScalarMappable(Normalize(inverse.min(), inverse.max()), "inferno"), "1 / depth (1/mm)")
    return finish(fig)


def show_rgb_vs_depth_edges(rgb, depth, title: str = "texture edges (RGB) vs geometry edges (depth)"):
    """Why depth: Canny edges (OpenCV, thresholds 50 and 150) of the RGB image and of the
    colorized depth; the first follow texture, print and shadows, the second object outlines.

    Parameters
    ----------
    rgb : array_like of uint8, shape (H, W, 3)
        The colour image.
    depth : numpy.ndarray, shape (H, W)
        Depth in millimetres, 0 = hole (colorized with viridis).
    title : str, default "texture edges (RGB) vs geometry edges (depth)"
        The figure title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two panels, each titled with its share of edge pixels).
    """
    edges = [cv2.Canny(cv2.cvtColor(np.asarray(image, np.uint8), cv2.COLOR_RGB2GRAY), 50, 150) > 0
             for image in (rgb, colorize_depth(depth, "viridis"))]
    return finish(panels([(f"Canny edges of the {name}:\n{100 * e.mean():.1f} % of pixels", ~e, {"cmap": "gray"})
                          for name, e in zip(("RGB", "colorized depth"), edges)], figsize=(8, 3.2), title=title)[0])


def generator_point_grid(generator, shape) -> np.ndarray:
    """The (N, 2) pixel (x, y) point prompts that the automatic mask generator lays on the image.

    SAM's ``build_point_grid`` with the generator's ``points_per_side`` (32 by default); the stand-in
    lays the same grid.

    Parameters
    ----------
    generator : object
        A mask generator: the stand-in or SAM's ``SamAutomaticMaskGenerator``.
    shape : tuple of int
        ``(H, W)`` of the image.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Pixel coordinates (x, y) of the points.
    """
    return build_point_grid(int(getattr(generator, "points_per_side", None) or 32)) * np.array(shape[::-1], float)


def _point_details(generator):
    """(the generator's point details of its last run, their granularity names in order)."""
    details = list(getattr(generator, "last_point_details", None) or [])
    return details, list(dict.fromkeys(d.granularity for d in details))


def show_point_grid(colorized, generator, source=None):
    """The generator's grid of point prompts on the colorized depth.

    When the generator reports what happened to each point (the stand-in's
    ``last_point_details``), every point is coloured by its fate at the second reported
    granularity (else the first), with a legend of :data:`STATUS_COLORS`.

    Parameters
    ----------
    colorized : array_like of uint8, shape (H, W, 3)
        The colorized depth.
    generator : object
        The mask generator (see :func:`generator_point_grid`).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    grid = generator_point_grid(generator, np.asarray(colorized).shape[:2])
    details, names = _point_details(generator)
    granularity = names[min(1, len(names) - 1)] if names else None
    chosen = [d for d in details if d.granularity == granularity]
    text = (f"{len(grid)} point prompts, fate at granularity '{granularity}'" if chosen
            else f"{len(grid)} point prompts ({int(round(np.sqrt(len(grid))))} per side)")
    fig, (ax,) = panels([(titled(text, source), colorized)], figsize=(8.4, 4.6) if chosen else (6, 4.9))
    for status, colour in STATUS_COLORS.items() if chosen else ():    # one scatter, one legend entry per status
        xy = np.array([d.point for d in chosen if d.status == status]).reshape(-1, 2)
        if len(xy):
            ax.scatter(*xy.T, s=9, c=colour, edgecolors="k", linewidths=0.3, label=f"{status} ({len(xy)})")
    if chosen:
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), title="fate of the point", markerscale=2)
    else:
        ax.scatter(grid[:, 0], grid[:, 1], s=6, c="white", edgecolors="k", linewidths=0.3)
    return finish(fig)


def point_status_table(generator):
    """How many grid points ended in each status, per granularity (stand-in generators only).

    The statuses follow SAM's automatic mask generator: ``wall`` (the point lies on an edge),
    ``duplicate`` (another point gave the same region), ``low quality`` (predicted-IoU filter),
    ``unstable`` (stability-score filter), ``nms`` (removed by box NMS), ``kept``.

    Parameters
    ----------
    generator : object
        The mask generator, after a run (its ``last_point_details`` are read).

    Returns
    -------
    RichTable or str
        One row per granularity and a last row ``all``, or a one-line note when the generator
        does not report per-point details.
    """
    details, names = _point_details(generator)
    if not names:
        return "(this generator does not report per-point details)"
    statuses = [s for s in STATUS_COLORS if any(d.status == s for d in details)]
    counts = [(name, Counter(d.status for d in details if d.granularity == name)) for name in names]
    rows = [{"granularity": name, **{s: count[s] for s in statuses}} for name, count in counts]
    rows.append({"granularity": "all", **{s: sum(r[s] for r in rows) for s in statuses}})
    return RichTable(rows, ["granularity"] + statuses)


def show_stability_of(generator, records, source=None):
    """SAM's stability score on the seed point of the kept proposal with the lowest stability score.

    The mask logits thresholded at +offset (tight) and at -offset (loose), and their IoU
    (``segment_anything.utils.amg.calculate_stability_score``), cropped to the loose mask's box
    plus 25 px, at the proposal's granularity: the closest call. It needs a generator exposing
    ``soft_logits``, ``stability_offset`` and ``stability_score_thresh`` (the stand-in); for SAM,
    whose logits are internal to its generator, a figure saying so is returned.

    Parameters
    ----------
    generator : object
        The mask generator that produced ``records``.
    records : sequence of dict
        One per proposal, with ``stability_score``, ``point_coords`` and optionally ``granularity``.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (logits, tight mask, loose mask).
    """
    if not hasattr(generator, "soft_logits") or not records:
        return note_figure("this generator does not expose its mask logits")
    record = min(records, key=lambda r: r["stability_score"])
    point, granularity = tuple(record["point_coords"][0]), record.get("granularity", "object")
    logits = generator.soft_logits(point, granularity)
    off = float(generator.stability_offset)
    score = float(calculate_stability_score(torch.from_numpy(logits[None]).float(), 0.0, off)[0])
    rows, cols = np.nonzero(logits > -off) if (logits > -off).any() else np.indices(logits.shape).reshape(2, -1)
    crop = (slice(max(min(rows) - 25, 0), max(rows) + 26), slice(max(min(cols) - 25, 0), max(cols) + 26))   # + 25 px
    logits = logits[crop]
    tight, loose = logits > off, logits > -off
    picture = np.array([(0.0, 0.0, 0.0), (1.0, 0.45, 0.0), (1.0, 1.0, 1.0)])[loose.astype(int) + tight]
    fig, axes = panels([(f"logits from the seed\n({granularity})", np.clip(logits, -1.0, 1.0),
                         {"cmap": "RdBu_r", "vmin": -1, "vmax": 1, "label": "logit (clipped to +-1)"}),
                        (f"tight: logit > +{off:g}\n{int(tight.sum())} px", tight,
                         {"cmap": "gray", "vmin": 0, "vmax": 1}),
                        (f"loose: logit > -{off:g}, {int(loose.sum())} px\n(orange: not in tight)", picture)],
                       title=titled(f"stability score = IoU(tight, loose) = {score:.3f} "
                                    f"(kept when >= {generator.stability_score_thresh})", source))
    for ax in axes:
        ax.plot(point[0] - crop[1].start, point[1] - crop[0].start, "y*", ms=12, mec="k")
    return finish(fig)


def show_proposal_gallery(image, masks, records=None, max_masks: int = 24, source=None):
    """One thumbnail per proposal (the first ``max_masks``), with its area and, when SAM-style
    ``records`` are given, its predicted IoU and stability score; five a row.

    Parameters
    ----------
    image : array_like of uint8, shape (H, W, 3)
        The picture the masks are drawn on (RGB or colorized depth).
    masks : array_like of bool, shape (M, H, W)
        The proposals.
    records : sequence of dict, optional
        One per mask, with ``predicted_iou`` and ``stability_score`` (SAM's generator records).
    max_masks : int, default 24
        Draw at most this many proposals.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    m = as_mask_stack(masks)
    n, colors = min(len(m), int(max_masks)), instance_colors(len(m))
    scores = ([f"\nIoU {r['predicted_iou']:.2f}, st. {r['stability_score']:.2f}" for r in records[:n]]
              if records is not None else [""] * n)
    entries = [(f"#{i}: {int(m[i].sum())} px" + scores[i],
                overlay_masks(image, m[i:i + 1], alpha=0.65, colors=colors[i:i + 1], dim=0.35)) for i in range(n)]
    more = f" (first {n} of {len(m)})" if len(m) > n else f" ({len(m)})"
    grid, figsize = grid_size(max(n, 1), 5, 1.92, 1 + (records is not None))
    return finish(panels(entries or [("", "no proposals")], grid, figsize, titled("raw proposals" + more, source))[0])


def union_table(report) -> str:
    """One line per union mask: ``mask i = j + k (+ l)`` and the IoU that removed it.

    Parameters
    ----------
    report : UnionMaskReport
        What :func:`~zisvfm_lite.algorithms.independent_masks.find_union_masks` returned.

    Returns
    -------
    str
        The lines, or a one-line note when there is no union mask.
    """
    if not report.union_indices:
        return "no union masks: every proposal is kept by Part 1"
    return "\n".join(f"mask {i:3d} = " + " + ".join(map(str, report.combinations[i]))
                     + f"   IoU {report.ious[i]:.3f}" for i in report.union_indices)


def show_union_masks(image, masks, report, max_rows: int = 4, source=None):
    """Each union mask Algorithm 1 removed, drawn as "this mask = that + that (IoU)".

    Parameters
    ----------
    image : array_like of uint8, shape (H, W, 3)
        The picture the masks are drawn on (RGB or colorized depth).
    masks : array_like of bool, shape (M, H, W)
        The proposals ``report`` was computed on.
    report : UnionMaskReport
        What :func:`~zisvfm_lite.algorithms.independent_masks.find_union_masks` returned.
    max_rows : int, default 4
        Draw at most this many union masks, one per row.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (a one-line note when there is no union mask).
    """
    m = as_mask_stack(masks)
    rows = list(report.union_indices)[:int(max_rows)]
    if not rows:
        return note_figure("no union masks found")
    width, colors = 1 + max(len(report.combinations[i]) for i in rows), instance_colors(len(m))

    def one(j, colour):
        return overlay_masks(image, m[j:j + 1], alpha=0.7, colors=[colour], dim=0.4)

    entries = [e for i, parts in ((i, report.combinations[i]) for i in rows)
               for e in [(f"union #{i} (IoU {report.ious[i]:.2f})", one(i, (1.0, 0.2, 0.2)))]
               + [(("+ " if col else "= ") + f"#{j}", one(j, colors[j])) for col, j in enumerate(parts)]
               + [None] * (width - 1 - len(parts))]
    title = f"Part 1: {len(report.union_indices)} union masks removed (showing {len(rows)})"
    return finish(panels(entries, (len(rows), width), (2.4 * width, 2.2 * len(rows) + 0.6), titled(title, source))[0])


def show_overlap_removal(image, survivors, independent, source=None):
    """Part 2 of Algorithm 1: how many surviving masks cover each pixel before, and the disjoint
    masks after (smallest masks keep contested pixels).

    Parameters
    ----------
    image : array_like of uint8, shape (H, W, 3)
        The picture the masks are drawn on (RGB or colorized depth).
    survivors : array_like of bool, shape (K, H, W)
        The masks after Part 1 (overlapping).
    independent : array_like of bool, shape (N, H, W)
        The independent masks M' after Part 2 (disjoint).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (coverage map, survivors, independent masks).
    """
    s, ind = as_mask_stack(survivors), as_mask_stack(independent)
    coverage = s.sum(axis=0) if len(s) else np.zeros(ind.shape[1:], int)
    return finish(panels([(f"before: {int((coverage > 1).sum())} px\nin more than 1 mask", coverage,
                           {"cmap": "magma", "vmin": 0, "vmax": max(3, coverage.max()), "label": "masks per pixel"}),
                          (f"{len(s)} masks after Part 1\n(overlapping)", overlay_masks(image, s, alpha=0.35)),
                          (f"{len(ind)} independent masks\n(disjoint)", overlay_masks(image, ind, alpha=0.6))],
                         figsize=(9.6, 3.3), title=titled("Part 2: subtract overlaps, smallest mask first", source))[0])


def algorithm1_counts(raw, report, independent) -> str:
    """The mask counts through Algorithm 1: raw -> after Part 1 -> independent.

    Parameters
    ----------
    raw : array_like of bool, shape (M, H, W)
        The raw proposals.
    report : UnionMaskReport
        Part 1's report on ``raw``.
    independent : array_like of bool, shape (N, H, W)
        The independent masks M'.

    Returns
    -------
    str
        Five aligned lines of counts.
    """
    n_raw, n_union, n_ind = len(as_mask_stack(raw)), len(report.union_indices), len(as_mask_stack(independent))
    counts = {"raw proposals:": n_raw, "union masks removed (Part 1):": n_union, "after Part 1:": n_raw - n_union,
              "emptied by Part 2:": n_raw - n_union - n_ind, "independent masks M':": n_ind}
    return "\n".join(f"{name:<30}{n}" for name, n in counts.items())
