"""Stage 2: removal of non-object masks with a self-supervised ViT (Sec. III-D, Eq. (1)-(5))."""
from __future__ import annotations

import numpy as np

from ..validation import as_mask_stack, check_ndim, check_positive_int, check_probability, to_numpy

#: Patch-to-mask assignments offered by :func:`mask_background_scores`.
PATCH_ASSIGNMENTS = ("pixel", "majority")


def _as_attention(cls_attention, name: str = "cls_attention") -> np.ndarray:
    att = to_numpy(cls_attention, name).astype(np.float64)
    check_ndim(att, 2, name, "(N_h, N_p)")
    if att.shape[0] == 0:
        raise ValueError(f"{name}: expected at least one head, got shape {att.shape}")
    if not np.all(np.isfinite(att)) or (att < 0).any():
        raise ValueError(f"{name}: expected finite, non-negative attention values")
    return att


def attention_entropy(cls_attention) -> np.ndarray:
    """Eq. (1): entropy E(a_i) of each head's CLS-to-patch attention, in bits.

    Each row is first normalised to sum to one (the paper's P(.)); a row of zeros has
    entropy 0. Zero entries contribute 0 (the limit of p log p), so no epsilon is added
    and a one-hot row has entropy exactly 0. Returns (N_h,).
    """
    att = _as_attention(cls_attention)
    totals = att.sum(axis=1, keepdims=True)
    p = np.divide(att, totals, out=np.zeros_like(att), where=totals > 0)
    logs = np.log2(p, out=np.zeros_like(p), where=p > 0)
    return -(p * logs).sum(axis=1)


def entropy_weights(cls_attention) -> np.ndarray:
    """Eq. (1)-(2): head weights w_i = -ln(E(a_i) / sum_j E(a_j)) for attention (N_h, N_p).

    Entropies use log base 2 (Eq. (1)); Eq. (2) uses the natural log. Neither base changes
    the method: a different base multiplies every weight by one constant, which leaves the
    argmin of Eq. (3) and the cosine similarity of Eq. (5) unchanged.
    Zero attention entries count as 0 log 0 = 0 (see :func:`attention_entropy`).
    Edge cases, all documented choices: a head with zero entropy (all attention on one
    patch) would get an infinite weight; its ratio is clamped at 1e-12, giving it weight
    ~27.6, far above any other head. If every head has zero entropy the heads are equally
    focused and all get weight 1. With a single head Eq. (2) gives 0; weighting is
    meaningless there, so that head gets weight 1.
    Returns (N_h,) float64.
    """
    entropy = attention_entropy(cls_attention)
    total = entropy.sum()
    if entropy.size == 1 or total <= 0:
        return np.ones_like(entropy)
    return -np.log(np.maximum(entropy / total, 1e-12))


def _as_weights(weights, n_heads: int) -> np.ndarray:
    w = to_numpy(weights, "weights").astype(np.float64).reshape(-1)
    if w.shape != (n_heads,):
        raise ValueError(f"weights: expected shape ({n_heads},), one per head, got {w.shape}")
    if not np.all(np.isfinite(w)):
        raise ValueError("weights: expected finite head weights")
    return w


def background_patch_index(cls_attention, weights) -> int:
    """Eq. (3): the background patch l = argmin_p sum_i w_i a_pi.

    Ties go to the first patch in row-major order. Pass ``weights = np.ones(N_h)`` for the
    unweighted ablation (Table IV, "w/o").
    """
    att = _as_attention(cls_attention)
    if att.shape[1] == 0:
        raise ValueError("cls_attention: expected at least one patch, got N_p = 0")
    w = _as_weights(weights, att.shape[0])
    return int(np.argmin(w @ att))


def weighted_patch_features(keys, weights) -> np.ndarray:
    """Eq. (4)'s input: F_w = W (.) F, reshaped from (N_h, N_p, d) to (N_p, N_h * d)."""
    k = to_numpy(keys, "keys").astype(np.float64)
    check_ndim(k, 3, "keys", "(N_h, N_p, d)")
    w = _as_weights(weights, k.shape[0])
    return (k * w[:, None, None]).transpose(1, 0, 2).reshape(k.shape[1], -1)


def background_similarity(keys, weights, index: int) -> np.ndarray:
    """Eq. (4)-(5): cosine similarity of every patch's weighted key to the background patch.

    keys: (N_h, N_p, d) per-head patch keys; weights: (N_h,); index: the patch l of Eq. (3).
    Rows are L2-normalised (Eq. (4)); a patch whose weighted key is all zero has
    similarity 0 to everything. Returns (N_p,); reshape to the (h, w) grid for S_cos.
    """
    features = weighted_patch_features(keys, weights)
    n_p = features.shape[0]
    if not (0 <= int(index) < n_p):
        raise ValueError(f"index: expected a patch index in [0, {n_p}), got {index}")
    norms = np.linalg.norm(features, axis=1, keepdims=True)
    unit = np.divide(features, norms, out=np.zeros_like(features), where=norms > 0)
    return unit @ unit[int(index)]


def patch_coverage(masks, grid_shape: tuple[int, int], patch_size: int = 14) -> np.ndarray:
    """Fraction of each patch's pixels covered by each mask: (M, h, w).

    Masks are padded with zeros at the bottom and right to the (h*K, w*K) patch grid,
    the same padding the descriptor applies to the image, so patch (r, c) is exactly
    pixels [r*K:(r+1)*K, c*K:(c+1)*K].
    """
    m = as_mask_stack(masks)
    h, w = (check_positive_int(v, "grid_shape") for v in grid_shape)
    k = check_positive_int(patch_size, "patch_size")
    height, width = m.shape[1:]
    if height > h * k or width > w * k or height <= (h - 1) * k or width <= (w - 1) * k:
        raise ValueError(f"grid_shape: a {h}x{w} grid of {k}-pixel patches does not tile an image of "
                         f"{height}x{width} padded at the bottom/right")
    padded = np.zeros((m.shape[0], h * k, w * k), np.float32)
    padded[:, :height, :width] = m
    return padded.reshape(m.shape[0], h, k, w, k).mean(axis=(2, 4))


def assign_patches_to_masks(coverage: np.ndarray, coverage_threshold: float = 0.4) -> np.ndarray:
    """The released code's patch assignment: each patch goes to the mask covering most of it,
    if that coverage exceeds ``coverage_threshold``. Returns (h, w) owner index, -1 for none.
    Ties go to the lower mask index."""
    cov = np.asarray(coverage)
    if cov.shape[0] == 0:
        return np.full(cov.shape[1:], -1, np.int64)
    owner = np.argmax(cov, axis=0)
    best = np.take_along_axis(cov, owner[None], axis=0)[0]
    return np.where(best > coverage_threshold, owner, -1)


def mask_background_scores(masks, similarity, grid_shape: tuple[int, int], patch_size: int = 14,
                           assignment: str = "pixel", coverage_threshold: float = 0.4) -> np.ndarray:
    """End of Sec. III-D: a mask's score is the mean background similarity of its patches.

    similarity: (N_p,) or (h, w), the output of :func:`background_similarity`.
    assignment: how a mask's patches are chosen.
      * ``"pixel"`` (default, the paper's wording read literally): every pixel of the mask
        takes the similarity of the patch it lies in, and the score is the mean over the
        mask's pixels, i.e. patches weighted by how much of them the mask covers. Every
        non-empty mask gets a score.
      * ``"majority"`` (the released code): each patch is given to the mask covering most of
        it when that coverage exceeds ``coverage_threshold`` (0.4); the score is the plain
        mean over the mask's patches. A mask left with no patch (smaller than a patch, or
        always outvoted) has no score in that code, which then drops it as background; here
        it gets ``NaN``, and :func:`remove_background_masks` removes NaN scores, matching it.
    An empty mask gets NaN in both modes. Returns (M,) float64.
    """
    m = as_mask_stack(masks)
    h, w = grid_shape
    sim = to_numpy(similarity, "similarity").astype(np.float64).reshape(-1)
    if sim.size != h * w:
        raise ValueError(f"similarity: expected {h * w} values for a {h}x{w} patch grid, got {sim.size}")
    if assignment not in PATCH_ASSIGNMENTS:
        raise ValueError(f"assignment: expected one of {PATCH_ASSIGNMENTS}, got {assignment!r}")
    coverage = patch_coverage(m, grid_shape, patch_size).reshape(m.shape[0], h * w)
    scores = np.full(m.shape[0], np.nan)
    if assignment == "pixel":
        weight = coverage.sum(axis=1)
        np.divide(coverage @ sim, weight, out=scores, where=weight > 0)
        return scores
    check_probability(coverage_threshold, "coverage_threshold")
    owner = assign_patches_to_masks(coverage.reshape(m.shape[0], h, w), coverage_threshold).reshape(-1)
    counts = np.bincount(owner[owner >= 0], minlength=m.shape[0]).astype(np.float64)
    sums = np.bincount(owner[owner >= 0], weights=sim[owner >= 0], minlength=m.shape[0])
    np.divide(sums, counts, out=scores, where=counts > 0)
    return scores


def remove_background_masks(masks, scores, tau: float = 0.47) -> tuple[np.ndarray, np.ndarray]:
    """End of Sec. III-D: drop every mask whose background score exceeds tau (0.47 in the paper).

    A mask with a NaN score (no patch, see :func:`mask_background_scores`) is removed.
    Returns (kept masks (K, H, W) bool, keep flags (M,) bool).
    """
    m = as_mask_stack(masks)
    s = to_numpy(scores, "scores").astype(np.float64).reshape(-1)
    if s.shape[0] != m.shape[0]:
        raise ValueError(f"scores: expected one score per mask ({m.shape[0]}), got {s.shape[0]}")
    tau = float(tau)
    if not np.isfinite(tau):
        raise ValueError(f"tau: expected a finite threshold, got {tau}")
    keep = np.nan_to_num(s, nan=np.inf) <= tau
    return m[keep], keep
