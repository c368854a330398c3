"""Figures for notebook 03, stage 3: point prompts inside the object proposals and the masks
the prompted segmenter returns (Sec. III-E, Table V)."""
from __future__ import annotations

import numpy as np
from matplotlib.patches import Rectangle
from skimage.segmentation import find_boundaries

from ..evaluation import METRIC_KEYS
from ..validation import as_mask_stack
from .common import RichTable, finish, hide_axes, instance_colors, overlay_masks, subplots, titled
from .evaluation import METRIC_TITLES

PROMPT_TITLES = {"kmedoids": "K-Medoids centres (paper)", "random": "random points", "box": "boxes"}


def _draw_prompts(ax, points=None, boxes=None, colors=None):
    for p, color in zip(points or [], colors):
        p = np.asarray(p)
        ax.scatter(p[:, 0], p[:, 1], marker="*", s=70, color=color, edgecolors="k", linewidths=0.6)
    for (x0, y0, x1, y1), color in zip(np.asarray(boxes if boxes is not None else []), colors):
        ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False, ec=color, lw=1.5))


def show_point_prompts(rgb, proposals, points, source=None, title: str | None = None):
    """The object proposals M_o with the positive point prompts sampled in each.

    Parameters
    ----------
    rgb : array_like of uint8, shape (H, W, 3)
        The colour image.
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    points : list of array_like, each shape (K, 2)
        The (x, y) pixel prompts of each proposal, in the order of ``proposals``.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).
    title : str, optional
        The axes title (default: how many K-Medoids prompts in how many proposals).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    m = as_mask_stack(proposals)
    colors = instance_colors(len(m))
    fig, ax = subplots(figsize=(6, 4.8))
    ax.imshow(overlay_masks(rgb, m, alpha=0.45, colors=colors))
    _draw_prompts(ax, points=points, colors=colors)
    hide_axes(ax)
    n = len(points[0]) if points else 0
    ax.set_title(titled(title or f"{n} K-Medoids point prompts in each of {len(m)} proposals", source))
    return finish(fig)


def show_prompt_comparison(rgb, proposals, variants: dict, source=None):
    """One column per prompt type of Table V: the prompts on the proposals (top) and the masks
    the segmenter returned for them (bottom).

    Parameters
    ----------
    rgb : array_like of uint8, shape (H, W, 3)
        The colour image.
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    variants : dict of str to PromptVariant
        ``{prompt type: variant}`` (``points``, ``boxes``, ``masks``) as ``prompt_variants`` returns it.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (2 rows, one column per variant).
    """
    m = as_mask_stack(proposals)
    colors = instance_colors(len(m))
    fig, axes = subplots(2, len(variants), figsize=(min(3.2 * len(variants), 9.6), 6.0), squeeze=False)
    for col, (kind, v) in enumerate(variants.items()):
        axes[0, col].imshow(overlay_masks(rgb, m, alpha=0.35, colors=colors))
        _draw_prompts(axes[0, col], points=v.points, boxes=v.boxes, colors=colors)
        axes[0, col].set_title(PROMPT_TITLES.get(kind, kind))
        axes[1, col].imshow(overlay_masks(rgb, v.masks, alpha=0.6, colors=colors))
        axes[1, col].set_title("prompted masks")
    hide_axes(axes)
    fig.suptitle(titled("prompt types of Table V on the same proposals", source))
    return finish(fig)


def edge_changes(proposals, final) -> list[dict]:
    """Per object: proposal area, prompted-mask area, pixels added and removed, and their IoU.

    Parameters
    ----------
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    final : array_like of bool, shape (N, H, W)
        The prompted mask of each proposal, in the same order.

    Returns
    -------
    list of dict
        One per object: ``object``, ``proposal px``, ``prompted px``, ``added``, ``removed``,
        ``IoU`` (1.0 when both masks are empty).

    Raises
    ------
    ValueError
        If ``final`` does not hold one mask per proposal of the same image size.
    """
    p = as_mask_stack(proposals)
    f = as_mask_stack(final, "final", image_shape=p.shape[1:])
    if len(p) != len(f):
        raise ValueError(f"final: expected one mask per proposal ({len(p)}), got {len(f)}")
    rows = []
    for i, (a, b) in enumerate(zip(p, f)):
        union = int((a | b).sum())
        rows.append({"object": i, "proposal px": int(a.sum()), "prompted px": int(b.sum()),
                     "added": int((b & ~a).sum()), "removed": int((a & ~b).sum()),
                     "IoU": (int((a & b).sum()) / union) if union else 1.0})
    return rows


def edge_change_table(proposals, final) -> RichTable:
    """:func:`edge_changes` as a table.

    Parameters
    ----------
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    final : array_like of bool, shape (N, H, W)
        The prompted mask of each proposal, in the same order.

    Returns
    -------
    RichTable
        One row per object.
    """
    return RichTable(edge_changes(proposals, final), ["object", "proposal px", "prompted px", "added", "removed",
                                                      "IoU"], digits=3)


def show_edge_changes(rgb, proposals, final, source=None):
    """Where stage 3 moved the object borders: proposal outlines vs prompted-mask outlines, and
    the pixels added (green) and removed (red) by prompting on RGB.

    Parameters
    ----------
    rgb : array_like of uint8, shape (H, W, 3)
        The colour image.
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    final : array_like of bool, shape (N, H, W)
        The prompted masks, same image size.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two panels).
    """
    p = as_mask_stack(proposals)
    f = as_mask_stack(final, "final", image_shape=p.shape[1:])
    rgb = np.asarray(rgb)
    outlines = rgb.astype(float) / 255 * 0.6
    for masks, colour in ((p, (1.0, 1.0, 0.0)), (f, (0.0, 1.0, 1.0))):
        for mask in masks:
            outlines[find_boundaries(mask, mode="inner")] = colour
    added, removed = (f & ~p).any(axis=0), (p & ~f).any(axis=0)
    diff = rgb.astype(float) / 255 * 0.45
    diff[added], diff[removed] = (0.1, 0.9, 0.1), (0.95, 0.1, 0.1)
    fig, axes = subplots(1, 2, figsize=(9.6, 4.2))
    axes[0].imshow(outlines)
    axes[0].set_title("outlines: proposal (yellow)\nvs prompted (cyan)")
    axes[1].imshow(diff)
    axes[1].set_title(f"added {int(added.sum())} px (green),\nremoved {int(removed.sum())} px (red)")
    hide_axes(axes)
    fig.suptitle(titled("stage 3: what prompting on RGB changed", source))
    return finish(fig)


def prompting_gain_table(gain) -> RichTable:
    """The scene's metrics without stage 3 and with it, in percent, one decimal.

    Parameters
    ----------
    gain : dict
        ``{method: metrics}`` as ``prompting_gain`` returns.

    Returns
    -------
    RichTable
        One row per method.
    """
    rows = [{"method": name, **{METRIC_TITLES[k]: 100 * m[k] for k in METRIC_KEYS}} for name, m in gain.items()]
    return RichTable(rows, ["method"] + [METRIC_TITLES[k] for k in METRIC_KEYS])
