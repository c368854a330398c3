"""One point cloud per segmented object, in metres in the camera frame, with its shape statistics.

The camera frame is OpenCV's (and Contact-GraspNet's): x to the right in the image, y down,
z forward along the optical axis, origin at the camera centre. Only the surface the camera
sees is in a cloud, so a centroid is the centroid of the *visible* surface.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_depth_image, as_label_map, as_rgb_image
from .camera import require_intrinsics

#: Millimetres (the kit's depth unit) per metre (the robot's unit).
MM_PER_M = 1000.0


def backproject(depth_mm, intrinsics, mask=None) -> tuple[np.ndarray, np.ndarray]:
    """Pinhole back-projection of the measured pixels: X = (u - cx) Z / fx, Y = (v - cy) Z / fy.

    Parameters
    ----------
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole (holes give no point).
    intrinsics : Intrinsics
        The camera (pixel units; u = column, v = row, pixel centres at integers).
    mask : array-like of bool, shape (H, W), optional
        Only these pixels.

    Returns
    -------
    points : ndarray, shape (N, 3), float64
        Camera-frame points in metres, in row-major pixel order.
    pixels : ndarray, shape (N, 2), int64
        The (row, column) of each point.
    """
    depth = as_depth_image(depth_mm, "depth_mm")
    keep = depth > 0
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise ValueError(f"mask: expected the depth image's shape {depth.shape}, got {mask.shape}")
        keep &= mask
    rows, cols = np.nonzero(keep)
    z = depth[rows, cols] / MM_PER_M
    x = (cols - intrinsics.cx) * z / intrinsics.fx
    y = (rows - intrinsics.cy) * z / intrinsics.fy
    return np.stack([x, y, z], axis=1), np.stack([rows, cols], axis=1).astype(np.int64)


def principal_axes(points) -> tuple[np.ndarray, np.ndarray]:
    """Principal axes of a point set (eigenvectors of its covariance), largest spread first.

    Signs are fixed so results are reproducible (:func:`orient`): the minor axis (the surface
    normal of a flat patch) points towards the camera, the major axis to +x (to +y where it is
    perpendicular to x), and the middle axis completes a right-handed frame
    (``axes[0] x axes[1] = axes[2]``).

    Parameters
    ----------
    points : array-like, shape (N, 3)
        N >= 3 points.

    Returns
    -------
    axes : ndarray, shape (3, 3)
        One unit axis per row: major, middle, minor.
    variances : ndarray, shape (3,)
        The spread (variance, m^2) along each axis, decreasing.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) < 3:
        raise ValueError(f"points: expected an (N, 3) array with N >= 3, got shape {points.shape}")
    centred = points - points.mean(axis=0)
    variances, vectors = np.linalg.eigh(centred.T @ centred / len(points))
    order = np.argsort(variances)[::-1]
    variances, vectors = variances[order], vectors[:, order].T
    major = orient(vectors[0], np.eye(3))
    # The minor axis towards the camera: against the mean viewing ray (or -z if it is edge-on).
    minor = orient(vectors[2], np.stack([-points.mean(axis=0), (0.0, 0.0, -1.0)]))
    middle = np.cross(minor, major)
    return np.stack([major, middle, minor]), np.clip(variances, 0.0, None)


def orient(vector, references, tolerance: float = 1e-9) -> np.ndarray:
    """``vector`` or ``-vector``: the one with a positive dot product with the first reference
    it is not (numerically) perpendicular to.

    An axis of an eigen-decomposition has no sign of its own; without this rule the sign could
    differ between machines.

    Parameters
    ----------
    vector : array_like, shape (3,)
        The axis to orient.
    references : array_like, shape (3,) or (R, 3)
        The reference directions, tried in order.
    tolerance : float, default 1e-9
        A normalised dot product of at most this magnitude counts as perpendicular.

    Returns
    -------
    numpy.ndarray of float64, shape (3,)
        ``vector`` or ``-vector``; ``vector`` unchanged when it is perpendicular to every reference.
    """
    vector = np.asarray(vector, dtype=np.float64)
    for reference in np.atleast_2d(references):
        d = float(vector @ reference) / max(float(np.linalg.norm(reference)), 1e-300)
        if abs(d) > tolerance:
            return vector if d > 0 else -vector
    return vector


@dataclass
class ObjectCloud:
    """The back-projected pixels of one object and their shape statistics (metres, camera frame).

    ``extent`` is the size of the box aligned with ``axes`` that holds every point (major,
    middle, minor); ``bbox_min`` / ``bbox_max`` the box aligned with the camera axes.
    Mask pixels whose depth belongs to the background behind the object (common at mask
    borders) enlarge both. Statistics are NaN for an object with fewer than 3 points.
    """

    label: int
    points: np.ndarray
    pixels: np.ndarray
    colors: np.ndarray | None
    n_pixels: int
    centroid: np.ndarray
    axes: np.ndarray
    extent: np.ndarray
    bbox_min: np.ndarray
    bbox_max: np.ndarray

    @property
    def n_points(self) -> int:
        """Pixels of the mask with measured depth."""
        return int(len(self.points))

    @property
    def valid(self) -> bool:
        """True when the statistics are defined (at least 3 points)."""
        return self.n_points >= 3


def cloud_statistics(points) -> dict:
    """Centroid, principal axes, oriented extent and axis-aligned box of an (N, 3) point set.

    Parameters
    ----------
    points : array-like, shape (N, 3)
        Metres; NaN statistics when N < 3.

    Returns
    -------
    dict
        ``centroid`` (3,), ``axes`` (3, 3), ``extent`` (3,), ``bbox_min`` (3,), ``bbox_max`` (3,).
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) < 3:
        nan = np.full(3, np.nan)
        return {"centroid": points.mean(axis=0) if len(points) else nan, "axes": np.full((3, 3), np.nan),
                "extent": nan, "bbox_min": nan, "bbox_max": nan}
    axes, _ = principal_axes(points)
    local = (points - points.mean(axis=0)) @ axes.T
    return {"centroid": points.mean(axis=0), "axes": axes, "extent": local.max(axis=0) - local.min(axis=0),
            "bbox_min": points.min(axis=0), "bbox_max": points.max(axis=0)}


def object_clouds(labels, depth_mm, intrinsics, rgb=None, allow_default_intrinsics: bool = False) -> list[ObjectCloud]:
    """One :class:`ObjectCloud` per object label of a result (label 0 = background is skipped).

    Parameters
    ----------
    labels : array-like, shape (H, W)
        Instance labels (``SegmentationResult.labels``, a stored prediction, or ground truth).
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole.
    intrinsics : Intrinsics
        The frame's camera; defaulted intrinsics are refused unless ``allow_default_intrinsics``.
    rgb : array-like, shape (H, W, 3) uint8, optional
        Colours of the points.
    allow_default_intrinsics : bool
        Accept intrinsics marked ``defaulted``.

    Returns
    -------
    list of ObjectCloud
        In increasing label order; an object whose pixels are all holes has 0 points.
    """
    depth = as_depth_image(depth_mm, "depth_mm")
    require_intrinsics(intrinsics, allow_default_intrinsics, depth.shape)
    labels = as_label_map(labels, "labels", depth.shape)
    if rgb is not None:
        rgb = as_rgb_image(rgb, "rgb")
        if rgb.shape[:2] != depth.shape:
            raise ValueError(f"rgb: expected the depth image's size {depth.shape}, got {rgb.shape[:2]}")
    clouds = []
    for label in np.unique(labels[labels > 0]):
        mask = labels == label
        points, pixels = backproject(depth, intrinsics, mask)
        colors = None if rgb is None else rgb[pixels[:, 0], pixels[:, 1]]
        clouds.append(ObjectCloud(label=int(label), points=points, pixels=pixels, colors=colors,
                                  n_pixels=int(mask.sum()), **cloud_statistics(points)))
    return clouds


def clouds_table(clouds) -> list[dict]:
    """Rows for printing: label, pixels, points, centroid and extent in centimetres (1 decimal).

    Parameters
    ----------
    clouds : list of ObjectCloud

    Returns
    -------
    list of dict
        Keys ``object``, ``pixels``, ``points``, ``centroid x/y/z cm``, ``extent cm`` (major x
        middle x minor); values rounded so the text is the same on every machine.
    """
    rows = []
    for c in clouds:
        cm = np.round(100.0 * np.asarray(c.centroid), 1) + 0.0  # + 0.0 turns -0.0 into 0.0
        ext = np.round(100.0 * np.asarray(c.extent), 1) + 0.0
        rows.append({"object": c.label, "pixels": c.n_pixels, "points": c.n_points,
                     "x cm": float(cm[0]), "y cm": float(cm[1]), "z cm": float(cm[2]),
                     "extent cm": "-" if not c.valid else " x ".join(f"{v:.1f}" for v in ext)})
    return rows
