"""Figures for notebook 01, stage 1: colorized depth, the automatic mask generator, Algorithm 1."""
from __future__ import annotations

from collections import Counter

import cv2
import numpy as np
import torch
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.lines import Line2D
from segment_anything.utils.amg import build_point_grid, calculate_stability_score

from ..algorithms.depth_colormap import INVERSE_DEPTH_OFFSET, RELEASED_COLORIZATION, colorize_depth
from ..algorithms.independent_masks import find_union_masks
from ..constants import ALGORITHM1_K_MAX, ALGORITHM1_THETA
from ..validation import as_mask_stack
from .common import (RichTable, colorbar, depth_colorbar, finish, hide_axes, image_grid, instance_colors,
                     overlay_masks, subplots, titled)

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
    fig, axes = subplots(1, 3, figsize=(9.6, 3.0))
    axes[0].imshow(colorize_depth(depth, "gray", hole_color=(220, 30, 30)))
    axes[0].set_title("raw depth as grey\n(near dark, holes red)")
    depth_colorbar(axes[0], depth, "gray")
    axes[1].imshow(colorize_depth(depth, "viridis"))
    axes[1].set_title("paper: viridis on depth\n(holes black)")
    depth_colorbar(axes[1], depth)
    axes[2].imshow(colorize_depth(depth, **RELEASED_COLORIZATION))
    axes[2].set_title("released code: inferno\non 1/depth")
    colorbar(axes[2], ScalarMappable(Normalize(inverse.min(), inverse.max()), "inferno"), "1 / depth (1/mm)")
    hide_axes(axes)
    fig.suptitle(title)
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
    grays = [cv2.cvtColor(np.asarray(image, np.uint8), cv2.COLOR_RGB2GRAY)
             for image in (rgb, colorize_depth(depth, "viridis"))]
    fig, axes = subplots(1, 2, figsize=(8, 3.2))
    for ax, gray, name in zip(axes, grays, ("RGB", "colorized depth")):
        edges = cv2.Canny(gray, 50, 150) > 0
        ax.imshow(~edges, cmap="gray")
        ax.set_title(f"Canny edges of the {name}:\n{100 * edges.mean():.1f} % of pixels")
    hide_axes(axes)
    fig.suptitle(title)
    return finish(fig)


def generator_point_grid(generator, shape) -> np.ndarray:
    """The (N, 2) pixel (x, y) point prompts that the automatic mask generator lays on the image.

    Uses the generator's own ``point_grid`` when it has one (the stand-in), otherwise SAM's
    ``build_point_grid`` with the generator's ``points_per_side`` (32 by default).

    Parameters
    ----------
    generator : object
        A mask generator: the stand-in (with ``point_grid``) or SAM's ``SamAutomaticMaskGenerator``.
    shape : tuple of int
        ``(H, W)`` of the image.

    Returns
    -------
    numpy.ndarray, shape (N, 2)
        Pixel coordinates (x, y) of the points.
    """
    if hasattr(generator, "point_grid"):
        return np.asarray(generator.point_grid(tuple(shape)))
    n = int(getattr(generator, "points_per_side", None) or 32)
    return build_point_grid(n) * np.array([shape[1], shape[0]], dtype=np.float64)


def _point_details(generator, granularity=None):
    """(granularity names, the chosen granularity, its point details) of the generator's last run."""
    details = list(getattr(generator, "last_point_details", None) or [])
    names = list(dict.fromkeys(d.granularity for d in details))
    chosen = granularity or (names[1] if len(names) > 1 else names[0]) if names else None
    return names, chosen, [d for d in details if d.granularity == chosen]


def show_point_grid(colorized, generator, granularity: str | None = None, source=None):
    """The generator's grid of point prompts on the colorized depth.

    When the generator reports what happened to each point (the stand-in's
    ``last_point_details``), every point is coloured by its fate at ``granularity`` (default: the
    second reported, else the first), with a legend of :data:`STATUS_COLORS`.

    Parameters
    ----------
    colorized : array_like of uint8, shape (H, W, 3)
        The colorized depth.
    generator : object
        The mask generator (see :func:`generator_point_grid`).
    granularity : str, optional
        Which granularity's fates to show.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    grid = generator_point_grid(generator, np.asarray(colorized).shape[:2])
    _, granularity, chosen = _point_details(generator, granularity)
    fig, ax = subplots(figsize=(8.4, 4.6) if chosen else (6, 4.9))
    ax.imshow(colorized)
    if chosen:
        pts = np.array([d.point for d in chosen])
        ax.scatter(pts[:, 0], pts[:, 1], s=9, c=[STATUS_COLORS.get(d.status, "gray") for d in chosen],
                   edgecolors="k", linewidths=0.3)
        counts = Counter(d.status for d in chosen)
        handles = [Line2D([], [], marker="o", ls="", color=STATUS_COLORS[s], markeredgecolor="k",
                          label=f"{s} ({counts[s]})") for s in STATUS_COLORS if counts[s]]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="fate of the point")
        ax.set_title(titled(f"{len(grid)} point prompts, fate at granularity '{granularity}'", source))
    else:
        ax.scatter(grid[:, 0], grid[:, 1], s=6, c="white", edgecolors="k", linewidths=0.3)
        ax.set_title(titled(f"{len(grid)} point prompts ({int(round(np.sqrt(len(grid))))} per side)", source))
    hide_axes(ax)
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
    names, _, _ = _point_details(generator)
    if not names:
        return "(this generator does not report per-point details)"
    details = generator.last_point_details
    statuses = [s for s in STATUS_COLORS if any(d.status == s for d in details)]
    rows = [{"granularity": name, **Counter(d.status for d in details if d.granularity == name)} for name in names]
    rows = [{"granularity": r["granularity"], **{s: r.get(s, 0) for s in statuses}} for r in rows]
    rows.append({"granularity": "all", **{s: sum(r[s] for r in rows) for s in statuses}})
    return RichTable(rows, ["granularity"] + statuses)


def _crop_box(mask, margin: int) -> tuple[slice, slice]:
    """Rows and columns of ``mask``'s bounding box plus ``margin`` px (the whole image when empty)."""
    rows, cols = np.nonzero(mask) if mask.any() else ([0, mask.shape[0] - 1], [0, mask.shape[1] - 1])
    return (slice(max(min(rows) - margin, 0), min(max(rows) + margin + 1, mask.shape[0])),
            slice(max(min(cols) - margin, 0), min(max(cols) + margin + 1, mask.shape[1])))


def show_stability(generator, point, granularity: str = "object", source=None, margin: int = 25):
    """SAM's stability score on one seed point: the mask logits thresholded at +offset (tight)
    and at -offset (loose), and their IoU (``segment_anything.utils.amg.calculate_stability_score``).

    The panels are cropped to the loose mask's box (plus ``margin`` px). Needs a generator
    exposing ``soft_logits``, ``stability_offset`` and ``stability_score_thresh`` (the stand-in);
    SAM's own logits are internal to its generator.

    Parameters
    ----------
    generator : object
        The stand-in generator.
    point : tuple of float
        The seed point ``(x, y)`` in pixels.
    granularity : str, default "object"
        The granularity passed to ``soft_logits``.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).
    margin : int, default 25
        Pixels added around the loose mask's box.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (logits, tight mask, loose mask).

    Raises
    ------
    TypeError
        If ``generator`` has no ``soft_logits``.
    """
    if not hasattr(generator, "soft_logits"):
        raise TypeError(f"generator: expected a generator with soft_logits() (the stand-in), got "
                        f"{type(generator).__name__}")
    logits = generator.soft_logits(point, granularity)
    off = float(generator.stability_offset)
    score = float(calculate_stability_score(torch.from_numpy(logits[None]).float(), 0.0, off)[0])
    crop = _crop_box(logits > -off, margin)
    logits = logits[crop]
    tight, loose = logits > off, logits > -off
    picture = np.zeros(tight.shape + (3,))
    picture[loose] = (1.0, 0.45, 0.0)
    picture[tight] = (1.0, 1.0, 1.0)
    fig, axes = subplots(1, 3, figsize=(9.6, 3.4))
    colorbar(axes[0], axes[0].imshow(np.clip(logits, -1.0, 1.0), cmap="RdBu_r", vmin=-1, vmax=1),
             "logit (clipped to +-1)")
    axes[0].set_title(f"logits from the seed\n({granularity})")
    axes[1].imshow(tight, cmap="gray", vmin=0, vmax=1)
    axes[1].set_title(f"tight: logit > +{off:g}\n{int(tight.sum())} px")
    axes[2].imshow(picture)
    axes[2].set_title(f"loose: logit > -{off:g}, {int(loose.sum())} px\n(orange: not in tight)")
    for ax in axes:
        ax.plot(point[0] - crop[1].start, point[1] - crop[0].start, "y*", ms=12, mec="k")
    hide_axes(axes)
    fig.suptitle(titled(f"stability score = IoU(tight, loose) = {score:.3f} "
                        f"(kept when >= {generator.stability_score_thresh})", source))
    return finish(fig)


def show_stability_of(generator, records, index: int | None = None, source=None):
    """:func:`show_stability` for the seed point of proposal ``index`` at its granularity.

    The default proposal is the kept one with the lowest stability score, the closest call; a
    figure saying so is returned when the generator does not expose its logits (SAM).

    Parameters
    ----------
    generator : object
        The mask generator that produced ``records``.
    records : sequence of dict
        One per proposal, with ``stability_score``, ``point_coords`` and optionally ``granularity``.
    index : int, optional
        The proposal whose seed point is shown (default: lowest stability score).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    if not hasattr(generator, "soft_logits") or not records:
        return _note_figure("this generator does not expose its mask logits")
    index = int(np.argmin([r["stability_score"] for r in records])) if index is None else int(index)
    record = records[index]
    return show_stability(generator, tuple(record["point_coords"][0]), record.get("granularity", "object"), source)


def _note_figure(text: str):
    fig, ax = subplots(figsize=(5, 1.2))
    ax.text(0.5, 0.5, text, ha="center", va="center")
    hide_axes(ax)
    return fig


def show_proposal_gallery(image, masks, records=None, max_masks: int = 24, ncols: int = 5,
                          title: str = "raw proposals", source=None):
    """One thumbnail per proposal (the first ``max_masks``), with its area and, when SAM-style
    ``records`` are given, its predicted IoU and stability score.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) uint8 or (H, W)
        The picture the masks are drawn on (RGB or colorized depth).
    masks : array_like of bool, shape (M, H, W)
        The proposals.
    records : sequence of dict, optional
        One per mask, with ``predicted_iou`` and ``stability_score`` (SAM's generator records).
    max_masks : int, default 24
        Draw at most this many proposals.
    ncols : int, default 5
        Columns of the grid.
    title : str, default "raw proposals"
        The figure title (the count is appended).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    m = as_mask_stack(masks)
    n = min(len(m), int(max_masks))
    fig, axes = image_grid(max(n, 1), ncols, cell=1.92, title_lines=2 if records is not None else 1)
    colors = instance_colors(len(m))
    for i, ax in enumerate(axes[:n]):
        ax.imshow(overlay_masks(image, m[i:i + 1], alpha=0.65, colors=colors[i:i + 1], dim=0.35))
        text = f"#{i}: {int(m[i].sum())} px"
        if records is not None:
            text += f"\nIoU {records[i]['predicted_iou']:.2f}, st. {records[i]['stability_score']:.2f}"
        ax.set_title(text)
    if n == 0:
        axes[0].text(0.5, 0.5, "no proposals", ha="center", va="center", transform=axes[0].transAxes)
    more = f" (first {n} of {len(m)})" if len(m) > n else f" ({len(m)})"
    fig.suptitle(titled(title + more, source))
    return finish(fig)


def union_report(masks, iou_threshold: float = ALGORITHM1_THETA, max_combination: int = ALGORITHM1_K_MAX):
    """Part 1 of Algorithm 1 on ``masks`` (see ``find_union_masks``), for the drawings below.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        The proposals.
    iou_threshold : float, default ALGORITHM1_THETA
        theta (paper 0.8).
    max_combination : int, default ALGORITHM1_K_MAX
        k_max (paper 3).

    Returns
    -------
    UnionMaskReport
        As :func:`~zisvfm_lite.algorithms.independent_masks.find_union_masks` returns.
    """
    return find_union_masks(masks, iou_threshold, max_combination)


def union_table(report) -> str:
    """One line per union mask: ``mask i = j + k (+ l)`` and the IoU that removed it.

    Parameters
    ----------
    report : UnionMaskReport
        What :func:`union_report` returned.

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
    image : array_like, shape (H, W, 3) uint8 or (H, W)
        The picture the masks are drawn on (RGB or colorized depth).
    masks : array_like of bool, shape (M, H, W)
        The proposals ``report`` was computed on.
    report : UnionMaskReport
        What :func:`union_report` returned.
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
        return _note_figure("no union masks found")
    width = 1 + max(len(report.combinations[i]) for i in rows)
    fig, axes = subplots(len(rows), width, figsize=(2.4 * width, 2.2 * len(rows) + 0.6), squeeze=False)
    hide_axes(axes)
    colors = instance_colors(len(m))
    for row, i in zip(axes, rows):
        row[0].imshow(overlay_masks(image, m[i:i + 1], alpha=0.7, colors=[[1.0, 0.2, 0.2]], dim=0.4))
        row[0].set_title(f"union #{i} (IoU {report.ious[i]:.2f})")
        for col, j in enumerate(report.combinations[i], start=1):
            row[col].imshow(overlay_masks(image, m[j:j + 1], alpha=0.7, colors=colors[j:j + 1], dim=0.4))
            row[col].set_title(("= " if col == 1 else "+ ") + f"#{j}")
    fig.suptitle(titled(f"Part 1: {len(report.union_indices)} union masks removed (showing {len(rows)})", source))
    return finish(fig)


def show_overlap_removal(image, survivors, independent, source=None):
    """Part 2 of Algorithm 1: how many surviving masks cover each pixel before, and the disjoint
    masks after (smallest masks keep contested pixels).

    Parameters
    ----------
    image : array_like, shape (H, W, 3) uint8 or (H, W)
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
    fig, axes = subplots(1, 3, figsize=(9.6, 3.3))
    colorbar(axes[0], axes[0].imshow(coverage, cmap="magma", vmin=0, vmax=max(3, int(coverage.max()))),
             "masks per pixel")
    axes[0].set_title(f"before: {int((coverage > 1).sum())} px\nin more than 1 mask")
    axes[1].imshow(overlay_masks(image, s, alpha=0.35))
    axes[1].set_title(f"{len(s)} masks after Part 1\n(overlapping)")
    axes[2].imshow(overlay_masks(image, ind, alpha=0.6))
    axes[2].set_title(f"{len(ind)} independent masks\n(disjoint)")
    hide_axes(axes)
    fig.suptitle(titled("Part 2: subtract overlaps, smallest mask first", source))
    return finish(fig)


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
    return (f"raw proposals:               {n_raw}\n"
            f"union masks removed (Part 1): {n_union}\n"
            f"after Part 1:                {n_raw - n_union}\n"
            f"emptied by Part 2:           {n_raw - n_union - n_ind}\n"
            f"independent masks M':        {n_ind}")
