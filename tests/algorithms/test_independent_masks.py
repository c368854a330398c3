"""Algorithm 1 ("Make Masks Independent"): the fast version against the literal oracle,
hand-computed cases, properties and input checks."""
from __future__ import annotations

import numpy as np
import pytest

from zisvfm_lite.algorithms.independent_masks import (
    UnionMaskReport,
    _atoms,
    find_union_masks,
    make_masks_independent,
    subtract_overlaps,
)
from tests.benchmarks.algorithm1 import sam_like_proposals
from tests.support.algorithm1_oracle import iou_literal, make_masks_independent_oracle

H, W = 40, 50


# --------------------------------------------------------------------------- helpers

def rect(y0, y1, x0, x1, shape=(H, W)):
    m = np.zeros(shape, dtype=bool)
    m[y0:y1, x0:x1] = True
    return m


def stack(*masks):
    return np.array(masks, dtype=bool)


def random_proposals(rng, n, shape=(H, W)):
    """Rectangles, ellipses, sparse blobs and (noisy) unions of earlier masks."""
    h, w = shape
    yy, xx = np.mgrid[:h, :w]
    masks = []
    for _ in range(n):
        kind = rng.integers(5)
        if kind == 0:
            y0, x0 = rng.integers(0, h - 2), rng.integers(0, w - 2)
            m = (yy >= y0) & (yy < y0 + rng.integers(2, h // 2)) & (xx >= x0) & (xx < x0 + rng.integers(2, w // 2))
        elif kind == 1:
            cy, cx = rng.uniform(0, h), rng.uniform(0, w)
            m = ((yy - cy) / rng.uniform(2, h / 3)) ** 2 + ((xx - cx) / rng.uniform(2, w / 3)) ** 2 <= 1
        elif kind in (2, 3) and len(masks) >= 2:
            idx = rng.choice(len(masks), size=min(len(masks), int(rng.integers(2, 4))), replace=False)
            m = np.logical_or.reduce([masks[j] for j in idx])
            if rng.random() < 0.5:
                m = m ^ (rng.random(shape) < 0.03)
        else:
            m = rng.random(shape) < rng.uniform(0, 0.05)
        masks.append(m)
    return np.array(masks, dtype=bool).reshape((n,) + tuple(shape))


def assert_matches_oracle(masks, theta=0.8, k_max=3):
    expected, kept, union, combos, n_eval = make_masks_independent_oracle(masks, theta, k_max, return_details=True)
    out, got_kept, got_union = make_masks_independent(masks, theta, k_max, return_indices=True)
    assert out.dtype == bool and out.shape == expected.shape
    np.testing.assert_array_equal(out, expected)
    assert list(got_kept) == kept
    assert got_union == union
    report = find_union_masks(masks, theta, k_max)
    assert report.union_indices == tuple(union)
    assert report.combinations == combos            # the very combination the oracle meets first
    assert report.oracle_combination_count == n_eval
    for i, combo in combos.items():
        union_mask = np.logical_or.reduce(masks[list(combo)], axis=0)
        assert report.ious[i] == iou_literal(masks[i], union_mask)
    return report


# --------------------------------------------------------------------------- oracle equality

@pytest.mark.parametrize("seed", range(6))
def test_matches_oracle_on_random_proposals(seed):
    rng = np.random.default_rng(seed)
    removed_any = 0
    for _ in range(20):
        masks = random_proposals(rng, int(rng.integers(0, 13)))
        theta = float(rng.choice([0.5, 0.7, 0.8, 0.9, 1.0]))
        k_max = int(rng.choice([1, 2, 3, 3, 4]))
        report = assert_matches_oracle(masks, theta, k_max)
        removed_any += len(report.union_indices)
    assert removed_any > 0   # the sets do exercise the removal path


@pytest.mark.parametrize("seed", range(4))
def test_matches_oracle_on_sam_like_scenes(seed):
    masks = sam_like_proposals(14, image_shape=(48, 64), seed=seed)
    assert_matches_oracle(masks, 0.8, 3)
    assert_matches_oracle(masks, 0.6, 2)


def test_matches_oracle_with_more_than_64_masks_and_odd_image_size():
    rng = np.random.default_rng(11)
    masks = random_proposals(rng, 70, shape=(9, 11))   # two key words; 99 pixels (not a multiple of 8)
    report = assert_matches_oracle(masks, 0.8, 2)
    assert len(report.union_indices) > 0


# --------------------------------------------------------------------------- constructed cases

def test_exact_union_of_two_is_removed_with_its_combination():
    a, b = rect(0, 10, 0, 10), rect(0, 10, 10, 20)
    masks = stack(a | b, a, b)
    report = assert_matches_oracle(masks)
    assert report.union_indices == (0,)
    assert report.combinations == {0: (1, 2)} and report.ious[0] == 1.0
    out, kept, union = make_masks_independent(masks, return_indices=True)
    assert list(kept) == [1, 2] and union == [0]
    np.testing.assert_array_equal(out, stack(a, b))


def test_exact_union_of_three_needs_k_max_three():
    a, b, c = rect(0, 10, 0, 10), rect(0, 10, 10, 20), rect(0, 10, 20, 30)
    masks = stack(a | b | c, a, b, c)
    assert find_union_masks(masks, 0.8, 2).union_indices == ()      # best pair: IoU 2/3
    report = assert_matches_oracle(masks, 0.8, 3)
    assert report.union_indices == (0,) and report.combinations[0] == (1, 2, 3)
    assert_matches_oracle(masks, 0.8, 2)
    assert find_union_masks(masks, 0.8, 1).union_indices == ()      # k_max = 1: no removal


def test_threshold_boundary_is_inclusive():
    big = rect(0, 10, 0, 10)                       # 100 px
    for covered, removed in ((80, True), (79, False)):
        part = np.zeros((H, W), dtype=bool)
        part.ravel()[np.flatnonzero(big.ravel())[:covered]] = True
        left, right = part.copy(), part.copy()
        left[:, 5:] = False
        right[:, :5] = False
        masks = stack(big, left, right)            # IoU(big, left ∪ right) = covered / 100
        report = assert_matches_oracle(masks, 0.8, 2)
        assert (report.union_indices == (0,)) is removed


def test_nested_masks_and_union_of_a_union():
    a, b, e = rect(0, 10, 0, 10), rect(0, 10, 10, 20), rect(10, 20, 0, 20)
    c = a | b
    d = c | e
    inner = rect(2, 4, 2, 4)
    # d first: with c available, (c, e) explains d at k = 2; then c = a + b.
    report = assert_matches_oracle(stack(d, c, a, b, e, inner))
    assert report.union_indices == (0, 1)
    assert report.combinations == {0: (1, 4), 1: (2, 3)}
    # c first: c = a + b is removed, so d needs a + b + e at k = 3.
    report = assert_matches_oracle(stack(c, d, a, b, e, inner))
    assert report.union_indices == (0, 1)
    assert report.combinations == {0: (2, 3), 1: (2, 3, 4)}


def test_removed_masks_are_not_available_later():
    # Same masks, k_max = 2: whether d is removed depends on whether c is still there.
    a, b, e = rect(0, 10, 0, 10), rect(0, 10, 10, 20), rect(10, 20, 0, 20)
    c = a | b
    d = c | e
    assert find_union_masks(stack(d, c, a, b, e), 0.8, 2).union_indices == (0, 1)
    assert find_union_masks(stack(c, d, a, b, e), 0.8, 2).union_indices == (0,)
    assert_matches_oracle(stack(c, d, a, b, e), 0.8, 2)


def test_duplicates():
    a, tiny = rect(0, 10, 0, 10), rect(30, 31, 40, 41)
    # a duplicate plus any small mask makes a pair: the first copy goes, the second stays
    report = assert_matches_oracle(stack(a, a, tiny))
    assert report.union_indices == (0,) and report.combinations[0] == (1, 2)
    # without a third mask there is no pair at all
    assert find_union_masks(stack(a, a)).union_indices == ()
    out = make_masks_independent(stack(a, a))
    np.testing.assert_array_equal(out, a[None])


def test_empty_masks_convention():
    empty = np.zeros((H, W), dtype=bool)
    a = rect(0, 10, 0, 10)
    # 0/0 IoU counts as 0: an empty mask is never a union mask, and it is dropped in Part 2.
    report = assert_matches_oracle(stack(empty, empty, empty))
    assert report.union_indices == ()
    assert make_masks_independent(stack(empty, empty, empty)).shape == (0, H, W)
    # An empty mask is a free partner: {a copy, empty} has IoU 1 with a.
    report = assert_matches_oracle(stack(a, empty, a))
    assert report.union_indices == (0,) and report.combinations[0] == (1, 2)


def test_equal_areas_keep_input_order():
    a, b, c = rect(0, 5, 0, 5), rect(0, 5, 3, 8), rect(20, 25, 20, 25)   # 25 px each, a and b overlap
    out, kept, _ = make_masks_independent(stack(b, c, a), return_indices=True)
    assert list(kept) == [0, 1, 2]
    np.testing.assert_array_equal(out[0], b)
    np.testing.assert_array_equal(out[2], a & ~b)
    assert_matches_oracle(stack(b, c, a))


def test_hand_computed_small_case():
    # 1 x 6 image. m0 = pixels 0..3 (4 px), m1 = 0..1 (2 px), m2 = 2..4 (3 px), m3 = 5 (1 px)
    masks = np.zeros((4, 1, 6), dtype=bool)
    masks[0, 0, 0:4] = True
    masks[1, 0, 0:2] = True
    masks[2, 0, 2:5] = True
    masks[3, 0, 5] = True
    # Part 1: IoU(m0, m1 ∪ m2) = 4 / 5 = 0.8 >= 0.8 -> m0 removed by (1, 2).
    # Part 2: sorted by area: m3 (1), m1 (2), m2 (3): disjoint already.
    out, kept, union = make_masks_independent(masks, return_indices=True)
    assert union == [0] and list(kept) == [3, 1, 2]
    np.testing.assert_array_equal(out, masks[[3, 1, 2]])
    # theta = 0.81 keeps m0 through Part 1, but Part 2 leaves it empty: m1 (2 px) and
    # m2 (3 px) come first and take pixels 0..4, so m0 (4 px) is dropped.
    out, kept, union = make_masks_independent(masks, iou_threshold=0.81, return_indices=True)
    assert union == [] and list(kept) == [3, 1, 2]
    assert_matches_oracle(masks, 0.81)


def test_zero_masks():
    out = make_masks_independent(np.zeros((0, 7, 9), dtype=bool))
    assert out.shape == (0, 7, 9) and out.dtype == bool
    out, kept, union = make_masks_independent(np.zeros((0, 7, 9)), return_indices=True)
    assert out.shape == (0, 7, 9) and kept.shape == (0,) and union == []
    assert find_union_masks(np.zeros((0, 7, 9))) == UnionMaskReport((), {}, {}, (), (), 0)


def test_torch_and_numeric_input_give_the_same_result():
    torch = pytest.importorskip("torch")
    masks = random_proposals(np.random.default_rng(3), 10)
    expected = make_masks_independent(masks)
    np.testing.assert_array_equal(make_masks_independent(torch.from_numpy(masks)), expected)
    np.testing.assert_array_equal(make_masks_independent(masks.astype(np.float32)), expected)


# --------------------------------------------------------------------------- properties

@pytest.mark.parametrize("seed", range(3))
def test_output_properties(seed):
    rng = np.random.default_rng(100 + seed)
    masks = random_proposals(rng, 12)
    out, kept, union = make_masks_independent(masks, return_indices=True)
    assert out.sum(axis=0).max(initial=0) <= 1                              # disjoint
    assert not (out.any(axis=0) & ~masks.any(axis=0)).any()                 # inside the inputs
    assert all(out[t].any() for t in range(len(out)))                       # non-empty
    areas = masks.sum(axis=(1, 2))
    assert np.all(np.diff(areas[kept]) >= 0)                                # ascending source area
    for t, src in enumerate(kept):
        assert not (out[t] & ~masks[src]).any()                             # part of its source
    survivors = [j for j in range(len(masks)) if j not in union]
    np.testing.assert_array_equal(out.any(axis=0), masks[survivors].any(axis=0))   # nothing lost
    assert set(kept) | set(union) <= set(range(len(masks))) and not set(kept) & set(union)
    # each reported combination is valid and made of masks available at that time
    report = find_union_masks(masks)
    for i, combo in report.combinations.items():
        assert i not in combo and 2 <= len(combo) <= 3
        earlier = set(report.union_indices[:report.union_indices.index(i)])
        assert not earlier & set(combo)
        assert iou_literal(masks[i], masks[list(combo)].any(axis=0)) >= 0.8


def test_k_max_one_is_part_two_only():
    masks = random_proposals(np.random.default_rng(7), 12)
    out, kept = subtract_overlaps(masks, return_indices=True)
    expected, expected_kept, union = make_masks_independent(masks, max_combination=1, return_indices=True)
    assert union == []
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(kept, expected_kept)
    np.testing.assert_array_equal(out, make_masks_independent_oracle(masks, 0.8, 1))
    np.testing.assert_array_equal(out.any(axis=0), masks.any(axis=0))


def test_mask_atoms_reproduce_areas_and_intersections():
    rng = np.random.default_rng(5)
    for n, shape in ((5, (13, 17)), (70, (9, 11)), (130, (6, 7))):   # 1, 2 and 3 key words
        masks = rng.random((n,) + shape) < 0.3
        atoms = _atoms(masks)
        membership, counts = atoms.membership, atoms.counts
        assert counts.sum() == shape[0] * shape[1] and (counts >= 1).all()
        assert len({row.tobytes() for row in membership}) == len(membership)          # unique patterns
        patterns = {row.tobytes() for row in masks.reshape(n, -1).T}
        assert len(patterns) == len(membership)
        weighted = membership.T * counts
        flat = masks.reshape(n, -1).astype(np.int64)
        np.testing.assert_array_equal(weighted @ membership, flat @ flat.T)             # |m_i ∩ m_j|


def test_benchmark_generator_is_seeded_and_sam_like():
    a = sam_like_proposals(20, image_shape=(60, 80), seed=3)
    b = sam_like_proposals(20, image_shape=(60, 80), seed=3)
    assert a.shape == (20, 60, 80) and a.dtype == bool
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, sam_like_proposals(20, image_shape=(60, 80), seed=4))


# --------------------------------------------------------------------------- bad input

@pytest.mark.parametrize("theta, error", [(0, ValueError), (0.0, ValueError), (-0.1, ValueError),
                                          (1.5, ValueError), (float("nan"), ValueError), ("high", TypeError),
                                          (None, TypeError), (True, TypeError)])
def test_bad_iou_threshold(theta, error):
    masks = stack(rect(0, 5, 0, 5))
    with pytest.raises(error, match="iou_threshold"):
        make_masks_independent(masks, iou_threshold=theta)
    with pytest.raises(error, match="iou_threshold"):
        find_union_masks(masks, iou_threshold=theta)


@pytest.mark.parametrize("k_max, error", [(0, ValueError), (-1, ValueError), (1.5, TypeError), (True, TypeError),
                                          ("3", TypeError), (None, TypeError)])
def test_bad_max_combination(k_max, error):
    with pytest.raises(error, match="max_combination"):
        make_masks_independent(stack(rect(0, 5, 0, 5)), max_combination=k_max)


@pytest.mark.parametrize("masks", [
    np.zeros((5, 5), dtype=bool),              # one 2-D mask
    np.zeros((2, 3, 5, 5), dtype=bool),        # 4-D
    np.full((2, 5, 5), 2),                     # not binary
    np.zeros((2, 0, 5), dtype=bool),           # empty image
    np.array([["a"]]),
    None,
])
def test_bad_masks(masks):
    with pytest.raises(ValueError, match="masks"):
        make_masks_independent(masks)


def test_oracle_combination_count_is_the_literal_count():
    # 5 masks, nothing removed: each mask tries C(4, 2) + C(4, 3) = 10 combinations.
    masks = stack(*(rect(0, 3, 4 * j, 4 * j + 3) for j in range(5)))
    report = assert_matches_oracle(masks)
    assert report.oracle_combination_count == 5 * 10
    assert report.union_indices == ()
