"""Figures for notebooks 02 and 03. Stage 2: attention heads, entropy weights, background patch,
background similarity (Eq. (1)-(5)) and the masks kept or removed at tau. Stage 3: point prompts
inside the object proposals and the masks the prompted segmenter returns (Sec. III-E, Table V)."""

import textwrap

import numpy as np
from matplotlib.colors import PowerNorm
from matplotlib.patches import Rectangle

from ..algorithms.background import cls_softmax_attention
from ..evaluation import METRIC_KEYS
from ..validation import as_mask_stack
from .common import (RichTable, finish, grid_size, instance_colors, overlay_masks, panels, stable_format, subplots,
                     titled)
from .evaluation import METRIC_TITLES


def patch_map_to_image(values, features, image_shape) -> np.ndarray:
    """A per-patch map (N_p,) or (h, w) as an (H, W) image: each patch's value on its K x K
    pixels, cropped from the padded grid to the image (the descriptor pads bottom/right).

    Parameters
    ----------
    values : array_like, shape (N_p,) or (h, w)
        One value per patch, row-major on ``features.grid_shape``.
    features : PatchFeatures
        The descriptor's output (its ``grid_shape`` and ``patch_size``).
    image_shape : tuple of int
        ``(H, W)`` of the image (at most the padded size).

    Returns
    -------
    numpy.ndarray of float64, shape (H, W)
        Each pixel holds the value of the patch it lies in.
    """
    grid = np.asarray(values, dtype=np.float64).reshape(features.grid_shape)
    k = int(features.patch_size)
    return np.kron(grid, np.ones((k, k)))[:image_shape[0], :image_shape[1]]


def head_label(features, i: int) -> str:
    """The name of head ``i`` in figures and tables.

    Parameters
    ----------
    features : PatchFeatures or None
        The descriptor's output; its ``head_names`` are used when it has them.
    i : int
        The head's index.

    Returns
    -------
    str
        ``features.head_names[i]`` (the stand-in's cues), else ``"head i"``.
    """
    return features.head_names[i] if getattr(features, "head_names", None) else f"head {i}"


def _mark_patch(axes, features, index: int, box: bool = False) -> None:
    """A cyan cross (and with ``box`` the outline) on patch ``index`` of every axes."""
    k = features.patch_size
    r, c = divmod(int(index), features.grid_shape[1])
    for ax in axes:
        if box:
            ax.add_patch(Rectangle((c * k - 0.5, r * k - 0.5), k, k, fill=False, ec="cyan", lw=2))
        ax.plot(c * k + k / 2, r * k + k / 2, "c+", ms=14, mew=2)


def show_attention_heads(rgb, features, entropies, weights, source=None):
    """Every head's CLS-to-patch attention a_i on the image (the paper's Fig. 3), on one square-root
    colour scale, with its entropy E(a_i) (Eq. (1)) and weight w_i (Eq. (2)), three panels a row.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image the attention is drawn on.
    features : PatchFeatures
        The descriptor's output for ``rgb``.
    entropies : array_like, shape (N_h,)
        E(a_i) per head, written in each panel's title (bits).
    weights : array_like, shape (N_h,)
        w_i per head, written in each panel's title after the entropy.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per head (inferno over the image) and one colour bar.
    """
    rgb = np.asarray(rgb)
    attention = np.asarray(features.attention, np.float64)
    titles = [f"{head_label(features, i)}\nE = {stable_format(e, 2)} bits, w = {stable_format(v, 2)}"
              for i, (e, v) in enumerate(zip(entropies, weights))]
    fig, axes = panels([(t, rgb) for t in titles], *grid_size(len(attention), 3, 3.0, 2),
                       title=titled(f"CLS attention of the {len(attention)} heads of the last layer", source))
    norm = PowerNorm(0.5, 0.0, float(attention.max()))      # square root: diffuse heads show
    for ax, head in zip(axes, attention):
        image = ax.imshow(patch_map_to_image(head, features, rgb.shape[:2]), cmap="inferno", alpha=0.7, norm=norm)
    fig.colorbar(image, ax=axes, fraction=0.03, pad=0.02, label="attention a_i (share of the patches)")
    return finish(fig)


def show_entropy_weights(entropies, weights, features=None, source=None):
    """Eq. (1) and Eq. (2) as bar charts: focused heads (low entropy) get high weights.

    Parameters
    ----------
    entropies : array_like, shape (N_h,)
        E(a_i) per head, in bits (Eq. (1)).
    weights : array_like, shape (N_h,)
        w_i per head (Eq. (2)).
    features : PatchFeatures, optional
        Names the heads on the x axis (:func:`head_label`).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        Two bar charts side by side: the entropy and the weight of each head.
    """
    order = np.arange(len(entropies))
    names = [textwrap.fill(head_label(features, i), 9) for i in order] if features is not None else order
    fig, axes = subplots(1, 2, figsize=(9.6, 3.9))
    for ax, values, colour, ylabel, title in (
            (axes[0], entropies, "tab:purple", "entropy E(a_i), bits", "Eq. (1): entropy of each head's attention"),
            (axes[1], weights, "tab:green", "weight w_i", "Eq. (2): w_i = -ln(E_i / sum_j E_j)")):
        ax.bar(order, np.asarray(values, float), color=colour)
        ax.set(ylabel=ylabel, title=title, xlabel="head" if features is None else "")
        ax.set_xticks(order, names, fontsize="small" if len(order) > 8 else None)
    fig.suptitle(titled("head weights from attention entropy", source))
    return finish(fig)


def weights_table(entropies, weights, features=None) -> RichTable:
    """Entropy and weight per head, to two decimals (the numbers behind :func:`show_entropy_weights`).

    Both come from float32 model outputs and move in the third decimal with the CPU's SIMD
    kernels, so the lesson prints two; ``tests/viz/test_viz.py`` checks them with a tolerance.

    Parameters
    ----------
    entropies : array_like, shape (N_h,)
        E(a_i) per head, in bits (Eq. (1)).
    weights : array_like, shape (N_h,)
        w_i per head (Eq. (2)).
    features : PatchFeatures, optional
        Names the rows (:func:`head_label`).

    Returns
    -------
    RichTable
        One row per head.
    """
    rows = [{"head": head_label(features, i), "entropy (bits)": float(e), "weight": float(w)}
            for i, (e, w) in enumerate(zip(entropies, weights))]
    return RichTable(rows, ["head", "entropy (bits)", "weight"], digits=2)


def show_background_patch(rgb, features, weights, index: int, source=None):
    """Eq. (3): the weighted attention sum_i w_i a_pi per patch and its argmin, the background
    patch l, marked on the image.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image.
    features : PatchFeatures
        The descriptor's output for ``rgb`` (the raw softmax attention is rebuilt from
        ``attention`` and ``attention_mass``, as Eq. (3) sums it).
    weights : array_like, shape (N_h,)
        The head weights Eq. (3) used (ones without entropy weighting).
    index : int
        The background patch l (row-major on ``features.grid_shape``).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: the weighted attention with a colour bar, and the image; patch l is
        outlined and marked on both.
    """
    rgb = np.asarray(rgb)
    combined = np.asarray(weights, float) @ cls_softmax_attention(features.attention, features.attention_mass)
    r, c = divmod(int(index), features.grid_shape[1])
    fig, axes = panels([("weighted attention sum_i w_i a_pi", patch_map_to_image(combined, features, rgb.shape[:2]),
                         {"cmap": "inferno", "label": "weighted attention"}),
                        (f"background patch l = {int(index)}\n(row {r}, col {c})", rgb)], figsize=(8.4, 3.6),
                       title=titled("Eq. (3): the least attended patch is the background reference", source))
    _mark_patch(axes, features, index, box=True)
    return finish(fig)


def show_similarity_map(rgb, features, similarity, index: int, tau: float, source=None):
    """Eq. (4)-(5): S_cos, every patch's cosine similarity to the background patch, as a heat
    map on the image, and the patches above tau.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image.
    features : PatchFeatures
        The descriptor's output for ``rgb`` (its patch grid).
    similarity : array_like, shape (N_p,) or (h, w)
        S_cos of every patch (Eq. (5)).
    index : int
        The background patch l, marked with a cross.
    tau : float
        The third panel shades the patches with S_cos > tau.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The image, S_cos in [-1, 1] with a colour bar, and the patches above tau.
    """
    rgb = np.asarray(rgb)
    sim = patch_map_to_image(similarity, features, rgb.shape[:2])
    fig, axes = panels([("RGB", rgb), ("S_cos: similarity to\nthe background patch", sim,
                                       {"cmap": "coolwarm", "vmin": -1, "vmax": 1, "label": "cosine similarity"}),
                        (f"patches with\nS_cos > tau = {tau}",
                         overlay_masks(rgb, (sim > tau)[None], alpha=0.5, colors=[[0.2, 0.4, 1.0]], outline=False))],
                       title=titled("background similarity matrix (Eq. (4)-(5))", source))
    _mark_patch(axes[1:], features, index)
    return finish(fig)


def show_scores_vs_tau(scores, tau: float, keep=None, source=None):
    """Each proposal's background score (mean S_cos over its patches) against tau: bars above
    the line are removed as background.

    Parameters
    ----------
    scores : array_like, shape (M,)
        One background score per proposal (NaN: no patch, drawn as 0 and removed).
    tau : float
        The threshold, drawn as a dashed line.
    keep : array_like of bool, shape (M,), optional
        Which proposals were kept; default ``scores <= tau`` (NaN removed).
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        A bar chart, kept proposals green and removed ones grey, with the counts in the title.
    """
    s = np.asarray(scores, float)
    keep = (np.nan_to_num(s, nan=np.inf) <= tau) if keep is None else np.asarray(keep, bool)
    x = np.arange(len(s))
    fig, ax = subplots(figsize=(min(max(5.0, 0.32 * len(s) + 2), 9.6), 3.5))
    ax.bar(x, np.nan_to_num(s, nan=0.0), color=np.where(keep, "tab:green", "tab:gray"))
    ax.axhline(tau, color="tab:red", ls="--", label=f"tau = {tau}")
    ax.set(xlabel="proposal (independent mask) index", ylabel="background score", xticks=x[::5 if len(s) > 24 else 1])
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(titled(f"kept (green) {int(keep.sum())} / removed (grey) {int((~keep).sum())}", source))
    return finish(fig)


def score_table(scores, keep, masks) -> RichTable:
    """One row per proposal: area, background score (two decimals: a float32 mean that moves in
    the third decimal with the CPU's SIMD kernels) and kept/removed.

    Parameters
    ----------
    scores : array_like, shape (M,)
        One background score per proposal.
    keep : array_like of bool, shape (M,)
        Which proposals stage 2 kept.
    masks : array_like of bool, shape (M, H, W)
        The proposals (for their areas in pixels).

    Returns
    -------
    RichTable
        One row per proposal.
    """
    m = as_mask_stack(masks)
    rows = [{"mask": i, "area": int(m[i].sum()), "score": float(s), "kept": bool(k)}
            for i, (s, k) in enumerate(zip(scores, keep))]
    return RichTable(rows, ["mask", "area", "score", "kept"], digits=2)


def show_kept_removed(rgb, masks, keep, source=None):
    """The independent masks split into the kept objects (M_o) and the removed non-objects.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image.
    masks : array_like of bool, shape (M, H, W)
        The independent masks (stage 2's input).
    keep : array_like of bool, shape (M,)
        Which masks stage 2 kept.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        Two panels: the kept masks over the image, and the removed ones over the dimmed image.
    """
    m, keep = as_mask_stack(masks), np.asarray(keep, bool)
    return finish(panels([(f"kept: {int(keep.sum())} object masks M_o", overlay_masks(rgb, m[keep], alpha=0.6)),
                          (f"removed as background: {int((~keep).sum())}",
                           overlay_masks(rgb, m[~keep], alpha=0.6, dim=0.2))],
                         figsize=(8.4, 3.7), title=titled("stage 2 result", source))[0])


def head_weights_table(heads):
    """:func:`weights_table` of the real model's heads, or why the real models were not run.

    Parameters
    ----------
    heads : HeadWeights
        What ``foundation_head_weights`` returned (``entropies``, ``weights``, ``features``, ``skipped``).

    Returns
    -------
    RichTable
        The table, or no row and the reason as its note.
    """
    if heads.skipped:
        return RichTable([], ["head", "entropy (bits)", "weight"], notes=[heads.skipped])
    return weights_table(heads.entropies, heads.weights, heads.features)


# ----------------------------------------------------------------------------- stage 3

PROMPT_TITLES = {"kmedoids": "K-Medoids centres (paper)", "random": "random points", "box": "boxes"}


def _draw_prompts(ax, points=None, boxes=None, colors=None):
    for p, color in zip(points or [], colors):
        ax.scatter(*np.asarray(p).T, marker="*", s=70, color=color, edgecolors="k", linewidths=0.6)
    for (x0, y0, x1, y1), color in zip(np.asarray(boxes if boxes is not None else []), colors):
        ax.add_patch(Rectangle((x0 - 0.5, y0 - 0.5), x1 - x0 + 1, y1 - y0 + 1, fill=False, ec=color, lw=1.5))


def show_point_prompts(rgb, proposals, points, source=None):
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

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    m = as_mask_stack(proposals)
    colors = instance_colors(len(m))
    title = f"{len(points[0]) if points else 0} K-Medoids point prompts in each of {len(m)} proposals"
    fig, axes = panels([(titled(title, source), overlay_masks(rgb, m, alpha=0.45, colors=colors))], figsize=(6, 4.8))
    _draw_prompts(axes[0], points=points, colors=colors)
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
    prompts = [(PROMPT_TITLES.get(kind, kind), overlay_masks(rgb, m, alpha=0.35, colors=colors)) for kind in variants]
    fig, axes = panels(prompts + [("prompted masks", overlay_masks(rgb, v.masks, alpha=0.6, colors=colors))
                                  for v in variants.values()],
                       (2, len(variants)), (min(3.2 * len(variants), 9.6), 6.0),
                       titled("prompt types of Table V on the same proposals", source))
    for ax, v in zip(axes, variants.values()):
        _draw_prompts(ax, points=v.points, boxes=v.boxes, colors=colors)
    return finish(fig)


def edge_change_table(proposals, final) -> RichTable:
    """Per object: proposal area, prompted-mask area, pixels added and removed, and their IoU.

    Parameters
    ----------
    proposals : array_like of bool, shape (N, H, W)
        The object proposals M_o.
    final : array_like of bool, shape (N, H, W)
        The prompted mask of each proposal, in the same order.

    Returns
    -------
    RichTable
        One row per object: ``object``, ``proposal px``, ``prompted px``, ``added``, ``removed``,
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
    counts = zip(p.sum(axis=(1, 2)), f.sum(axis=(1, 2)), (p & f).sum(axis=(1, 2)), (p | f).sum(axis=(1, 2)))
    rows = [{"object": i, "proposal px": int(a), "prompted px": int(b), "added": int(b - both),
             "removed": int(a - both), "IoU": float(both / union) if union else 1.0}
            for i, (a, b, both, union) in enumerate(counts)]
    return RichTable(rows, ["object", "proposal px", "prompted px", "added", "removed", "IoU"], digits=3)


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
    # alpha 0: the outlines only, those of the prompted masks drawn over those of the proposals
    outlines = overlay_masks(overlay_masks(rgb, p, 0.0, [(1, 1, 0)] * len(p), dim=0.4), f, 0.0, [(0, 1, 1)] * len(f))
    added, removed = (f & ~p).any(axis=0), (p & ~f).any(axis=0)
    diff = np.asarray(rgb, float) / 255 * 0.45
    diff[added], diff[removed] = (0.1, 0.9, 0.1), (0.95, 0.1, 0.1)
    return finish(panels([("outlines: proposal (yellow)\nvs prompted (cyan)", outlines),
                          (f"added {int(added.sum())} px (green),\nremoved {int(removed.sum())} px (red)", diff)],
                         figsize=(9.6, 4.2), title=titled("stage 3: what prompting on RGB changed", source))[0])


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
