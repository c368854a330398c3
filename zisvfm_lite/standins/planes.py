"""Supporting planes for the stage-1 stand-in: RANSAC on the back-projected depth.

Indoor RGB-D frames are dominated by a few large planes (a table, the floor, shelves,
cabinet sides and back, a wall). Objects *stand on* or *protrude from* them, so the edge
where a plane's pixels end is an object border even where the depth jump is only a few
millimetres (a book lying flat, a binder, a mug's foot seen from above, where relative
depth jumps are well under 1 %). This module finds those planes:

1. the depth is back-projected with the camera intrinsics
   (:func:`~zisvfm_lite.standins.geometry.back_project`) into points in millimetres;
2. :func:`fit_plane_ransac` fits one plane to a subsample of the points with RANSAC
   (``skimage.measure.ransac`` and :class:`PlaneModel`), the residual of a point being
   its distance to the plane divided by the depth-dependent sensor noise
   :func:`depth_noise_mm` (so "3 deviations" means the same at 0.6 m and at 9 m);
3. :func:`plane_membership` marks the pixels of the frame that lie on it (distance within
   the tolerance *and* normal within ``max_normal_deg`` of the plane's, so the sides of
   an object that cross the plane at its foot are not counted), cleaned of speckle;
4. :func:`find_planes` repeats 2-3 on the pixels not yet explained, largest plane first,
   and keeps the planes that are large surfaces of the scene (a share of the frame, or
   reaching the image border: a table top or a wall runs out of the frame, a box face
   does not).

Nothing is learned; the tolerances are the sensor's noise. All arithmetic is float64 and
the random samples come from a seeded generator, so the planes do not depend on the
machine.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

#: Depth noise of structured-light / ToF sensors (Khoshelham & Elberink 2012: sigma_z grows
#: with z^2, ~2.85 mm at 1 m) plus a floor for quantisation, after the geometry's smoothing.
NOISE_FLOOR_MM = 1.5
NOISE_Z2_PER_MM = 1.5e-6


def depth_noise_mm(z_mm: np.ndarray) -> np.ndarray:
    """Expected depth noise (mm) at depth ``z_mm``: 1.5 mm + 1.5e-6 z^2 (z in mm).

    Parameters
    ----------
    z_mm : array_like
        Depth in mm.

    Returns
    -------
    numpy.ndarray
        float64 noise deviation in mm, shaped like ``z_mm``.
    """
    z = np.asarray(z_mm, dtype=np.float64)
    return NOISE_FLOOR_MM + NOISE_Z2_PER_MM * z * z


class PlaneModel:
    """A plane n . X = d (unit normal n, offset d in mm) for ``skimage.measure.ransac``.

    ``data`` is an (N, 3) array of points in mm; residuals are distances in units of the
    sensor noise at each point's depth (:func:`depth_noise_mm`).
    """

    def __init__(self, normal=None, offset: float = 0.0):
        self.normal = None if normal is None else np.asarray(normal, dtype=np.float64)
        self.offset = float(offset)

    def __bool__(self) -> bool:
        return self.normal is not None

    @classmethod
    def from_estimate(cls, data: np.ndarray) -> "PlaneModel":
        """Least-squares plane through ``data`` (exact through three points); an empty
        (falsy) model when the points are (nearly) collinear.

        Parameters
        ----------
        data : (N, 3) array
            Points in mm, N >= 3.

        Returns
        -------
        PlaneModel
            The fitted plane (falsy when none could be fitted).
        """
        pts = np.asarray(data, dtype=np.float64)
        if len(pts) == 3:
            # Three points: the cross product, elementwise and exact on every machine.
            a, b = pts[1] - pts[0], pts[2] - pts[0]
            n = np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
        else:
            centred = pts - pts.mean(axis=0)
            cov = np.einsum("ni,nj->ij", centred, centred)
            n = np.linalg.eigh(cov)[1][:, 0]
        norm = float(np.sqrt(np.sum(n * n)))
        if not np.isfinite(norm) or norm < 1e-9:
            return cls()
        n = n / norm
        if n[2] > 0:             # orient towards the camera (which looks along +z)
            n = -n
        return cls(n, float(np.mean(pts @ n)))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance (mm) of points (..., 3); positive on the camera's side.

        Parameters
        ----------
        points : (..., 3) array
            Points in mm.

        Returns
        -------
        numpy.ndarray
            float64 signed distances, mm.
        """
        p = np.asarray(points, dtype=np.float64)
        return p[..., 0] * self.normal[0] + p[..., 1] * self.normal[1] + p[..., 2] * self.normal[2] - self.offset

    def residuals(self, data: np.ndarray) -> np.ndarray:
        """|distance| / sensor noise at the point's depth (dimensionless).

        Parameters
        ----------
        data : (N, 3) array
            Points in mm.

        Returns
        -------
        numpy.ndarray
            (N,) float64 residuals in noise deviations.
        """
        return np.abs(self.distance(data)) / depth_noise_mm(np.asarray(data)[:, 2])


def fit_plane_ransac(points: np.ndarray, residual_threshold: float = 3.0, max_trials: int = 200,
                     seed: int = 0) -> tuple[PlaneModel, np.ndarray] | tuple[None, None]:
    """RANSAC plane through (N, 3) points (mm), residuals in noise deviations.

    Parameters
    ----------
    points : (N, 3) float array, N >= 3.
    residual_threshold : inlier tolerance in deviations of :func:`depth_noise_mm`.
    max_trials : RANSAC iterations.
    seed : seed of the sampling (deterministic).

    Returns
    -------
    (model, inliers) : the refitted :class:`PlaneModel` and the (N,) bool inlier mask, or
        (None, None) when no plane could be fitted.
    """
    from skimage.measure import ransac

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points: expected an (N, 3) array, got shape {pts.shape}")
    if len(pts) < 3:
        return None, None
    model, inliers = ransac(pts, PlaneModel, min_samples=3, residual_threshold=residual_threshold,
                            max_trials=max_trials, rng=np.random.default_rng(seed))
    if model is None or not model or inliers is None:
        return None, None
    return model, np.asarray(inliers, bool)


@dataclass
class SupportPlanes:
    """The planes of one frame.

    labels: (H, W) int, 0 = on no plane, i = on plane i (1 = largest).
    models: the :class:`PlaneModel` of each plane (index i - 1).
    """

    labels: np.ndarray
    models: list

    @property
    def count(self) -> int:
        return len(self.models)


def plane_membership(points: np.ndarray, normals: np.ndarray, valid: np.ndarray, model: PlaneModel,
                     tolerance: float, max_normal_deg: float, min_area: int) -> np.ndarray:
    """Pixels on ``model``: distance <= ``tolerance`` noise deviations and (when ``normals``
    is given) normal within ``max_normal_deg``; speckle (components < ``min_area`` px, in
    and out) removed.

    Parameters
    ----------
    points : (H, W, 3) float64
        Back-projected points, mm.
    normals : (H, W, 3) float64 or None
        Unit normals (None: distance test only).
    valid : (H, W) bool
        Pixels that may join.
    model : PlaneModel
        The plane.
    tolerance : float
        Inlier distance in noise deviations.
    max_normal_deg : float
        Largest angle between a pixel's normal and the plane's.
    min_area : int
        Speckle size in pixels.

    Returns
    -------
    numpy.ndarray
        (H, W) bool, the pixels on the plane.
    """
    dist = np.abs(model.distance(points)) / depth_noise_mm(points[..., 2])
    on = valid & (dist <= tolerance)
    if normals is not None:
        cos = np.abs(np.einsum("hwk,k->hw", normals, model.normal))
        on &= cos >= np.cos(np.radians(max_normal_deg))
    on = ndimage.binary_opening(on, structure=np.ones((3, 3), bool))
    on = _drop_small(on, min_area)
    # Small islands *off* the plane inside it are noise, not objects: fill them.
    off_small = ~on & valid & ~_drop_small(~on & valid, max(min_area // 4, 1))
    return on | off_small


def _surface_parts(on: np.ndarray, border: np.ndarray, min_component: float, min_area: float,
                   large_area: float) -> tuple[np.ndarray, bool]:
    """The pieces of a plane's pixels that count (>= ``min_component`` px), and whether it is
    a surface of the scene: one piece reaching the image border with >= ``min_area`` px, or
    one piece of >= ``large_area`` px."""
    labels, n = ndimage.label(on)
    if n == 0:
        return on, False
    areas = np.bincount(labels.ravel(), minlength=n + 1)
    areas[0] = 0
    touches = np.zeros(n + 1, bool)
    touches[np.unique(labels[border])] = True
    touches[0] = False
    surface = bool(((areas >= min_area) & touches).any() or (areas >= large_area).any())
    return (areas >= min_component)[labels], surface


def _drop_small(mask: np.ndarray, min_area: int) -> np.ndarray:
    labels, n = ndimage.label(mask)
    if n == 0:
        return mask
    areas = np.bincount(labels.ravel(), minlength=n + 1)
    keep = areas >= min_area
    keep[0] = False
    return keep[labels]


def find_planes(points: np.ndarray, normals: np.ndarray, valid: np.ndarray, max_planes: int = 6,
                min_share: float = 0.03, large_share: float = 0.12, min_component: float = 0.01, tolerance: float = 3.0,
                max_normal_deg: float = 25.0, sample_step: int = 4, seed: int = 0) -> SupportPlanes:
    """The large planes of a frame, largest first (see the module docstring).

    Parameters
    ----------
    points : (H, W, 3) float64, back-projected points (mm).
    normals : (H, W, 3) float64 unit normals, or None (distance test only).
    valid : (H, W) bool, pixels with a depth measurement.
    max_planes : at most this many planes.
    min_share : a plane holds at least this share of the valid pixels.
    large_share : a plane that does not reach the image border must hold this share in
        one connected piece.
    min_component : connected pieces of a plane smaller than this share of the valid
        pixels are not part of it (the tops of several boxes of one height are coplanar
        but no surface of the scene).
    tolerance : inlier distance in noise deviations (:func:`depth_noise_mm`).
    max_normal_deg : a pixel's normal is within this angle of the plane's.
    sample_step : RANSAC sees every ``sample_step``-th pixel in each direction.
    seed : RANSAC seed.

    Returns
    -------
    SupportPlanes
    """
    h, w = valid.shape
    n_valid = int(valid.sum())
    labels = np.zeros((h, w), np.int32)
    models: list[PlaneModel] = []
    if n_valid < 3:
        return SupportPlanes(labels, models)
    sub = np.zeros((h, w), bool)
    sub[::sample_step, ::sample_step] = True
    min_area = max(int(0.001 * h * w), 4)
    border = np.zeros((h, w), bool)
    border[:2, :], border[-2:, :], border[:, :2], border[:, -2:] = True, True, True, True
    for attempt in range(2 * max_planes):
        if len(models) >= max_planes:
            break
        free = valid & (labels == 0)
        pick = free & sub
        if pick.sum() < max(3, min_share * n_valid / sample_step ** 2):
            break
        model, inliers = fit_plane_ransac(points[pick], tolerance, seed=seed + attempt)
        if model is None:
            break
        on = plane_membership(points, normals, free, model, tolerance, max_normal_deg, min_area)
        if on.sum() < min_share * n_valid:
            # The largest consensus set is no surface of the scene (scattered points):
            # stop; what remains are objects and small faces.
            break
        on, is_surface = _surface_parts(on, border, min_component * n_valid, min_share * n_valid,
                                        large_share * n_valid)
        if not is_surface:
            labels[on] = -1                    # box tops at one height, a box face: not a support
            continue
        models.append(model)
        labels[on] = len(models)
    labels[labels < 0] = 0
    return SupportPlanes(labels, models)
