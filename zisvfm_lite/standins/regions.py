"""Region hierarchy for the stage-1 stand-in: superpixels and mean-boundary agglomeration.

Growing a region pixel by pixel leaks through the first one-pixel gap in an edge. The
classical remedy (hierarchical segmentation, e.g. the ultrametric contour map of
Arbelaez et al., TPAMI 2011) is to grow over *regions* instead: cut the image into small
superpixels along the ridges of a boundary-strength map, then repeatedly merge the two
adjacent regions whose shared border has the lowest *mean* strength. A short gap in a
long edge barely lowers the mean, so the object does not leak. Stopping the merging at a
tolerance t gives a partition; larger t gives coarser, nested partitions.

* :func:`oversegment` - seeded watershed (``skimage.segmentation.watershed``) on the
  boundary strength, one seed every ``spacing`` pixels: superpixels whose borders lie on
  strength ridges.
* :func:`border_statistics` - for every pair of touching superpixels, the sum and count
  of the boundary strength over the pixel pairs that straddle their border, vectorised.
* :func:`agglomerate` - the merging itself, with snapshots at several tolerances.

The merging is the same algorithm as ``skimage.graph.merge_hierarchical`` with a
mean-boundary weight (the tests compare both on a small image), hand-written with a heap
because the networkx-based version takes about 2 s per image and level, this one ~50 ms.
"""
from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

#: Label of hole pixels (no depth) in the superpixel map: a neighbour that never merges.
HOLE = 0


def oversegment(strength: np.ndarray, holes: np.ndarray, spacing: int = 10) -> np.ndarray:
    """Superpixels: seeded watershed of ``strength``, one seed per ``spacing`` px cell.

    Returns (H, W) int32 labels 1..n, 0 on holes. Valid pixels the flooding cannot reach
    from any seed are labelled by their own connected components, so every valid pixel
    belongs to a superpixel.

    Parameters
    ----------
    strength : (H, W) float64
        Boundary strength (``inf`` allowed).
    holes : (H, W) bool
        Pixels without depth.
    spacing : int
        Seed spacing in pixels.

    Returns
    -------
    numpy.ndarray
        (H, W) int32 superpixel labels.
    """
    from scipy import ndimage
    from skimage.segmentation import watershed

    h, w = strength.shape
    finite = np.where(np.isfinite(strength), strength, np.nanmax(strength[np.isfinite(strength)], initial=1.0))
    # One seed per spacing x spacing cell, at the cell's weakest pixel, and only where that
    # pixel is no wall (< 1): cells lying wholly on an edge get no seed, so edges are not
    # split off as thin regions of their own but shared by the regions on either side.
    ch, cw = h // spacing, w // spacing
    cells = np.where(holes, np.inf, finite)[:ch * spacing, :cw * spacing]
    cells = cells.reshape(ch, spacing, cw, spacing).transpose(0, 2, 1, 3).reshape(ch, cw, -1)
    arg = cells.argmin(axis=-1)
    low = cells.min(axis=-1) < 1.0
    ys = (np.arange(ch)[:, None] * spacing + arg // spacing)[low]
    xs = (np.arange(cw)[None, :] * spacing + arg % spacing)[low]
    markers = np.zeros((h, w), np.int32)
    markers[ys, xs] = np.arange(1, ys.size + 1)
    labels = watershed(finite, markers, mask=~holes).astype(np.int32)
    orphans = ~holes & (labels == 0)
    extra, _ = ndimage.label(orphans)
    labels[orphans] = extra[orphans] + labels.max()
    return labels


@dataclass
class BorderStats:
    """Borders between touching superpixels (a < b; a may be HOLE = 0).

    total: sum of the capped strength over the straddling pixel pairs, count: the number
    of pairs, clear: pairs whose strength is at least ``margin`` (holes count as clear).
    """

    a: np.ndarray
    b: np.ndarray
    total: np.ndarray
    count: np.ndarray
    clear: np.ndarray


def border_statistics(labels: np.ndarray, strength: np.ndarray, cap: float = 2.0,
                      margin: float = 1.5) -> BorderStats:
    """Mean-boundary statistics of every border between touching superpixels.

    A pixel pair (p, q) of horizontal or vertical neighbours with different labels
    straddles the border; its strength is max(b(p), b(q)) capped at ``cap`` (so one very
    deep jump cannot outvote a long gap). Pairs touching a hole get strength ``cap``.

    Parameters
    ----------
    labels : (H, W) int
        Superpixels (0 = hole).
    strength : (H, W) float64
        Boundary strength.
    cap : float
        Largest strength one pixel pair contributes.
    margin : float
        A pair is clear from this strength on.

    Returns
    -------
    BorderStats
    """
    s = np.minimum(np.where(np.isfinite(strength), strength, cap), cap)
    la = np.concatenate([labels[:, :-1].ravel(), labels[:-1, :].ravel()])
    lb = np.concatenate([labels[:, 1:].ravel(), labels[1:, :].ravel()])
    sa = np.concatenate([s[:, :-1].ravel(), s[:-1, :].ravel()])
    sb = np.concatenate([s[:, 1:].ravel(), s[1:, :].ravel()])
    cross = la != lb
    la, lb, pair = la[cross], lb[cross], np.maximum(sa[cross], sb[cross])
    lo, hi = np.minimum(la, lb), np.maximum(la, lb)
    pair = np.where(lo == HOLE, cap, pair)
    n = int(labels.max()) + 1
    keys, inverse = np.unique(lo.astype(np.int64) * n + hi, return_inverse=True)
    total = np.bincount(inverse, weights=pair)
    count = np.bincount(inverse).astype(np.float64)
    clear = np.bincount(inverse, weights=((pair >= margin) | (lo == HOLE)).astype(np.float64))
    return BorderStats((keys // n).astype(np.int64), (keys % n).astype(np.int64), total, count, clear)


@dataclass
class Snapshot:
    """The partition after merging every border weaker than ``tolerance``.

    root: (n + 1,) region id of every superpixel (index 0 = holes -> 0).
    area: dict region -> pixel count; quality: dict region -> share of its outer border
    (pixel pairs, image border excluded) that is a clear wall or a hole.
    """

    tolerance: float
    root: np.ndarray
    area: dict
    quality: dict


def agglomerate(n: int, stats: BorderStats, areas: np.ndarray, tolerances) -> list[Snapshot]:
    """Merge adjacent regions, weakest mean border first, snapshotting at each tolerance.

    n: number of superpixels (labels 1..n); areas: (n + 1,) pixel counts. The mean
    strength of a merged border is recomputed from the summed statistics (mean linkage
    over boundary pixels). Merging continues until the weakest remaining border has a
    mean >= tolerance; snapshots are therefore nested. Returns one :class:`Snapshot` per
    tolerance, in increasing order of tolerance.

    Parameters
    ----------
    n : int
        Number of superpixels.
    stats : BorderStats
        Their borders (:func:`border_statistics`).
    areas : (n + 1,) array
        Pixel counts.
    tolerances : iterable of float
        Where to snapshot.

    Returns
    -------
    list of Snapshot
        One per tolerance, increasing.
    """
    adj: list[dict] = [dict() for _ in range(n + 1)]
    heap = []
    for a, b, t, c, k in zip(stats.a.tolist(), stats.b.tolist(), stats.total.tolist(),
                             stats.count.tolist(), stats.clear.tolist()):
        adj[a][b] = adj[b][a] = (t, c, k)
        if a != HOLE:
            heap.append((t / c, a, b))
    heapq.heapify(heap)
    parent = np.arange(n + 1)
    area = {i: int(areas[i]) for i in range(1, n + 1)}
    snapshots = []
    for tolerance in sorted(float(t) for t in tolerances):
        while heap and heap[0][0] < tolerance:
            mean, a, b = heapq.heappop(heap)
            if parent[a] != a or parent[b] != b or b not in adj[a]:
                continue            # stale entry: one side was merged away
            t, c, _ = adj[a][b]
            if t / c != mean:
                continue            # stale entry: the border grew since it was pushed
            keep, gone = (a, b) if len(adj[a]) >= len(adj[b]) else (b, a)
            del adj[keep][gone], adj[gone][keep]
            for nb, (t2, c2, k2) in adj[gone].items():
                del adj[nb][gone]
                t1, c1, k1 = adj[keep].get(nb, (0.0, 0.0, 0.0))     # 0.0 + x == x: exact
                merged = (t1 + t2, c1 + c2, k1 + k2)
                adj[keep][nb] = adj[nb][keep] = merged
                if nb != HOLE:
                    heapq.heappush(heap, (merged[0] / merged[1], min(keep, nb), max(keep, nb)))
            adj[gone] = {}
            parent[gone] = keep
            area[keep] += area.pop(gone)
        root = parent.copy()
        while not np.array_equal(root[root], root):     # path compression, vectorised
            root = root[root]
        quality = {}
        for r in area:
            c = sum(v[1] for v in adj[r].values())
            quality[r] = (sum(v[2] for v in adj[r].values()) / c) if c else 1.0
        snapshots.append(Snapshot(tolerance, root, dict(area), quality))
    return snapshots

