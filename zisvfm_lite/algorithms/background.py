"""Stage 2: removal of non-object masks with a self-supervised ViT (Sec. III-D, Eq. (1)-(5))."""
from __future__ import annotations

import numpy as np

from ..constants import COVERAGE_THRESHOLD, PAPER_TAU, PATCH_SIZE
from ..validation import as_mask_stack, check_choice, check_int, check_number, to_numpy

#: Patch-to-mask assignments offered by :func:`mask_background_scores`; the first is the default.
PATCH_ASSIGNMENTS = ("majority", "pixel")

#: The constant the released code adds inside Eq. (1): -sum (p + eps) log2(p + eps)
#: (Yinmlmaoliang/zisvfm ``model/descriptor_model.py``, ``compute_attention_entropy_weights``).
ENTROPY_EPSILON = 1e-10


def _as_attention(cls_attention, name: str = "cls_attention") -> np.ndarray:
    att = to_numpy(cls_attention, name, 2, "(N_h, N_p)").astype(np.float64)
    if att.shape[0] == 0 or not np.all(np.isfinite(att)) or (att < 0).any():
        raise ValueError(f"{name}: expected finite, non-negative attention values of at least one head, got shape "
                         f"{att.shape}")
    return att


def cls_softmax_attention(attention, attention_mass=None) -> np.ndarray:
    """The a_pi of Eq. (3): each head's CLS-to-patch attention as the softmax gave it.

    Parameters
    ----------
    attention : array_like
        (N_h, N_p), each head's CLS-to-patch attention renormalised over the patches (the
        descriptor's ``PatchFeatures.attention``).
    attention_mass : array_like or None
        (N_h,), the share of each head's softmax that fell on the patches (the rest went to
        the CLS and register tokens); None means 1 for every head (no such tokens).

    Returns
    -------
    numpy.ndarray
        (N_h, N_p) float64, ``attention * attention_mass[:, None]``: the raw softmax values,
        whose rows sum to each head's patch share. The paper's Eq. (3) and the released code
        sum these; with registers the share differs per head, so renormalised rows would
        weigh the heads differently and can pick another background patch.
    """
    att = _as_attention(attention, "attention")
    if attention_mass is None:
        return att
    return att * _per_head(attention_mass, att.shape[0], "attention_mass", "non-negative shares")[:, None]


def attention_entropy(cls_attention, epsilon: float = ENTROPY_EPSILON) -> np.ndarray:
    """Eq. (1): entropy E(a_i) of each head's CLS-to-patch attention, in bits.

    The distribution is the paper's P(a_i): each head's CLS-to-patch row (CLS and register
    columns left out) normalised to sum to one over the patches, so raw softmax rows and
    renormalised rows give the same entropy. As in the released code,
    E = -sum_p (P_p + epsilon) log2(P_p + epsilon) with epsilon = 1e-10, so a one-hot row
    has a tiny positive entropy (about 3.3e-9 bits per empty patch) and no log of 0 is
    taken; ``epsilon=0`` gives the textbook entropy (0 log 0 = 0). A row of zeros has
    entropy 0.

    Parameters
    ----------
    cls_attention : array_like, shape (N_h, N_p)
        Each head's CLS-to-patch attention (finite, non-negative; raw or renormalised rows).
    epsilon : float, default 1e-10
        The constant added to every probability (:data:`ENTROPY_EPSILON`); must be finite and >= 0.

    Returns
    -------
    numpy.ndarray of float64, shape (N_h,)
        The entropy of every head, in bits.

    Raises
    ------
    TypeError
        If ``epsilon`` is not a number.
    ValueError
        If ``cls_attention`` is not a non-empty (N_h, N_p) array of finite, non-negative values,
        or ``epsilon`` is negative or not finite.
    """
    att = _as_attention(cls_attention)
    eps = check_number(epsilon, "epsilon", 0.0)
    totals = att.sum(axis=1, keepdims=True)
    p = np.divide(att, totals, out=np.zeros_like(att), where=totals > 0) + eps
    logs = np.log2(p, out=np.zeros_like(p), where=p > 0)
    entropy = -(p * logs).sum(axis=1)
    return np.where(totals[:, 0] > 0, entropy, 0.0)


def entropy_weights(cls_attention) -> np.ndarray:
    """Eq. (1)-(2): head weights w_i = -ln(E(a_i) / sum_j E(a_j)) for attention (N_h, N_p).

    Entropies use log base 2 (Eq. (1), :func:`attention_entropy`, with the released code's
    epsilon); Eq. (2) uses the natural log, as the released code's
    ``log(sum_j E_j / E_i)``. Neither base changes the method: a different base multiplies
    every weight by one constant, which leaves the argmin of Eq. (3) and the cosine
    similarity of Eq. (5) unchanged.
    Edge cases, all documented choices (no DINOv2 variant reaches them): a head with zero
    entropy would get an infinite weight; its ratio is clamped at 1e-12 (weight ~27.6). If
    the entropies sum to zero or less, all heads get weight 1. With a single head Eq. (2)
    gives 0 (the released code then zeroes every weight); here that head gets weight 1.

    Parameters
    ----------
    cls_attention : array_like, shape (N_h, N_p)
        Each head's CLS-to-patch attention (finite, non-negative).

    Returns
    -------
    numpy.ndarray of float64, shape (N_h,)
        The weight w_i of every head.
    """
    entropy = attention_entropy(cls_attention)
    total = entropy.sum()
    if entropy.size == 1 or total <= 0:
        return np.ones_like(entropy)
    return -np.log(np.maximum(entropy / total, 1e-12))


def _per_head(values, n_heads: int, name: str = "weights", what: str = "head weights") -> np.ndarray:
    """``values`` as (n_heads,) float64, finite (and >= 0 unless they are weights), else ValueError."""
    v = to_numpy(values, name).astype(np.float64).reshape(-1)
    if v.shape != (n_heads,) or not np.all(np.isfinite(v)) or (name != "weights" and (v < 0).any()):
        raise ValueError(f"{name}: expected {n_heads} finite {what} (one per head), got shape {v.shape}")
    return v


def background_patch_index(cls_attention, weights) -> int:
    """Eq. (3): the background patch l = argmin_p sum_i w_i a_pi.

    Ties go to the first patch in row-major order. Pass ``weights = np.ones(N_h)`` for the
    unweighted ablation (Table IV, "w/o").

    Parameters
    ----------
    cls_attention : array_like, shape (N_h, N_p)
        The raw softmax CLS-to-patch values a_pi (see :func:`cls_softmax_attention`; the paper
        and the released code do not renormalise them); N_p must be at least 1.
    weights : array_like, shape (N_h,)
        The finite head weights w_i (:func:`entropy_weights`).

    Returns
    -------
    int
        The flat (row-major) index l of the background patch.
    """
    att = _as_attention(cls_attention)
    if att.shape[1] == 0:
        raise ValueError("cls_attention: expected at least one patch, got N_p = 0")
    return int(np.argmin(_per_head(weights, att.shape[0]) @ att))


def background_similarity(keys, weights, index: int) -> np.ndarray:
    """Eq. (4)-(5): cosine similarity of every patch's weighted key to the background patch.

    Rows are L2-normalised (Eq. (4)); a patch whose weighted key is all zero has
    similarity 0 to everything.

    Parameters
    ----------
    keys : array_like, shape (N_h, N_p, d)
        The per-head patch keys.
    weights : array_like, shape (N_h,)
        The head weights w_i.
    index : int
        The background patch l of Eq. (3), in [0, N_p).

    Returns
    -------
    numpy.ndarray of float64, shape (N_p,)
        The similarity of every patch to patch l; reshape to the (h, w) grid for S_cos.
    """
    k = to_numpy(keys, "keys", 3, "(N_h, N_p, d)").astype(np.float64)
    if not (0 <= int(index) < k.shape[1]):
        raise ValueError(f"index: expected a patch index in [0, {k.shape[1]}), got {index}")
    # Eq. (4)'s F_w = W (.) F, as (N_p, N_h * d): each head's part weighted, heads concatenated
    features = (k * _per_head(weights, k.shape[0])[:, None, None]).transpose(1, 0, 2).reshape(k.shape[1], -1)
    norms = np.linalg.norm(features, axis=1, keepdims=True)
    unit = np.divide(features, norms, out=np.zeros_like(features), where=norms > 0)
    return unit @ unit[int(index)]


def patch_coverage(masks, grid_shape: tuple[int, int], patch_size: int = PATCH_SIZE) -> np.ndarray:
    """Fraction of each patch's pixels covered by each mask.

    Masks are padded with zeros at the bottom and right to the (h*K, w*K) patch grid,
    the same padding the descriptor applies to the image, so patch (r, c) is exactly
    pixels [r*K:(r+1)*K, c*K:(c+1)*K].

    Parameters
    ----------
    masks : array-like (M, H, W) bool
        The masks.
    grid_shape : (int, int)
        The patch grid (h, w).
    patch_size : int
        K, the patch side in pixels (14 for DINOv2 ViT-B/14).

    Returns
    -------
    ndarray (M, h, w) float32
        The covered fraction of every patch, per mask.
    """
    m = as_mask_stack(masks)
    h, w = (check_int(v, "grid_shape", 1) for v in grid_shape)
    k = check_int(patch_size, "patch_size", 1)
    height, width = m.shape[1:]
    if height > h * k or width > w * k or height <= (h - 1) * k or width <= (w - 1) * k:
        raise ValueError(f"grid_shape: a {h}x{w} grid of {k}-pixel patches does not tile an image of "
                         f"{height}x{width} padded at the bottom/right")
    padded = np.zeros((m.shape[0], h * k, w * k), np.float32)
    padded[:, :height, :width] = m
    return padded.reshape(m.shape[0], h, k, w, k).mean(axis=(2, 4))


def assign_patches_to_masks(coverage: np.ndarray, coverage_threshold: float = COVERAGE_THRESHOLD) -> np.ndarray:
    """The released code's patch assignment: each patch goes to the mask covering most of it.

    Parameters
    ----------
    coverage : ndarray (M, h, w)
        As :func:`patch_coverage` returns.
    coverage_threshold : float
        A patch is assigned only when its best coverage exceeds this (0.4 in the released code).

    Returns
    -------
    ndarray (h, w) int64
        The owner mask of every patch, -1 for none; ties go to the lower mask index.
    """
    cov = np.asarray(coverage)
    if cov.shape[0] == 0:
        return np.full(cov.shape[1:], -1, np.int64)
    owner = np.argmax(cov, axis=0)
    best = np.take_along_axis(cov, owner[None], axis=0)[0]
    return np.where(best > coverage_threshold, owner, -1)


def mask_background_scores(masks, similarity, grid_shape: tuple[int, int], patch_size: int = PATCH_SIZE,
                           assignment: str = "majority", coverage_threshold: float = COVERAGE_THRESHOLD) -> np.ndarray:
    """End of Sec. III-D: a mask's score is the mean background similarity of its patches.

    The paper averages "the scores corresponding to the image patches of masks". With
    ``assignment="majority"`` (default, the released code) each patch is given to the mask
    covering most of it when that coverage exceeds ``coverage_threshold`` (0.4); the score
    is the plain mean over the mask's patches. A mask left with no patch (smaller than a
    patch, or always outvoted) has no score in that code, which then drops it as
    background; here it gets ``NaN``, and :func:`remove_background_masks` removes NaN
    scores, matching it. With ``"pixel"`` (another reading of the paper's words) every pixel
    of the mask takes the similarity of the patch it lies in, and the score is the mean over
    the mask's pixels, i.e. patches weighted by how much of them the mask covers; every
    non-empty mask gets a score. An empty mask gets NaN in both modes.

    Parameters
    ----------
    masks : array-like (M, H, W) bool
        The masks.
    similarity : array-like (N_p,) or (h, w)
        The output of :func:`background_similarity`.
    grid_shape : (int, int)
        The patch grid (h, w).
    patch_size : int
        The patch side in pixels.
    assignment : str
        "majority" or "pixel" (:data:`PATCH_ASSIGNMENTS`).
    coverage_threshold : float
        For "majority": the coverage a patch's owner must exceed.

    Returns
    -------
    ndarray (M,) float64
        The background score of every mask (NaN: no patch).
    """
    m = as_mask_stack(masks)
    h, w = grid_shape
    sim = to_numpy(similarity, "similarity").astype(np.float64).reshape(-1)
    if sim.size != h * w:
        raise ValueError(f"similarity: expected {h * w} values for a {h}x{w} patch grid, got {sim.size}")
    check_choice(assignment, "assignment", PATCH_ASSIGNMENTS)
    coverage = patch_coverage(m, grid_shape, patch_size).reshape(m.shape[0], h * w)
    scores = np.full(m.shape[0], np.nan)
    if assignment == "pixel":
        weight = coverage.sum(axis=1)
        np.divide(coverage @ sim, weight, out=scores, where=weight > 0)
        return scores
    check_number(coverage_threshold, "coverage_threshold", 0.0, 1.0)
    owner = assign_patches_to_masks(coverage.reshape(m.shape[0], h, w), coverage_threshold).reshape(-1)
    counts = np.bincount(owner[owner >= 0], minlength=m.shape[0]).astype(np.float64)
    sums = np.bincount(owner[owner >= 0], weights=sim[owner >= 0], minlength=m.shape[0])
    np.divide(sums, counts, out=scores, where=counts > 0)
    return scores


def remove_background_masks(masks, scores, tau: float = PAPER_TAU) -> tuple[np.ndarray, np.ndarray]:
    """End of Sec. III-D: drop every mask whose background score exceeds tau (0.47 in the paper).

    A mask with a NaN score (no patch, see :func:`mask_background_scores`) is removed.

    Parameters
    ----------
    masks : array-like (M, H, W) bool
        The masks.
    scores : array-like (M,)
        Their background scores.
    tau : float
        The threshold (:data:`zisvfm_lite.constants.PAPER_TAU`).

    Returns
    -------
    (ndarray, ndarray)
        The kept masks (K, H, W) bool and the keep flags (M,) bool.
    """
    m = as_mask_stack(masks)
    s = to_numpy(scores, "scores").astype(np.float64).reshape(-1)
    if s.shape[0] != m.shape[0]:
        raise ValueError(f"scores: expected one score per mask ({m.shape[0]}), got {s.shape[0]}")
    keep = np.nan_to_num(s, nan=np.inf) <= check_number(tau, "tau")
    return m[keep], keep
