"""Algorithm 1 of the paper, "Make Masks Independent" (Sec. III-C-2).

SAM's automatic mode returns overlapping proposals: objects, parts of objects and
"union masks" that cover several touching objects at once. Algorithm 1 cleans them:

* Part 1 (:func:`find_union_masks`): visit the masks in their original order; mask
  ``m_i`` is a union mask when some combination ``C`` of ``k = 2 .. k_max`` other masks,
  not already found to be union masks, has ``IoU(m_i, ∪C) >= theta``. Union masks are
  collected in ``U`` and are no longer available to later masks' combinations.
* Part 2 (:func:`subtract_overlaps`): sort the survivors by area, ascending (ties keep
  the original order), and give each pixel to the first (smallest) mask that claims
  it; masks left with no pixel are dropped.

The result is *exactly* what the literal pseudocode returns (the test-suite checks it
against a line-by-line transcription, :mod:`tests.support.algorithm1_oracle`), but it is much
faster, through three exact shortcuts:

1. **Atoms.** IoUs of unions only depend on how many pixels have each membership
   pattern across the masks. Pixels are grouped into "atoms" (unique patterns, with
   their pixel counts), so a union is a few hundred weighted atoms instead of 300k
   pixels.
2. **Exact pruning.** With ``a = |m_i|`` and ``O(C) = |∪C \\ m_i|``,
   ``IoU(m_i, ∪C) <= a / (a + O(C))`` and ``O`` only grows when masks are added, so a
   mask ``j`` with ``a / (a + O({j})) < theta`` is in no valid combination. Partial
   combinations are bounded the same way (covered part of ``m_i`` plus the largest
   possible further gains, over the smallest possible union); a branch is dropped only
   when its bound is below ``theta``. Bounds are compared as correctly rounded float
   divisions, which are monotone, so no combination with a float IoU ``>= theta`` (the
   oracle's test) is ever pruned.
3. **Vectorised last pairs.** The last two masks of a combination are tried for all
   pairs at once with matrix products, by inclusion-exclusion over atoms; only the masks
   before them are picked one by one (recursively, in Python).

The search walks combinations in the oracle's order (size ``k`` ascending, then
lexicographic over ascending indices), so the combination reported for each union mask
is the very one the literal algorithm finds first.

Convention for 0/0: an empty ``m_i`` together with an empty union gives IoU = 0/0. A
literal numpy reading yields ``nan`` and ``nan >= theta`` is False, so we define it as
0: an empty mask is never a union mask (Part 2 then drops it, as it has no pixels).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from math import comb

import numpy as np

from ..constants import ALGORITHM1_K_MAX, ALGORITHM1_THETA
from ..validation import as_mask_stack, check_int, check_number


def _validate(masks, iou_threshold, max_combination):
    stack = as_mask_stack(masks, "masks")
    # theta = 0 would make any mask a union of others: (0, 1], as PipelineConfig checks it.
    theta = check_number(iou_threshold, "iou_threshold", 0.0, 1.0, low_open=True, hint=" (theta of Algorithm 1)")
    return stack, theta, check_int(max_combination, "max_combination", 1)


# --------------------------------------------------------------------------- atoms

def _group_equal(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of a 2-D uint8 array: (index of one row per group, group of every row).

    Each row is viewed as one opaque value (``np.void``), which ``np.unique`` sorts much faster
    than it compares rows with ``axis=0``.
    """
    rows = np.ascontiguousarray(rows)
    _, representative, inverse = np.unique(rows.view(np.dtype((np.void, rows.shape[1]))).reshape(-1),
                                           return_index=True, return_inverse=True)
    return representative, inverse.reshape(-1)


@dataclass
class _Atoms:
    membership: np.ndarray   # (A, M) bool: which masks contain the atom
    counts: np.ndarray       # (A,) int64: pixels of the atom (>= 1)
    run_atom: np.ndarray     # (R,) atom id of each run of equal pixels (row-major order)
    run_length: np.ndarray   # (R,) length of each run


def _atoms(masks: np.ndarray) -> _Atoms:
    """Pixels of ``masks`` (M >= 1) grouped by membership pattern; every area, intersection and union
    of the masks is a sum of atom counts. The pattern "in no mask" is an atom too, if present."""
    m, h, w = masks.shape
    n_pix = h * w
    flat = np.ascontiguousarray(masks.reshape(m, n_pix))
    if n_pix % 8:
        flat = np.pad(flat, ((0, 0), (0, -n_pix % 8)))
    # Bit-pack the membership pattern of every pixel, 8 masks per byte: mask j sets bit
    # j % 8 of byte row j // 8. Hand-written rather than np.packbits(axis=0), which is
    # many times slower here: a bool byte is 0/1, so shifting 8 pixels at a time (one
    # uint64) by t < 8 never carries into a neighbouring pixel's byte.
    as_words = flat.view(np.uint64)                       # (m, P / 8), 8 pixels per word
    packed = np.zeros(((m + 7) // 8, as_words.shape[1]), dtype=np.uint64)
    for j in range(m):
        packed[j // 8] |= as_words[j] << np.uint64(j % 8)
    pattern = packed.view(np.uint8)[:, :n_pix]            # (bytes, P): byte = 8 mask bits
    # Neighbouring pixels mostly share a pattern: find runs first, so that only the
    # runs (a few per image row and mask border) need sorting.
    change = np.empty(n_pix, dtype=bool)
    change[0] = True
    np.any(pattern[:, 1:] != pattern[:, :-1], axis=0, out=change[1:])
    starts = np.flatnonzero(change)
    lengths = np.diff(np.append(starts, n_pix))
    representative, inverse = _group_equal(pattern[:, starts].T)
    counts = np.bincount(inverse, weights=lengths).astype(np.int64)
    membership = np.unpackbits(pattern[:, starts[representative]].T, axis=1, count=m, bitorder="little")
    return _Atoms(membership.astype(bool), counts, inverse, lengths)


# --------------------------------------------------------------------------- Part 1

@dataclass(frozen=True)
class UnionMaskReport:
    """What Part 1 of Algorithm 1 found (indices refer to the input order).

    union_indices:  masks removed as union masks, in the order they were added to U.
    combinations:   for each removed mask i, the combination C (ascending indices) whose
                    union reached IoU >= theta with m_i: the first one the literal
                    algorithm meets (smallest size, then lexicographic).
    ious:           IoU(m_i, ∪C) of that combination.
    kept_indices:   masks that survive Part 1, in input order.
    areas:          pixel area of every input mask.
    oracle_combination_count: how many combinations the literal pseudocode evaluates
                    (a measure of the cost that the shortcuts avoid).
    """

    union_indices: tuple[int, ...]
    combinations: dict[int, tuple[int, ...]] = field(default_factory=dict)
    ious: dict[int, float] = field(default_factory=dict)
    kept_indices: tuple[int, ...] = ()
    areas: tuple[int, ...] = ()
    oracle_combination_count: int = 0


def _lex_rank(combo: tuple[int, ...], n: int) -> int:
    """Position of ``combo`` (ascending positions in range(n)) in itertools.combinations order."""
    return comb(n, len(combo)) - 1 - sum(comb(n - 1 - c, len(combo) - t) for t, c in enumerate(combo))


class _UnionSearch:
    """Exact search for the first combination C (oracle order) with IoU(m_i, ∪C) >= theta.

    Works on the atoms relevant to m_i. ``sub`` is (n, r): atoms of each candidate;
    ``q_in`` / ``q_out`` hold the atom pixel counts inside / outside m_i.
    """

    def __init__(self, sub: np.ndarray, weights: np.ndarray, inside: np.ndarray, area: float, theta: float):
        # Atoms that no candidate (nor m_i) tells apart are merged: fewer columns, same
        # sums. Only worth its cost when there are many atoms.
        if sub.shape[1] > 128:
            patterns = np.vstack([inside[None, :], sub])
            representative, inverse = _group_equal(np.packbits(patterns, axis=0, bitorder="little").T)
            weights = np.bincount(inverse, weights=weights, minlength=representative.size)
            inside, sub = inside[representative], sub[:, representative]
        self.sub = sub.astype(np.float64)
        self.q_in = self.sub * (weights * inside)
        self.q_out = self.sub * (weights * ~inside)
        self.area = area
        self.theta = theta

    def _node(self, not_covered, covered_in, covered_out, start, remaining):
        """First valid completion by ``remaining`` masks taken from positions >= start: (positions, IoU) or None."""
        if self.sub.shape[0] - start < remaining:
            return None
        # Gains of every later candidate given the current partial union (exact integers
        # in float64: every sum stays far below 2**53).
        gain_in = self.q_in[start:] @ not_covered
        gain_out = self.q_out[start:] @ not_covered
        a, theta = self.area, self.theta
        # Element filter: a completion containing s covers at most gain_in[s] plus the
        # (remaining - 1) largest gains (coverage gains only shrink as the union grows),
        # over a union of at least a + covered_out + gain_out[s]. Filtered masks are in no
        # valid completion, so dropping them keeps the first valid one first.
        top = np.sort(gain_in)[len(gain_in) - remaining + 1:].sum()
        best_in = np.minimum(a, covered_in + gain_in + top)
        keep = np.flatnonzero(best_in / (a + covered_out + gain_out) >= theta)
        if keep.size < remaining:
            return None
        rows = start + keep
        if remaining == 2:
            return self._last_pairs(rows, not_covered, covered_in, covered_out, gain_in[keep], gain_out[keep])
        for s in rows[:keep.size - remaining + 1]:
            child = self._node(not_covered * (1.0 - self.sub[s]), covered_in + gain_in[s - start],
                               covered_out + gain_out[s - start], s + 1, remaining - 1)
            if child is not None:
                combo, iou = child
                return (int(s),) + combo, iou
        return None

    def _last_pairs(self, rows, not_covered, covered_in, covered_out, g_in, g_out):
        """All pairs of ``rows`` at once, by inclusion-exclusion over atoms: the first valid one, or None."""
        member = self.sub[rows].T
        pair_in = (self.q_in[rows] * not_covered) @ member       # |s ∩ t| inside m_i, not yet covered
        pair_out = (self.q_out[rows] * not_covered) @ member     # ... and outside it
        inter = covered_in + g_in[:, None] + g_in[None, :] - pair_in
        union = self.area + covered_out + g_out[:, None] + g_out[None, :] - pair_out
        hit = np.flatnonzero(np.triu((inter / union) >= self.theta, k=1))
        if hit.size == 0:
            return None
        s, t = divmod(int(hit[0]), rows.size)
        return (int(rows[s]), int(rows[t])), float(inter[s, t] / union[s, t])


def _first_union(member, weights, areas, inter, available, i: int, theta: float, sizes: range):
    """The first combination (oracle order) of ``available`` masks whose union has IoU >= theta with
    non-empty m_i: ``(k, combo, IoU)``, or None."""
    a = areas[i]
    # Exact: IoU(m_i, ∪C) <= a / (a + |m_j \ m_i|) for every j in C.
    candidates = np.flatnonzero(available & (a / (a + areas - inter[i]) >= theta))
    # Exact: |m_i ∩ ∪C| <= the k_max largest |m_i ∩ m_j|, and IoU <= |m_i ∩ ∪C| / a.
    if not sizes or candidates.size < 2 or min(a, np.sort(inter[i, candidates])[::-1][:sizes[-1]].sum()) / a < theta:
        return None
    relevant = member[:, i] | member[:, candidates].any(axis=1)
    search = _UnionSearch(member[relevant][:, candidates].T, weights[relevant], member[relevant, i], a, theta)
    for k in sizes:
        result = search._node(np.ones(search.sub.shape[1]), 0.0, 0.0, 0, k)
        if result is not None:
            return k, tuple(int(candidates[p]) for p in result[0]), result[1]
    return None


def _find_union_masks(atoms: _Atoms, n_masks: int, theta: float, k_max: int) -> UnionMaskReport:
    member = atoms.membership                                  # (A, M)
    weights = atoms.counts.astype(np.float64)                  # exact integers
    weighted = member.T * weights                              # (M, A)
    areas = weighted.sum(axis=1)
    inter = weighted @ member.astype(np.float64)               # |m_i ∩ m_j|
    removed = np.zeros(n_masks, dtype=bool)
    order, combos, ious, oracle_count = [], {}, {}, 0
    for i in range(n_masks):
        available = ~removed
        available[i] = False                                   # S: i itself is never in U here
        n_available = int(available.sum())
        sizes = range(2, min(k_max, n_available) + 1)
        # An empty m_i is never a union mask: its IoU is 0 or 0/0 := 0.
        found = _first_union(member, weights, areas, inter, available, i, theta, sizes) if areas[i] > 0 else None
        if found is None:
            oracle_count += sum(comb(n_available, k) for k in sizes)
            continue
        k, combos[i], ious[i] = found
        position = np.cumsum(available) - 1                   # of every available mask in S
        oracle_count += sum(comb(n_available, kk) for kk in range(2, k)) + 1 + \
            _lex_rank(tuple(int(position[j]) for j in combos[i]), n_available)
        removed[i] = True
        order.append(i)
    kept = tuple(int(j) for j in np.flatnonzero(~removed))
    return UnionMaskReport(tuple(order), combos, ious, kept, tuple(int(x) for x in np.rint(areas)), oracle_count)


def find_union_masks(masks, iou_threshold: float = ALGORITHM1_THETA,
                     max_combination: int = ALGORITHM1_K_MAX) -> UnionMaskReport:
    """Part 1 of Algorithm 1 (Sec. III-C-2): find the union masks.

    Mask ``m_i`` (visited in input order) is a union mask when some combination ``C``
    of ``k = 2 .. max_combination`` other masks, none already a union mask, has
    ``|m_i ∩ ∪C| / |m_i ∪ ∪C| >= iou_threshold``.

    Parameters
    ----------
    masks : array-like (M, H, W) bool
        The proposals.
    iou_threshold : float
        theta in (0, 1] (paper 0.8).
    max_combination : int
        k_max (paper 3); 1 means no mask is ever a union mask.

    Returns
    -------
    UnionMaskReport
        For each union mask, the combination that the literal algorithm finds first (so a
        notebook can draw "this mask = that + that"), and the kept indices.
    """
    stack, theta, k_max = _validate(masks, iou_threshold, max_combination)
    return _find_union_masks(_atoms(stack), stack.shape[0], theta, k_max) if len(stack) else UnionMaskReport(())


# --------------------------------------------------------------------------- Part 2

def _subtract_overlaps_atoms(atoms: _Atoms, order: np.ndarray, shape: tuple[int, int]):
    owner = np.full(atoms.membership.shape[0], -1, dtype=np.int64)
    kept = []
    for src in order:
        new = atoms.membership[:, src] & (owner < 0)
        if new.any():                    # every atom has >= 1 pixel
            owner[new] = len(kept)
            kept.append(int(src))
    pixel_owner = np.repeat(owner[atoms.run_atom], atoms.run_length)
    pixels = np.flatnonzero(pixel_owner >= 0)
    out = np.zeros((len(kept), shape[0] * shape[1]), dtype=bool)
    out[pixel_owner[pixels], pixels] = True
    return out.reshape((len(kept),) + tuple(shape)), np.asarray(kept, dtype=np.int64)


def subtract_overlaps(masks, return_indices: bool = False):
    """Part 2 of Algorithm 1 (Sec. III-C-2): make the masks disjoint.

    Masks are visited by ascending area (ties: input order); each keeps the pixels no
    earlier mask has taken, and is dropped if none are left.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        The masks (numpy or torch, bool or 0/1); M may be 0.
    return_indices : bool, default False
        Also return the input index of each output mask.

    Returns
    -------
    disjoint : numpy.ndarray of bool, shape (M', H, W)
        The disjoint masks, by ascending area of their source mask.
    kept : numpy.ndarray of int64, shape (M',)
        The input index of each output mask; only with ``return_indices``.
    """
    out, kept, _ = _independent(as_mask_stack(masks, "masks"), 1.0, 1)   # k_max = 1: no union mask
    return (out, kept) if return_indices else out


# --------------------------------------------------------------------------- Algorithm 1

def make_masks_independent(masks, iou_threshold: float = ALGORITHM1_THETA, max_combination: int = ALGORITHM1_K_MAX,
                           return_indices: bool = False):
    """Algorithm 1, "Make Masks Independent" (Sec. III-C-2): remove union masks, then
    make the remaining masks disjoint.

    Empty masks are never union masks (0/0 IoU counts as 0) and never appear in the output.
    See :func:`find_union_masks` for the combination behind each removal.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        The masks, bool or 0/1 (numpy or torch); M may be 0.
    iou_threshold : float, default 0.8
        theta of Algorithm 1, in (0, 1] (:data:`zisvfm_lite.constants.ALGORITHM1_THETA`).
    max_combination : int, default 3
        k_max >= 1, the largest number of masks combined in Part 1
        (:data:`zisvfm_lite.constants.ALGORITHM1_K_MAX`; 1 disables union removal).
    return_indices : bool, default False
        Also return ``kept`` and ``union_indices``.

    Returns
    -------
    independent : numpy.ndarray of bool, shape (M', H, W)
        Exactly what the literal pseudocode returns: the masks ordered by ascending area of
        their source mask (ties: input order).
    kept : numpy.ndarray of int64, shape (M',)
        The input index of each output mask; only with ``return_indices``.
    union_indices : list of int
        The masks removed in Part 1, in removal order; only with ``return_indices``.
    """
    out, kept, report = _independent(*_validate(masks, iou_threshold, max_combination))
    return (out, kept, list(report.union_indices)) if return_indices else out


def _independent(stack: np.ndarray, theta: float, k_max: int):
    """Both parts on a checked stack: (disjoint masks, their input indices, Part 1's report)."""
    if stack.shape[0] == 0:
        return np.zeros(stack.shape, dtype=bool), np.zeros(0, dtype=np.int64), UnionMaskReport(())
    atoms = _atoms(stack)
    report = _find_union_masks(atoms, stack.shape[0], theta, k_max)
    survivors = np.asarray(report.kept_indices, dtype=np.int64)
    order = survivors[np.argsort(np.asarray(report.areas, dtype=np.int64)[survivors], kind="stable")]
    return (*_subtract_overlaps_atoms(atoms, order, stack.shape[1:]), report)
