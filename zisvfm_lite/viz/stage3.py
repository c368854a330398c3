"""Figures for notebook 03, stage 3: point prompts inside the object proposals and the masks
the prompted segmenter returns (Sec. III-E, Table V)."""
from __future__ import annotations

import numpy as np

from ..reproduce.experiments import PromptVariant, prompt_variants  # noqa: F401 - run there, drawn here
from ..validation import as_mask_stack
from .common import finish, format_table, hide_axes, instance_colors, overlay_masks, titled

PROMPT_TITLES = {"kmedoids": "K-Medoids centres (paper)", "random": "random points", "box": "boxes"}


def _draw_prompts(ax, points=None, boxes=None, colors=None):
    from matplotlib.patches import Rectangle

    if points:
        for p, color in zip(points, colors):
            p = np.asarray(p)
            ax.scatter(p[:, 0], p[:, 1], marker="*", s=70, color=color, edgecolors="k", linewidths=0.6)
    if boxes is not None:
        for (x0, y0, x1, y1), color in zip(np.asarray(boxes), colors):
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
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.
    title : str, optional
        The axes title (default: how many K-Medoids prompts in how many proposals).

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    import matplotlib.pyplot as plt

    m = as_mask_stack(proposals)
    colors = instance_colors(len(m))
    fig, ax = plt.subplots(figsize=(6, 4.6))
    ax.imshow(overlay_masks(rgb, m, alpha=0.45, colors=colors))
    _draw_prompts(ax, points=points, colors=colors)
    hide_axes(ax)
    n = len(points[0]) if points else 0
    ax.set_title(titled(title or f"{n} K-Medoids point prompts in each of {len(m)} proposals", source))
    finish(fig)
    return fig


def show_prompt_comparison(rgb, proposals, variants: dict, source=None):
    """One column per prompt type: the prompts on the proposals and the masks they gave.

    The prompts on the proposals (top) and the masks the segmenter returned for them (bottom),
    for the prompt types of Table V.

    Parameters
    ----------
    rgb : array_like of uint8, shape (H, W, 3)
        The colour image.
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    variants : dict of str to PromptVariant
        ``{prompt type: variant}`` as
        :func:`~zisvfm_lite.reproduce.experiments.prompt_variants` returns it.
    source : object or bool, optional
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (2 rows, one column per variant).
    """
    import matplotlib.pyplot as plt

    m = as_mask_stack(proposals)
    colors = instance_colors(len(m))
    fig, axes = plt.subplots(2, len(variants), figsize=(min(3.2 * len(variants), 9.6), 5.9), squeeze=False)
    for col, (kind, v) in enumerate(variants.items()):
        axes[0, col].imshow(overlay_masks(rgb, m, alpha=0.35, colors=colors))
        _draw_prompts(axes[0, col], points=v.points, boxes=v.boxes, colors=colors)
        axes[0, col].set_title(PROMPT_TITLES.get(kind, kind))
        axes[1, col].imshow(overlay_masks(rgb, v.masks, alpha=0.6, colors=colors))
        axes[1, col].set_title("prompted masks")
    hide_axes(axes)
    fig.suptitle(titled("prompt types of Table V on the same proposals", source))
    finish(fig)
    return fig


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


def edge_change_table(proposals, final) -> str:
    """:func:`edge_changes` as a text table.

    Parameters
    ----------
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    final : array_like of bool, shape (N, H, W)
        The prompted mask of each proposal, in the same order.

    Returns
    -------
    str
        The plain-text table, one row per object.
    """
    rows = edge_changes(proposals, final)
    return format_table(rows, ["proposal px", "prompted px", "added", "removed", "IoU"], index="object")


def show_edge_changes(rgb, proposals, final, source=None):
    """Where stage 3 moved the object borders.

    Proposal outlines vs prompted-mask outlines, and the pixels added (green) and removed
    (red) by prompting on RGB.

    Parameters
    ----------
    rgb : array_like of uint8, shape (H, W, 3)
        The colour image.
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    final : array_like of bool, shape (N, H, W)
        The prompted masks, same image size.
    source : object or bool, optional
        What the backend tag of the title is taken from (:func:`~zisvfm_lite.viz.common.backend_tag`);
        no tag when None.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (two panels).
    """
    import matplotlib.pyplot as plt
    from skimage.segmentation import find_boundaries

    p = as_mask_stack(proposals)
    f = as_mask_stack(final, "final", image_shape=p.shape[1:])
    rgb = np.asarray(rgb)
    fig, axes = plt.subplots(1, 2, figsize=(9.6, 4.0))
    outlines = rgb.astype(float) / 255 * 0.6
    for a in p:
        outlines[find_boundaries(a, mode="inner")] = (1.0, 1.0, 0.0)
    for b in f:
        outlines[find_boundaries(b, mode="inner")] = (0.0, 1.0, 1.0)
    axes[0].imshow(outlines)
    axes[0].set_title("outlines: proposal (yellow)\nvs prompted (cyan)")
    added = (f & ~p).any(axis=0) if len(p) else np.zeros(rgb.shape[:2], bool)
    removed = (p & ~f).any(axis=0) if len(p) else np.zeros(rgb.shape[:2], bool)
    diff = rgb.astype(float) / 255 * 0.45
    diff[added] = (0.1, 0.9, 0.1)
    diff[removed] = (0.95, 0.1, 0.1)
    axes[1].imshow(diff)
    axes[1].set_title(f"added {int(added.sum())} px (green),\nremoved {int(removed.sum())} px (red)")
    hide_axes(axes)
    fig.suptitle(titled("stage 3: what prompting on RGB changed", source))
    finish(fig)
    return fig


def prompting_gain_table(gain) -> str:
    """The scene's metrics without stage 3 and with it, in percent.

    Parameters
    ----------
    gain : dict
        ``{method: metrics}`` as :func:`~zisvfm_lite.reproduce.experiments.prompting_gain` returns.

    Returns
    -------
    str
        The plain-text table, one row per method, one decimal.
    """
    from ..evaluation.metrics import METRIC_KEYS
    from .evaluation import METRIC_TITLES

    rows = [{"method": name, **{METRIC_TITLES[k]: 100 * m[k] for k in METRIC_KEYS}} for name, m in gain.items()]
    return format_table(rows, [METRIC_TITLES[k] for k in METRIC_KEYS], index="method", digits=1)
