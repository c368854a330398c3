"""Reference oracle: a line-by-line transcription of Algorithm 1 ("Make Masks Independent").

This is deliberately slow and literal (full-image unions, ``itertools.combinations``)
so the fast implementation in ``zisvfm_lite.algorithms.independent_masks`` can be
checked against it. Line comments quote the pseudocode of the paper.

Convention for 0/0: when ``m_i`` and ``U_C`` are both empty the IoU is 0/0. A literal
numpy reading (``inter / union`` on integer counts) gives ``nan``, and ``nan >= theta``
is False, so such a mask is *not* removed. We write that out as ``IoU = 0`` for an empty
union. The fast implementation uses the same convention (an empty mask is never a
union mask; it is then dropped in Part 2 because it has no pixels).
"""
from __future__ import annotations

import itertools

import numpy as np


def iou_literal(mask: np.ndarray, union: np.ndarray) -> float:
    """IoU = |m_i ∩ U_C| / |m_i ∪ U_C|, with 0/0 := 0 (what nan >= theta amounts to).

    Parameters
    ----------
    mask : numpy.ndarray of bool, shape (H, W)
        m_i.
    union : numpy.ndarray of bool, shape (H, W)
        U_C.

    Returns
    -------
    float
        The IoU, in [0, 1].
    """
    inter = int(np.logical_and(mask, union).sum())
    uni = int(np.logical_or(mask, union).sum())
    if uni == 0:
        return 0.0
    return inter / uni


def make_masks_independent_oracle(masks, iou_threshold: float = 0.8, max_combination: int = 3,
                                  return_details: bool = False):
    """Algorithm 1, literally.

    Parameters
    ----------
    masks : array_like, shape (M, H, W)
        The masks (bool or 0/1).
    iou_threshold : float, default 0.8
        theta.
    max_combination : int, default 3
        k_max.
    return_details : bool, default False
        Also return the details below.

    Returns
    -------
    independent : numpy.ndarray of bool, shape (M', H, W)
        The independent masks, by ascending area of their source mask.
    kept_source_indices : list of int
        The input index of each output mask; only with ``return_details``.
    union_indices : list of int
        The masks removed as union masks, in removal order; only with ``return_details``.
    union_combinations : dict of int to tuple of int
        ``union_combinations[i]`` is the combination C that made mask i a union mask; only
        with ``return_details``.
    n_combinations_evaluated : int
        How many combinations the pseudocode evaluated; only with ``return_details``.
    """
    masks = np.asarray(masks)
    theta = float(iou_threshold)
    k_max = int(max_combination)
    # Part 1: Remove Union Masks
    masks = masks.astype(bool)                                      # "Ensure all masks are in binary format"
    n_m = masks.shape[0]
    areas = masks.sum(axis=(1, 2))                                  # "Compute area A_i of each mask"
    U: list[int] = []                                               # "Initialize empty set U"
    combos: dict[int, tuple[int, ...]] = {}
    n_evaluated = 0
    for i in range(n_m):                                            # "for i = 1 to N_m"
        if i in U:                                                  # "if i in U: continue"
            continue
        for k in range(2, k_max + 1):                               # "for k = 2 to k_max"
            S = [j for j in range(n_m) if j != i and j not in U]    # "S <- {j | j != i, j not in U}"
            if len(S) < k:                                          # "if |S| < k: break"
                break
            for C in itertools.combinations(S, k):                  # "for each combination C ⊂ S, |C| = k"
                U_C = np.logical_or.reduce(masks[list(C)], axis=0)  # "U_C = ∪_{j in C} m_j"
                iou = iou_literal(masks[i], U_C)                    # "IoU = |m_i ∩ U_C| / |m_i ∪ U_C|"
                n_evaluated += 1
                if iou >= theta:                                    # "if IoU >= theta"
                    U.append(i)                                     # "Add i to U"
                    combos[i] = tuple(C)
                    break
            if i in U:                                              # "if i in U: break"
                break
    remaining = [i for i in range(n_m) if i not in U]               # "Remove masks m_i where i in U"
    # Part 2: Process Overlapping Masks
    remaining = sorted(remaining, key=lambda i: areas[i])           # ascending area; Python's sort is stable
    combined = np.zeros(masks.shape[1:], dtype=bool)                # "C = 0_{H x W}"
    final_masks = []
    kept = []
    for i in remaining:                                             # "for each mask m_i in sorted order"
        independent = masks[i] & ~combined                          # "m'_i = m_i \ C"
        if independent.any():                                       # "if m'_i contains any pixels"
            final_masks.append(independent)
            kept.append(i)
            combined = combined | independent                       # "C = C ∪ m'_i"
    out = np.array(final_masks, dtype=bool).reshape((len(final_masks),) + masks.shape[1:])
    if return_details:
        return out, kept, U, combos, n_evaluated
    return out
