"""Figures for notebook 01, stage 1: colorized depth, the automatic mask generator, Algorithm 1."""
from __future__ import annotations

from collections import Counter

import numpy as np

from ..algorithms.depth_colormap import RELEASED_COLORIZATION, colorize_depth
from ..algorithms.independent_masks import find_union_masks
from ..constants import ALGORITHM1_K_MAX, ALGORITHM1_THETA
from ..validation import as_mask_stack
from .common import finish, format_table, hide_axes, image_grid, instance_colors, overlay_masks, titled

#: Colours of the point-grid statuses reported by the stand-in generator.
STATUS_COLORS = {"kept": "lime", "nms": "orange", "duplicate": "white", "unstable": "red",
                 "low quality": "magenta", "small": "cyan", "wall": "black"}


def show_colorizations(depth, title: str = "what SAM sees: depth as a colour image"):
    """The depth map as SAM could see it, three ways.

    Raw grey values (near dark, far light, holes red), the paper's viridis on depth and the
    released code's inferno on inverse depth (``RELEASED_COLORIZATION``).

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
    import matplotlib.pyplot as plt

    panels = [("raw depth as grey\n(near dark, holes red)", colorize_depth(depth, "gray", hole_color=(220, 30, 30))),
              ("paper: viridis on depth\n(holes black)", colorize_depth(depth, "viridis")),
              ("released code: inferno\non 1/depth", colorize_depth(depth, **RELEASED_COLORIZATION))]
    fig, axes = plt.subplots(1, 3, figsize=(9.6, 2.9))
    for ax, (name, image) in zip(axes, panels):
        ax.imshow(image)
        ax.set_title(name)
    hide_axes(axes)
    fig.suptitle(title)
    finish(fig)
    return fig


def show_rgb_vs_depth_edges(rgb, depth, title: str = "texture edges (RGB) vs geometry edges (depth)"):
    """Why depth: Canny edges of the RGB image next to those of the colorized depth.

    The RGB edges follow texture, print and shadows; those of the colorized depth follow object
    outlines. Both come from OpenCV with the same thresholds (50, 150).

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
    import cv2
    import matplotlib.pyplot as plt

    gray_rgb = cv2.cvtColor(np.asarray(rgb, np.uint8), cv2.COLOR_RGB2GRAY)
    gray_depth = cv2.cvtColor(colorize_depth(depth, "viridis"), cv2.COLOR_RGB2GRAY)
    edges = [cv2.Canny(g, 50, 150) > 0 for g in (gray_rgb, gray_depth)]
    fig, axes = plt.subplots(1, 2, figsize=(8, 3.0))
    for ax, e, name in zip(axes, edges, ("RGB", "colorized depth")):
        ax.imshow(~e, cmap="gray")
        ax.set_title(f"Canny edges of the {name}:\n{100 * e.mean():.1f} % of pixels")
    hide_axes(axes)
    fig.suptitle(title)
    finish(fig)
    return fig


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
    from segment_anything.utils.amg import build_point_grid

    n = int(getattr(generator, "points_per_side", None) or 32)
    h, w = shape
    return build_point_grid(n) * np.array([w, h], dtype=np.float64)


def show_point_grid(colorized, generator, granularity: str | None = None, source=None):
    """The generator's grid of point prompts on the colorized depth.

    When the generator reports what happened to each point (the stand-in's
    ``last_point_details``), every point is coloured by its fate at ``granularity`` (default: the
    coarsest whole-object level), with a legend of :data:`STATUS_COLORS`.

    Parameters
    ----------
    colorized : array_like of uint8, shape (H, W, 3)
        The colorized depth.
    generator : object
        The mask generator (see :func:`generator_point_grid`).
    granularity : str, optional
        Which granularity's fates to show (default: the second reported, else the first).
    source : object or bool, optional
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D

    grid = generator_point_grid(generator, np.asarray(colorized).shape[:2])
    details = list(getattr(generator, "last_point_details", None) or [])
    fig, ax = plt.subplots(figsize=(8.2, 4.6) if getattr(generator, "last_point_details", None) else (6, 4.9))
    ax.imshow(colorized)
    if details:
        names = sorted({d.granularity for d in details}, key=[d.granularity for d in details].index)
        granularity = granularity or (names[1] if len(names) > 1 else names[0])
        chosen = [d for d in details if d.granularity == granularity]
        pts = np.array([d.point for d in chosen])
        colors = [STATUS_COLORS.get(d.status, "gray") for d in chosen]
        ax.scatter(pts[:, 0], pts[:, 1], s=9, c=colors, edgecolors="k", linewidths=0.3)
        counts = Counter(d.status for d in chosen)
        handles = [Line2D([], [], marker="o", ls="", color=STATUS_COLORS.get(s, "gray"), markeredgecolor="k",
                          label=f"{s} ({counts[s]})") for s in STATUS_COLORS if counts[s]]
        ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), title="fate of the point")
        ax.set_title(titled(f"{len(grid)} point prompts, fate at granularity '{granularity}'", source))
    else:
        ax.scatter(grid[:, 0], grid[:, 1], s=6, c="white", edgecolors="k", linewidths=0.3)
        ax.set_title(titled(f"{len(grid)} point prompts ({int(round(np.sqrt(len(grid))))} per side)", source))
    hide_axes(ax)
    finish(fig)
    return fig


def point_status_table(generator) -> str:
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
    str
        The plain-text table with a last row ``all``, or a one-line note when the generator does
        not report per-point details.
    """
    details = list(getattr(generator, "last_point_details", None) or [])
    if not details:
        return "(this generator does not report per-point details)"
    names = sorted({d.granularity for d in details}, key=[d.granularity for d in details].index)
    statuses = [s for s in STATUS_COLORS if any(d.status == s for d in details)]
    rows = []
    for name in names:
        counts = Counter(d.status for d in details if d.granularity == name)
        rows.append({"granularity": name, **{s: counts[s] for s in statuses}})
    rows.append({"granularity": "all", **{s: sum(r[s] for r in rows) for s in statuses}})
    return format_table(rows, statuses, index="granularity")


def show_stability(generator, point, granularity: str = "object", source=None, margin: int = 25):
    """SAM's stability score on one seed point.

    The mask logits thresholded at +offset (tight) and at -offset (loose), and their IoU
    (``segment_anything.utils.amg.calculate_stability_score``).

    The panels are cropped to the loose mask's box (plus ``margin`` px). Needs a generator
    exposing ``soft_logits`` and ``stability_offset`` (the stand-in); SAM's own logits are
    internal to its generator.

    Parameters
    ----------
    generator : object
        A generator with ``soft_logits(point, granularity)``, ``stability_offset`` and
        ``stability_score_thresh`` (the stand-in).
    point : tuple of float
        The seed point ``(x, y)`` in pixels.
    granularity : str, default "object"
        The granularity passed to ``soft_logits``.
    source : object or bool, optional
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.
    margin : int, default 25
        Pixels added around the loose mask's box.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (logits, tight mask, loose mask).

    Raises
    ------
    ValueError
        If ``generator`` has no ``soft_logits``.
    """
    import matplotlib.pyplot as plt
    import torch
    from segment_anything.utils.amg import calculate_stability_score

    if not hasattr(generator, "soft_logits"):
        raise ValueError("generator: expected a generator with soft_logits() (the stand-in), "
                         f"got {type(generator).__name__}")
    logits = generator.soft_logits(point, granularity)
    off = float(generator.stability_offset)
    score = float(calculate_stability_score(torch.from_numpy(logits[None]).float(), 0.0, off)[0])
    tight, loose = logits > off, logits > -off
    rows, cols = np.nonzero(loose) if loose.any() else (np.array([0, logits.shape[0] - 1]),
                                                         np.array([0, logits.shape[1] - 1]))
    r0, r1 = max(rows.min() - margin, 0), min(rows.max() + margin + 1, logits.shape[0])
    c0, c1 = max(cols.min() - margin, 0), min(cols.max() + margin + 1, logits.shape[1])
    crop = (slice(r0, r1), slice(c0, c1))
    fig, axes = plt.subplots(1, 3, figsize=(9.6, 3.2))
    im = axes[0].imshow(np.clip(logits[crop], -1.0, 1.0), cmap="RdBu_r", vmin=-1, vmax=1)
    fig.colorbar(im, ax=axes[0], fraction=0.046, pad=0.02, label="logit (clipped to +-1)")
    axes[0].set_title(f"logits from the seed\n({granularity})")
    axes[1].imshow(tight[crop], cmap="gray", vmin=0, vmax=1)
    axes[1].set_title(f"tight: logit > +{off:g}\n{int(tight.sum())} px")
    flip = np.zeros(tight[crop].shape + (3,))
    flip[loose[crop]] = (0.55, 0.55, 0.55)
    flip[tight[crop]] = (1.0, 1.0, 1.0)
    flip[loose[crop] & ~tight[crop]] = (1.0, 0.45, 0.0)
    axes[2].imshow(flip)
    axes[2].set_title(f"loose: logit > -{off:g}, {int(loose.sum())} px\n(orange: not in tight)")
    for ax in axes:
        ax.plot(point[0] - c0, point[1] - r0, "y*", ms=12, mec="k")
    hide_axes(axes)
    fig.suptitle(titled(f"stability score = IoU(tight, loose) = {score:.3f} "
                        f"(kept when >= {generator.stability_score_thresh})", source))
    finish(fig)
    return fig


def show_proposal_gallery(image, masks, records=None, max_masks: int = 24, ncols: int = 5,
                          title: str = "raw proposals", source=None):
    """One thumbnail per proposal (the first ``max_masks``), with its area.

    When SAM-style ``records`` are given, each thumbnail also shows its predicted IoU and
    stability score.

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
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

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
            r = records[i]
            text += f"\nIoU {r['predicted_iou']:.2f}, st. {r['stability_score']:.2f}"
        ax.set_title(text)
    if n == 0:
        axes[0].text(0.5, 0.5, "no proposals", ha="center", va="center", transform=axes[0].transAxes)
    more = f" (first {n} of {len(m)})" if len(m) > n else f" ({len(m)})"
    fig.suptitle(titled(title + more, source))
    finish(fig)
    return fig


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
    lines = [f"mask {i:3d} = " + " + ".join(f"{j}" for j in report.combinations[i])
             + f"   IoU {report.ious[i]:.3f}" for i in report.union_indices]
    return "\n".join(lines)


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
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (a one-line note when there is no union mask).
    """
    import matplotlib.pyplot as plt

    m = as_mask_stack(masks)
    rows = list(report.union_indices)[:int(max_rows)]
    if not rows:
        fig, ax = plt.subplots(figsize=(4, 1.2))
        ax.text(0.5, 0.5, "no union masks found", ha="center", va="center")
        hide_axes(ax)
        return fig
    width = 1 + max(len(report.combinations[i]) for i in rows)
    fig, axes = plt.subplots(len(rows), width, figsize=(2.4 * width, 2.2 * len(rows) + 0.6), squeeze=False)
    hide_axes(axes)
    colors = instance_colors(len(m))
    for row, i in zip(axes, rows):
        combo = report.combinations[i]
        row[0].imshow(overlay_masks(image, m[i:i + 1], alpha=0.7, colors=[[1.0, 0.2, 0.2]], dim=0.4))
        row[0].set_title(f"union #{i} (IoU {report.ious[i]:.2f})")
        for col, j in enumerate(combo, start=1):
            row[col].imshow(overlay_masks(image, m[j:j + 1], alpha=0.7, colors=colors[j:j + 1], dim=0.4))
            row[col].set_title(("= " if col == 1 else "+ ") + f"#{j}")
    fig.suptitle(titled(f"Part 1: {len(report.union_indices)} union masks removed "
                        f"(showing {len(rows)})", source))
    finish(fig)
    return fig


def show_overlap_removal(image, survivors, independent, source=None):
    """Part 2 of Algorithm 1: overlaps before, disjoint masks after.

    How many surviving masks cover each pixel before, and the disjoint masks after (smallest
    masks keep contested pixels).

    Parameters
    ----------
    image : array_like, shape (H, W, 3) uint8 or (H, W)
        The picture the masks are drawn on (RGB or colorized depth).
    survivors : array_like of bool, shape (K, H, W)
        The masks after Part 1 (overlapping).
    independent : array_like of bool, shape (N, H, W)
        The independent masks M' after Part 2 (disjoint).
    source : object or bool, optional
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (coverage map, survivors, independent masks).
    """
    import matplotlib.pyplot as plt

    s = as_mask_stack(survivors)
    ind = as_mask_stack(independent)
    fig, axes = plt.subplots(1, 3, figsize=(9.6, 3.2))
    coverage = s.sum(axis=0) if len(s) else np.zeros(ind.shape[1:], int)
    im = axes[0].imshow(coverage, cmap="magma", vmin=0, vmax=max(3, int(coverage.max())))
    fig.colorbar(im, ax=axes[0], fraction=0.046, pad=0.02, label="masks per pixel")
    axes[0].set_title(f"before: {int((coverage > 1).sum())} px\nin more than 1 mask")
    axes[1].imshow(overlay_masks(image, s, alpha=0.35, outline=True))
    axes[1].set_title(f"{len(s)} masks after Part 1\n(overlapping)")
    axes[2].imshow(overlay_masks(image, ind, alpha=0.6, outline=True))
    axes[2].set_title(f"{len(ind)} independent masks\n(disjoint)")
    hide_axes(axes)
    fig.suptitle(titled("Part 2: subtract overlaps, smallest mask first", source))
    finish(fig)
    return fig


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
    n_raw = len(as_mask_stack(raw))
    n_union = len(report.union_indices)
    n_ind = len(as_mask_stack(independent))
    return (f"raw proposals:               {n_raw}\n"
            f"union masks removed (Part 1): {n_union}\n"
            f"after Part 1:                {n_raw - n_union}\n"
            f"emptied by Part 2:           {n_raw - n_union - n_ind}\n"
            f"independent masks M':        {n_ind}")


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
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib.pyplot as plt

    if not hasattr(generator, "soft_logits") or not records:
        fig, ax = plt.subplots(figsize=(5, 1.2))
        ax.text(0.5, 0.5, "this generator does not expose its mask logits", ha="center", va="center")
        hide_axes(ax)
        return fig
    if index is None:
        index = int(np.argmin([r["stability_score"] for r in records]))
    record = records[int(index)]
    point = tuple(record["point_coords"][0])
    return show_stability(generator, point, record.get("granularity", "object"), source)
