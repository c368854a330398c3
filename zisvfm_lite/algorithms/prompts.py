"""Stage 3: point and box prompts sampled inside each object proposal (Sec. III-E, Table V)."""
from __future__ import annotations

import numpy as np
from scipy.spatial.distance import cdist

from ..constants import N_POINTS
from ..validation import check_choice, check_int, to_numpy

PROMPT_METHODS = ("kmedoids", "random")

#: Masks with more pixels are subsampled (seeded, uniformly without replacement) before
#: K-Medoids, whose distance matrix is quadratic in the number of points.
DEFAULT_MAX_POINTS = 1500


def kmedoids(points, k: int = 3, seed: int = 0, max_points: int | None = DEFAULT_MAX_POINTS,
             max_iter: int = 100) -> np.ndarray:
    """The simple and fast K-Medoids of Park & Jun (2009), the paper's reference [park2009simple].

    Hand-written because no well-kept library offers this variant (scikit-learn has no
    K-Medoids; scikit-learn-extra's uses other initialisations and is unmaintained): the
    initial medoids of :func:`_park_jun_initial_medoids`, then assign / update rounds
    (:func:`_refine_medoids`) until the medoids stop changing. The algorithm is
    deterministic; ``seed`` only drives the subsampling of more than ``max_points`` points.
    Ties resolve to the lowest index. Fewer distinct points than k give fewer medoids.

    Parameters
    ----------
    points : array_like, shape (n, D)
        The point coordinates (e.g. (x, y) pixels); n >= 1.
    k : int, default 3
        The number of medoids, >= 1.
    seed : int, default 0
        Seeds the subsampling of more than ``max_points`` points.
    max_points : int or None, default 1500
        Subsample to this many points first (:data:`DEFAULT_MAX_POINTS`); None uses all.
    max_iter : int, default 100
        The most assign/update rounds (steps 2-3).

    Returns
    -------
    numpy.ndarray of float64, shape (k', D)
        The medoid coordinates, rows taken from ``points``; k' < k only when there are
        fewer than k distinct points.

    Raises
    ------
    TypeError
        If ``k`` is not an integer.
    ValueError
        If ``points`` is not a non-empty 2-D array or ``k`` < 1.
    """
    pts = to_numpy(points, "points", 2, "(n, D)").astype(np.float64)
    if pts.shape[0] == 0:
        raise ValueError("points: expected a non-empty (n, D) array, got no point")
    k = check_int(k, "k", 1)
    if max_points is not None and pts.shape[0] > max_points:
        rng = np.random.default_rng(seed)
        pts = pts[np.sort(rng.choice(pts.shape[0], size=max_points, replace=False))]
    unique = np.unique(pts, axis=0)
    if unique.shape[0] <= k:
        return unique
    dist = cdist(pts, pts)
    return pts[_refine_medoids(dist, _park_jun_initial_medoids(dist, pts, k), max_iter)]


def _park_jun_initial_medoids(dist: np.ndarray, pts: np.ndarray, k: int) -> np.ndarray:
    """Park & Jun's step 1: the k points with the smallest v_j = sum_i d_ij / sum_l d_il.

    These are the points close to everyone relative to how far their neighbours are. Only
    pairwise distinct points are taken (duplicates would make two medoids share one cluster).
    """
    row_sums = dist.sum(axis=1, keepdims=True)
    v = (dist / np.where(row_sums > 0, row_sums, 1.0)).sum(axis=0)
    chosen: list[int] = []
    for i in np.argsort(v, kind="stable"):
        if all(np.any(pts[i] != pts[j]) for j in chosen):
            chosen.append(int(i))
            if len(chosen) == k:
                break
    return np.asarray(chosen)


def _refine_medoids(dist: np.ndarray, medoids: np.ndarray, max_iter: int) -> np.ndarray:
    """Park & Jun's steps 2-3, repeated: assign every point to its nearest medoid, then move each
    medoid to the member with the smallest total distance to its cluster, until nothing changes."""
    for _ in range(max_iter):
        labels = np.argmin(dist[:, medoids], axis=1)
        updated = medoids.copy()
        for c in range(len(medoids)):
            members = np.flatnonzero(labels == c)
            updated[c] = members[np.argmin(dist[np.ix_(members, members)].sum(axis=1))]
        if np.array_equal(updated, medoids):
            break
        medoids = updated
    return medoids


def _mask_pixels(mask) -> np.ndarray:
    ys, xs = np.nonzero(to_numpy(mask, "mask", 2, "(H, W)"))
    if ys.size == 0:
        raise ValueError("mask: expected a non-empty mask to place prompts in, got an empty one")
    return np.stack([xs, ys], axis=1)


def sample_point_prompts(mask, n: int = N_POINTS, method: str = "kmedoids", seed: int = 0,
                         max_points: int | None = DEFAULT_MAX_POINTS) -> np.ndarray:
    """Positive point prompts inside one proposal (Sec. III-E; Table V "cluster centers" / "random").

    Parameters
    ----------
    mask : array-like (H, W) bool
        The proposal.
    n : int
        The number of points (paper 3).
    method : str
        ``"kmedoids"``: the K-Medoids cluster centres of the mask's pixels (the paper);
        ``"random"``: n distinct pixels drawn uniformly (seeded).
    seed : int
        The seed.
    max_points : int or None
        K-Medoids runs on at most this many of the mask's pixels (None: all).

    Returns
    -------
    ndarray (n', 2) int64
        (x, y) pixel coordinates, every one inside the mask; n' < n only when the mask has
        fewer than n pixels.
    """
    n = check_int(n, "n", 1)
    check_choice(method, "method", PROMPT_METHODS)
    pixels = _mask_pixels(mask)
    if method == "random":
        rng = np.random.default_rng(seed)
        pick = rng.choice(pixels.shape[0], size=min(n, pixels.shape[0]), replace=False)
        return pixels[np.sort(pick)].astype(np.int64)
    return kmedoids(pixels, k=n, seed=seed, max_points=max_points).astype(np.int64)


def box_prompt(mask) -> np.ndarray:
    """The box prompt of Table V: the mask's tight box as XYXY (x0, y0, x1, y1).

    The coordinates are inclusive pixel coordinates, like SAM's ``batched_mask_to_box``.

    Parameters
    ----------
    mask : array_like of bool, shape (H, W)
        One non-empty proposal.

    Returns
    -------
    numpy.ndarray of int64, shape (4,)
        The box (x0, y0, x1, y1).

    Raises
    ------
    ValueError
        If ``mask`` is not 2-D or is empty.
    """
    pixels = _mask_pixels(mask)
    return np.array([pixels[:, 0].min(), pixels[:, 1].min(), pixels[:, 0].max(), pixels[:, 1].max()], np.int64)
