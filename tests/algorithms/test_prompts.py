import itertools

import numpy as np
import pytest
from scipy.spatial.distance import cdist

from zisvfm_lite import box_prompt, kmedoids, sample_point_prompts


def test_kmedoids_two_obvious_clusters():
    pts = np.array([[0, 0], [0, 1], [1, 0], [10, 10], [10, 11], [11, 10]], float)
    med = kmedoids(pts, k=2)
    assert sorted(map(tuple, med)) == [(0.0, 0.0), (10.0, 10.0)]


def _cost(pts, medoids):
    return cdist(pts, medoids).min(axis=1).sum()


def test_kmedoids_reaches_a_local_optimum_close_to_the_exhaustive_one():
    rng = np.random.default_rng(3)
    pts = np.concatenate([rng.normal(c, 1.0, (8, 2)) for c in ([0, 0], [8, 0], [4, 7])])
    med = kmedoids(pts, k=3)
    best = min(_cost(pts, pts[list(c)]) for c in itertools.combinations(range(len(pts)), 3))
    assert _cost(pts, med) <= best * 1.05
    # every medoid is one of the input points
    assert all(any(np.array_equal(m, p) for p in pts) for m in med)


def test_kmedoids_deterministic_and_degenerate_inputs():
    pts = np.random.default_rng(4).random((50, 2))
    np.testing.assert_array_equal(kmedoids(pts, 3, seed=1), kmedoids(pts, 3, seed=1))
    assert kmedoids(np.array([[1.0, 1.0]] * 5), k=3).shape == (1, 2)
    assert kmedoids(np.array([[0.0, 0], [0, 0], [5, 5]]), k=3).shape == (2, 2)
    two = kmedoids(np.array([[0.0, 0], [0, 0], [0, 0], [5, 5], [6, 6]]), k=2)
    assert len({tuple(p) for p in two}) == 2
    with pytest.raises(ValueError, match="points"):
        kmedoids(np.zeros((0, 2)))
    with pytest.raises(ValueError, match="k"):
        kmedoids(pts, k=0)


def test_subsampling_is_seeded():
    pts = np.random.default_rng(5).random((3000, 2)) * 100
    a, b = kmedoids(pts, 3, seed=7, max_points=200), kmedoids(pts, 3, seed=7, max_points=200)
    np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("method", ["kmedoids", "random"])
def test_point_prompts_lie_inside_mask(method):
    mask = np.zeros((60, 80), bool)
    mask[10:30, 5:25] = True
    mask[40:55, 50:75] = True  # two parts: points should cover both for kmedoids
    pts = sample_point_prompts(mask, n=3, method=method, seed=2)
    assert pts.shape == (3, 2) and pts.dtype == np.int64
    assert mask[pts[:, 1], pts[:, 0]].all()
    if method == "kmedoids":
        assert (pts[:, 1] >= 40).any() and (pts[:, 1] < 30).any()


def test_tiny_mask_and_errors():
    mask = np.zeros((5, 5), bool)
    mask[2, 3] = True
    np.testing.assert_array_equal(sample_point_prompts(mask), [[3, 2]])
    with pytest.raises(ValueError, match="mask"):
        sample_point_prompts(np.zeros((5, 5), bool))
    with pytest.raises(ValueError, match="method"):
        sample_point_prompts(mask, method="grid")
    with pytest.raises(ValueError, match="mask"):
        sample_point_prompts(np.zeros((2, 5, 5), bool))


def test_box_prompt_inclusive_xyxy():
    mask = np.zeros((10, 12), bool)
    mask[2:5, 3:9] = True
    np.testing.assert_array_equal(box_prompt(mask), [3, 2, 8, 4])
    with pytest.raises(ValueError, match="mask"):
        box_prompt(np.zeros((3, 3), bool))
