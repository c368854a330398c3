"""Figures for notebook 02, stage 2: attention heads, entropy weights, background patch,
background similarity (Eq. (1)-(5)) and the masks kept or removed at tau."""
from __future__ import annotations

import textwrap

import numpy as np
from matplotlib.colors import PowerNorm
from matplotlib.patches import Rectangle

from ..algorithms.background import cls_softmax_attention
from ..validation import as_mask_stack
from .common import RichTable, colorbar, finish, hide_axes, image_grid, overlay_masks, subplots, titled
from .style import stable_format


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
    names = features.head_names if features is not None else None
    return names[i] if names else f"head {i}"


def _mark_patch(axes, features, index: int, box: bool = False) -> None:
    """A cyan cross (and with ``box`` the outline) on patch ``index`` of every axes."""
    k = features.patch_size
    r, c = divmod(int(index), features.grid_shape[1])
    for ax in axes:
        if box:
            ax.add_patch(Rectangle((c * k - 0.5, r * k - 0.5), k, k, fill=False, ec="cyan", lw=2))
        ax.plot(c * k + k / 2, r * k + k / 2, "c+", ms=14, mew=2)


def show_attention_heads(rgb, features, entropies=None, weights=None, ncols: int = 3, source=None):
    """Every head's CLS-to-patch attention a_i on the image (the paper's Fig. 3), on one square-root
    colour scale, with its entropy E(a_i) (Eq. (1)) and weight w_i (Eq. (2)) when given.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image the attention is drawn on.
    features : PatchFeatures
        The descriptor's output for ``rgb``.
    entropies : array_like, shape (N_h,), optional
        E(a_i) per head, written in each panel's title (bits).
    weights : array_like, shape (N_h,), optional
        w_i per head, written in each panel's title after the entropy.
    ncols : int, default 3
        Panels per row.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        One panel per head (inferno over the image) and one colour bar.
    """
    rgb = np.asarray(rgb)
    attention = np.asarray(features.attention, np.float64)
    fig, axes = image_grid(len(attention), ncols, cell=3.0, title_lines=1 + (entropies is not None))
    for i, ax in enumerate(axes):
        ax.imshow(rgb)
        image = ax.imshow(patch_map_to_image(attention[i], features, rgb.shape[:2]), cmap="inferno", alpha=0.7,
                          norm=PowerNorm(0.5, 0.0, float(attention.max())))     # square root: diffuse heads show
        text = head_label(features, i)
        if entropies is not None:
            text += f"\nE = {stable_format(entropies[i], 2)} bits"
        if weights is not None:
            text += f", w = {stable_format(weights[i], 2)}"
        ax.set_title(text)
    fig.colorbar(image, ax=axes, fraction=0.03, pad=0.02, label="attention a_i (share of the patches)")
    fig.suptitle(titled(f"CLS attention of the {len(attention)} heads of the last layer", source))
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
    e, w = np.asarray(entropies, float), np.asarray(weights, float)
    order = np.arange(len(e))
    fig, axes = subplots(1, 2, figsize=(9.6, 3.9))
    axes[0].bar(order, e, color="tab:purple")
    axes[0].set(ylabel="entropy E(a_i), bits", title="Eq. (1): entropy of each head's attention")
    axes[1].bar(order, w, color="tab:green")
    axes[1].set(ylabel="weight w_i", title="Eq. (2): w_i = -ln(E_i / sum_j E_j)")
    names = [textwrap.fill(head_label(features, i), 9) for i in order] if features is not None else order
    for ax in axes:
        ax.set_xticks(order, names, fontsize="small" if len(order) > 8 else None)
        ax.set_xlabel("head" if features is None else "")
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
    fig, axes = subplots(1, 2, figsize=(8.4, 3.6))
    colorbar(axes[0], axes[0].imshow(patch_map_to_image(combined, features, rgb.shape[:2]), cmap="inferno"),
             "weighted attention")
    axes[0].set_title("weighted attention sum_i w_i a_pi")
    axes[1].imshow(rgb)
    axes[1].set_title(f"background patch l = {int(index)}\n(row {r}, col {c})")
    _mark_patch(axes, features, index, box=True)
    hide_axes(axes)
    fig.suptitle(titled("Eq. (3): the least attended patch is the background reference", source))
    return finish(fig)


def show_similarity_map(rgb, features, similarity, index: int | None = None, tau: float | None = None,
                        source=None):
    """Eq. (4)-(5): S_cos, every patch's cosine similarity to the background patch, as a heat
    map on the image, and (with ``tau``) the patches above tau.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The image.
    features : PatchFeatures
        The descriptor's output for ``rgb`` (its patch grid).
    similarity : array_like, shape (N_p,) or (h, w)
        S_cos of every patch (Eq. (5)).
    index : int, optional
        The background patch l, marked with a cross when given.
    tau : float, optional
        When given, a third panel shades the patches with S_cos > tau.
    source : object or bool, optional
        What the title's backend tag is for (:func:`~zisvfm_lite.viz.common.backend_tag`).

    Returns
    -------
    matplotlib.figure.Figure
        The image, S_cos in [-1, 1] with a colour bar, and (with ``tau``) the patches above tau.
    """
    rgb = np.asarray(rgb)
    sim = patch_map_to_image(similarity, features, rgb.shape[:2])
    fig, axes = subplots(1, 2 if tau is None else 3, figsize=(6.4 if tau is None else 9.6, 3.4))
    axes[0].imshow(rgb)
    axes[0].set_title("RGB")
    colorbar(axes[1], axes[1].imshow(sim, cmap="coolwarm", vmin=-1, vmax=1), "cosine similarity")
    axes[1].set_title("S_cos: similarity to\nthe background patch")
    if tau is not None:
        axes[2].imshow(overlay_masks(rgb, (sim > tau)[None], alpha=0.5, colors=[[0.2, 0.4, 1.0]], outline=False))
        axes[2].set_title(f"patches with\nS_cos > tau = {tau}")
    if index is not None:
        _mark_patch(axes[1:], features, index)
    hide_axes(axes)
    fig.suptitle(titled("background similarity matrix (Eq. (4)-(5))", source))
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
    fig, axes = subplots(1, 2, figsize=(8.4, 3.7))
    axes[0].imshow(overlay_masks(rgb, m[keep], alpha=0.6))
    axes[0].set_title(f"kept: {int(keep.sum())} object masks M_o")
    axes[1].imshow(overlay_masks(rgb, m[~keep], alpha=0.6, dim=0.2))
    axes[1].set_title(f"removed as background: {int((~keep).sum())}")
    hide_axes(axes)
    fig.suptitle(titled("stage 2 result", source))
    return finish(fig)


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
