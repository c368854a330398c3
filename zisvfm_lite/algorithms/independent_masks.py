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
3. **Vectorised last picks.** The last two (or three) masks of a combination are tried
   for all pairs (triples) at once with matrix products, by inclusion-exclusion over
   atoms; only combinations of more than three masks recurse in Python.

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
from ..validation import as_mask_stack, check_number, check_positive_int


def _validate(masks, iou_threshold, max_combination):
    stack = as_mask_stack(masks, "masks")
    # theta = 0 would make any mask a union of others: (0, 1], as PipelineConfig checks it.
    theta = check_number(iou_threshold, "iou_threshold", 0.0, 1.0, low_open=True, hint=" (theta of Algorithm 1)")
    return stack, theta, check_positive_int(max_combination, "max_combination")


# --------------------------------------------------------------------------- atoms

def _bytes_to_words(rows: np.ndarray) -> np.ndarray:
    """(b, r) uint8 -> (r, ceil(b / 8)) uint64: byte row t becomes byte t % 8 of word t // 8."""
    words = np.zeros((rows.shape[1], (rows.shape[0] + 7) // 8), dtype=np.uint64)
    for t in range(rows.shape[0]):
        words[:, t // 8] |= rows[t].astype(np.uint64) << np.uint64(8 * (t % 8))
    return words


def _group_equal(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Group equal rows of ``keys`` (r, words) uint64.

    Returns (representative, inverse): the index of one row per group, and the group of
    every row. Sorting uint64 words (``np.lexsort``) is much faster than
    ``np.unique(axis=0)``, which compares rows as opaque byte strings.
    """
    n = keys.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    order = np.argsort(keys[:, 0], kind="stable") if keys.shape[1] == 1 else np.lexsort(keys.T[::-1])
    ordered = keys[order]
    new = np.empty(n, dtype=bool)
    new[0] = True
    np.any(ordered[1:] != ordered[:-1], axis=1, out=new[1:])
    inverse = np.empty(n, dtype=np.int64)
    inverse[order] = np.cumsum(new) - 1
    return order[new], inverse


@dataclass
class _Atoms:
    membership: np.ndarray   # (A, M) bool: which masks contain the atom
    counts: np.ndarray       # (A,) int64: pixels of the atom (>= 1)
    run_atom: np.ndarray     # (R,) atom id of each run of equal pixels (row-major order)
    run_length: np.ndarray   # (R,) length of each run


def _atoms(masks: np.ndarray) -> _Atoms:
    m, h, w = masks.shape
    n_pix = h * w
    pad = (-n_pix) % 8
    flat = np.ascontiguousarray(masks.reshape(m, n_pix))
    if pad:
        flat = np.pad(flat, ((0, 0), (0, pad)))
    # Bit-pack the membership pattern of every pixel, 8 masks per byte: mask j sets bit
    # j % 8 of byte row j // 8. Hand-written rather than np.packbits(axis=0), which is
    # several times slower here: a bool byte is 0/1, so shifting 8 pixels at a time (one
    # uint64) by t < 8 never carries into a neighbouring pixel's byte.
    as_words = flat.view(np.uint64)                       # (m, P / 8), 8 pixels per word
    n_rows = (m + 7) // 8
    packed = np.empty((n_rows, as_words.shape[1]), dtype=np.uint64)
    shifted = np.empty(as_words.shape[1], dtype=np.uint64)
    for j in range(m):
        row, bit = divmod(j, 8)
        if bit == 0:
            packed[row] = as_words[j]
        else:
            np.left_shift(as_words[j], np.uint64(bit), out=shifted)
            np.bitwise_or(packed[row], shifted, out=packed[row])
    pattern = packed.view(np.uint8)[:, :n_pix]            # (n_rows, P): byte = 8 mask bits
    # Neighbouring pixels mostly share a pattern: find runs first, so that only the
    # runs (a few per image row and mask border) need sorting.
    change = np.empty(n_pix, dtype=bool)
    change[0] = True
    np.not_equal(pattern[0, 1:], pattern[0, :-1], out=change[1:])
    for row in range(1, n_rows):
        change[1:] |= pattern[row, 1:] != pattern[row, :-1]
    starts = np.flatnonzero(change)
    lengths = np.diff(np.append(starts, n_pix))
    run_keys = _bytes_to_words(pattern[:, starts])        # (R, words): each run's pattern
    n_words = run_keys.shape[1]
    representative, inverse = _group_equal(run_keys)
    unique = run_keys[representative]
    counts = np.bincount(inverse, weights=lengths, minlength=unique.shape[0]).astype(np.int64)
    shifts = np.arange(64, dtype=np.uint64)
    bits = [((unique[:, c:c + 1] >> shifts) & np.uint64(1)).astype(bool) for c in range(n_words)]
    membership = np.concatenate(bits, axis=1)[:, :m]
    return _Atoms(membership, counts, inverse, lengths)


def mask_atoms(masks) -> tuple[np.ndarray, np.ndarray]:
    """Group pixels by their membership pattern across ``masks``.

    Every area, intersection and union of the masks is a sum of atom counts, which is what
    makes Algorithm 1 fast here. The pattern "in no mask" is an atom too, if present.

    Parameters
    ----------
    masks : array_like of bool, shape (M, H, W)
        The masks (numpy or torch, bool or 0/1); M may be 0.

    Returns
    -------
    membership : numpy.ndarray of bool, shape (A, M)
        ``membership[a, j]`` tells whether the pixels of atom ``a`` lie in mask ``j``.
    counts : numpy.ndarray of int64, shape (A,)
        How many pixels every atom has.
    """
    stack = as_mask_stack(masks, "masks")
    if stack.shape[0] == 0:
        return np.zeros((0, 0), dtype=bool), np.zeros(0, dtype=np.int64)
    atoms = _atoms(stack)
    return atoms.membership, atoms.counts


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
    k = len(combo)
    rank, prev = 0, -1
    for t, c in enumerate(combo):
        for skipped in range(prev + 1, c):
            rank += comb(n - 1 - skipped, k - 1 - t)
        prev = c
    return rank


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
            packed = np.packbits(patterns, axis=0, bitorder="little")    # bit j of a column = row j
            representative, inverse = _group_equal(_bytes_to_words(packed))
            weights = np.bincount(inverse, weights=weights, minlength=representative.size)
            inside, sub = inside[representative], sub[:, representative]
        self.sub = sub.astype(np.float64)
        self.q_in = self.sub * (weights * inside)
        self.q_out = self.sub * (weights * ~inside)
        self.area = area
        self.theta = theta
        self.n = sub.shape[0]

    def first(self, k: int):
        not_covered = np.ones(self.sub.shape[1], dtype=np.float64)
        return self._node(not_covered, 0.0, 0.0, 0, k)

    def _node(self, not_covered, covered_in, covered_out, start, remaining):
        """First valid completion by ``remaining`` masks taken from positions >= start."""
        if self.n - start < remaining:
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
        if remaining <= 3:
            return self._last_picks(rows, not_covered, covered_in, covered_out,
                                    gain_in[keep], gain_out[keep], remaining)
        for s in rows[:keep.size - remaining + 1]:
            child = self._node(not_covered * (1.0 - self.sub[s]), covered_in + gain_in[s - start],
                               covered_out + gain_out[s - start], s + 1, remaining - 1)
            if child is not None:
                combo, iou = child
                return (int(s),) + combo, iou
        return None

    def _last_picks(self, rows, not_covered, covered_in, covered_out, g_in, g_out, remaining):
        """All pairs or triples of ``rows`` at once, by inclusion-exclusion over atoms."""
        a, theta = self.area, self.theta
        n = rows.size
        # Atoms that are uncovered and in some kept mask (the others add nothing).
        cols = np.flatnonzero((not_covered > 0) & (self.sub[rows].max(axis=0) > 0))
        member = self.sub[rows[:, None], cols]                   # (n, r) 0/1
        x_in = self.q_in[rows[:, None], cols]                    # pixel counts inside m_i
        x_out = self.q_out[rows[:, None], cols]
        pair_in = x_in @ member.T                                # |s ∩ t| inside, uncovered
        pair_out = x_out @ member.T
        if remaining == 2:
            inter = covered_in + g_in[:, None] + g_in[None, :] - pair_in
            union = a + covered_out + g_out[:, None] + g_out[None, :] - pair_out
            hit = np.flatnonzero(np.triu((inter / union) >= theta, k=1))
            if hit.size == 0:
                return None
            s, t = divmod(int(hit[0]), n)
            return (int(rows[s]), int(rows[t])), float(inter[s, t] / union[s, t])
        # Triples (s, t, v), s < t < v. First-element bound: after s, each t > s adds at
        # most g_in[t] - |s ∩ t| (inside, uncovered), so s needs its two best such gains.
        index = np.arange(n)
        later = index[None, :] > index[:, None]
        after_s = np.where(later, g_in[None, :] - pair_in, 0.0)
        top2 = np.sort(after_s, axis=1)[:, -2:].sum(axis=1)
        first_ok = np.minimum(a, covered_in + g_in + top2) / (a + covered_out + g_out) >= theta
        first_ok[n - 2:] = False
        firsts = np.flatnonzero(first_ok)
        # Chunks of first elements, ascending; C-order inside a chunk: lexicographic order.
        chunk = max(1, int(2 ** 16 // (n * max(n, cols.size))))
        for c0 in range(0, firsts.size, chunk):
            s_idx = firsts[c0:c0 + chunk]
            lo = int(s_idx[0]) + 1                               # t and v lie in lo .. n-1
            m_rest = member[lo:]
            triple_in = (x_in[s_idx, None, :] * m_rest[None, :, :]) @ m_rest.T    # (c, n', n')
            triple_out = (x_out[s_idx, None, :] * m_rest[None, :, :]) @ m_rest.T
            p_in, p_out = pair_in[lo:, lo:], pair_out[lo:, lo:]
            gi, go = g_in[lo:], g_out[lo:]
            inter = (covered_in + g_in[s_idx, None, None] + gi[None, :, None] + gi[None, None, :]
                     - pair_in[s_idx, lo:, None] - pair_in[s_idx, None, lo:] - p_in[None] + triple_in)
            union = (a + covered_out + g_out[s_idx, None, None] + go[None, :, None] + go[None, None, :]
                     - pair_out[s_idx, lo:, None] - pair_out[s_idx, None, lo:] - p_out[None] + triple_out)
            rest = index[lo:]
            order_ok = (s_idx[:, None] < rest[None, :])[:, :, None] & (rest[:, None] < rest[None, :])[None]
            hit = np.flatnonzero(order_ok & ((inter / union) >= theta))
            if hit.size:
                c, tv = divmod(int(hit[0]), rest.size * rest.size)
                t, v = divmod(tv, rest.size)
                return ((int(rows[s_idx[c]]), int(rows[lo + t]), int(rows[lo + v])),
                        float(inter[c, t, v] / union[c, t, v]))
        return None


def _find_union_masks(atoms: _Atoms, n_masks: int, theta: float, k_max: int) -> UnionMaskReport:
    member = atoms.membership                                  # (A, M)
    weights = atoms.counts.astype(np.float64)                  # exact integers
    weighted = member.T * weights                              # (M, A)
    areas = weighted.sum(axis=1)
    inter = weighted @ member.astype(np.float64)               # |m_i ∩ m_j|
    removed = np.zeros(n_masks, dtype=bool)
    order: list[int] = []
    combos: dict[int, tuple[int, ...]] = {}
    ious: dict[int, float] = {}
    oracle_count = 0
    for i in range(n_masks):
        n_available = n_masks - 1 - int(removed.sum())   # |S| (i itself is never in U here)
        sizes = range(2, min(k_max, n_available) + 1)
        a = areas[i]
        found = None
        if a > 0 and len(sizes):                         # empty m_i: IoU is 0 or 0/0 := 0
            outside = areas - inter[i]
            available = ~removed
            available[i] = False
            # Exact: IoU(m_i, ∪C) <= a / (a + |m_j \ m_i|) for every j in C.
            candidates = np.flatnonzero(available & (a / (a + outside) >= theta))
            # Exact: |m_i ∩ ∪C| <= the k_max largest |m_i ∩ m_j|, and IoU <= |m_i ∩ ∪C| / a.
            top = np.sort(inter[i, candidates])[::-1][:sizes[-1]].sum() if candidates.size else 0.0
            if candidates.size >= 2 and min(a, top) / a >= theta:
                relevant = member[:, i] | member[:, candidates].any(axis=1)
                search = _UnionSearch(member[relevant][:, candidates].T, weights[relevant],
                                      member[relevant, i], a, theta)
                for k in sizes:
                    result = search.first(k)
                    if result is not None:
                        positions, iou = result
                        found = (k, tuple(int(candidates[p]) for p in positions), iou)
                        break
        if found is None:
            oracle_count += sum(comb(n_available, k) for k in sizes)
            continue
        k, combo, iou = found
        oracle_count += sum(comb(n_available, kk) for kk in range(2, k))
        s_list = [j for j in range(n_masks) if j != i and not removed[j]]
        position = {j: p for p, j in enumerate(s_list)}
        oracle_count += _lex_rank(tuple(position[j] for j in combo), n_available) + 1
        removed[i] = True
        order.append(i)
        combos[i] = combo
        ious[i] = iou
    kept = tuple(int(j) for j in np.flatnonzero(~removed))
    return UnionMaskReport(tuple(order), combos, ious, kept,
                           tuple(int(x) for x in np.rint(areas)), oracle_count)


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
    n_masks = stack.shape[0]
    if n_masks == 0:
        return UnionMaskReport((), {}, {}, (), (), 0)
    return _find_union_masks(_atoms(stack), n_masks, theta, k_max)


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
    stack = as_mask_stack(masks, "masks")
    if stack.shape[0] == 0:
        out = np.zeros((0,) + stack.shape[1:], dtype=bool)
        return (out, np.zeros(0, dtype=np.int64)) if return_indices else out
    atoms = _atoms(stack)
    areas = atoms.counts @ atoms.membership
    order = np.argsort(areas, kind="stable")
    out, kept = _subtract_overlaps_atoms(atoms, order, stack.shape[1:])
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
    stack, theta, k_max = _validate(masks, iou_threshold, max_combination)
    n_masks = stack.shape[0]
    if n_masks == 0:
        out = np.zeros((0,) + stack.shape[1:], dtype=bool)
        return (out, np.zeros(0, dtype=np.int64), []) if return_indices else out
    atoms = _atoms(stack)
    report = _find_union_masks(atoms, n_masks, theta, k_max)
    survivors = np.asarray(report.kept_indices, dtype=np.int64)
    areas = np.asarray(report.areas, dtype=np.int64)[survivors]
    order = survivors[np.argsort(areas, kind="stable")]
    out, kept = _subtract_overlaps_atoms(atoms, order, stack.shape[1:])
    if return_indices:
        return out, kept, list(report.union_indices)
    return out
