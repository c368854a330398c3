"""Point clouds: one per segmented object (metres, camera frame), as PLY files, and the support plane.

The camera frame is :mod:`zisvfm_lite.camera`'s. Only the surface the camera sees is in a
cloud, so a centroid is the centroid of the *visible* surface.

PLY files (MeshLab, CloudCompare, Open3D, PCL read them) are written by hand: a short text
header plus a table of vertices; none of the kit's dependencies writes PLY.

The support plane (table, shelf, floor) says which way is up in the camera frame: a grasp
"from above" needs it, and the camera is usually tilted. The background pixels (label 0) of
a tabletop frame are mostly the table, so the plane most of them lie on is the support and
its normal facing the camera is up. RANSAC (``skimage.measure.ransac``) ignores the walls
and the floor beyond; in a cabinet or a cluttered room the largest plane may be a wall, so
look at the result before trusting it.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from skimage.measure import ransac

from ..camera import backproject, require_intrinsics
from ..validation import as_depth_image, as_label_map, as_rgb_image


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


#: (PLY property, numpy dtype) of each vertex column the kit writes.
PLY_PROPERTIES = (("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"), ("blue", "u1"),
                  ("label", "<i4"))
_PLY_TYPES = {"<f4": "float", "u1": "uchar", "<i4": "int"}


def write_ply(path, clouds, binary: bool = True, comment: str | None = None) -> Path:
    """Write object clouds into one PLY file: x, y, z (metres, camera frame), colour, label.

    Parameters
    ----------
    path : str or Path
        The ``.ply`` file to write (parent folders are created).
    clouds : list of ObjectCloud
        From :func:`~zisvfm_lite.robot.object_clouds`; each point carries its object's
        ``label`` (an extra ``int`` vertex property that viewers show as a scalar field).
        Points without colours are written grey (128).
    binary : bool
        ``binary_little_endian`` (compact, default) or ``ascii`` (readable).
    comment : str, optional
        A header comment line (e.g. where the masks came from).

    Returns
    -------
    Path
        The file written.
    """
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueError(f"path: expected a file name ending in .ply, got {path.name!r}")
    clouds = list(clouds)
    table = np.zeros(sum(c.n_points for c in clouds), dtype=list(PLY_PROPERTIES))
    start = 0
    for c in clouds:
        rows = slice(start, start + c.n_points)
        for k, axis in enumerate("xyz"):
            table[axis][rows] = c.points[:, k]
        colors = np.full((c.n_points, 3), 128, np.uint8) if c.colors is None else np.asarray(c.colors, np.uint8)
        for k, channel in enumerate(("red", "green", "blue")):
            table[channel][rows] = colors[:, k]
        table["label"][rows] = c.label
        start += c.n_points
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              "comment zisvfm-lite object point clouds: metres, camera frame (x right, y down, z forward)"]
    if comment:
        header.append("comment " + " ".join(str(comment).split()))
    header.append(f"element vertex {len(table)}")
    header += [f"property {_PLY_TYPES[dtype]} {name}" for name, dtype in PLY_PROPERTIES]
    header.append("end_header")
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            handle.write(table.tobytes())
        elif len(table):
            columns = np.column_stack([table[name].astype(np.float64) for name, _ in PLY_PROPERTIES])
            np.savetxt(handle, columns, fmt=["%.9g"] * 3 + ["%d"] * 4)
    return path


class _PlaneModel:
    """A plane n . p = d (unit n) for ``skimage.measure.ransac``: least squares through >= 3 points."""

    def __init__(self, normal=None, offset: float = 0.0):
        self.normal, self.offset = normal, float(offset)

    @classmethod
    def from_estimate(cls, points):
        points = np.asarray(points, dtype=np.float64)
        centre = points.mean(axis=0)
        _, singular, vt = np.linalg.svd(points - centre, full_matrices=False)
        if len(points) < 3 or singular[1] <= 1e-12:  # collinear samples define no plane
            return cls()
        return cls(vt[2], float(vt[2] @ centre))

    def __bool__(self) -> bool:
        return self.normal is not None

    def residuals(self, points):
        return np.abs(np.asarray(points, dtype=np.float64) @ self.normal - self.offset)


@dataclass
class SupportPlane:
    """``normal . p = offset`` in metres, camera frame; ``normal`` faces the camera (= up)."""

    normal: np.ndarray
    offset: float
    inlier_fraction: float
    n_points: int

    @property
    def view_angle_deg(self) -> float:
        """Angle between the camera's line of sight (+z) and the plane, degrees (90 = looking straight at it)."""
        return float(90.0 - np.degrees(np.arccos(np.clip(-self.normal[2], -1.0, 1.0))))

    def __str__(self) -> str:
        """One sentence: the normal (2 decimals), how the camera sees the plane, the inlier share; it
        warns when the plane is seen from below (no support to grasp from)."""
        normal = (np.round(self.normal, 2) + 0.0).tolist()
        share = f"{100 * self.inlier_fraction:.0f} % of the background on it"
        if self.normal[1] < 0:  # the normal points up in the image: a surface below the camera's eye line
            return (f"up in the camera frame: {normal}; the camera looks {self.view_angle_deg:.0f} degrees down onto "
                    f"the support ({share})")
        return (f"normal in the camera frame: {normal}, pointing DOWN in the image: this plane is seen from below "
                f"(a shelf or a cabinet top above the camera?), so it is no support to grasp from ({share})")


def support_plane(depth_mm, labels, intrinsics, threshold_m: float = 0.01, stride: int = 4, seed: int = 0,
                  max_trials: int = 200, allow_default_intrinsics: bool = False) -> SupportPlane:
    """RANSAC plane through the background points (label 0) of a frame.

    Parameters
    ----------
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole.
    labels : array-like, shape (H, W)
        Instance labels; only label-0 pixels are used.
    intrinsics : Intrinsics
        The frame's camera.
    threshold_m : float
        Inlier distance to the plane.
    stride : int
        Use every ``stride``-th pixel in each direction (speed).
    seed : int
        RANSAC's random generator.
    max_trials : int
        RANSAC iterations.
    allow_default_intrinsics : bool
        Accept intrinsics marked ``defaulted``.

    Returns
    -------
    SupportPlane
    """
    require_intrinsics(intrinsics, allow_default_intrinsics)
    depth = as_depth_image(depth_mm, "depth_mm")
    labels = as_label_map(labels, "labels", depth.shape)
    grid = np.zeros(depth.shape, bool)
    grid[::max(int(stride), 1), ::max(int(stride), 1)] = True
    points, _ = backproject(depth, intrinsics, grid & (labels == 0))
    if len(points) < 3:
        raise ValueError(f"labels: expected background pixels with depth to fit a support plane, found {len(points)}")
    model, inliers = ransac(points, _PlaneModel, min_samples=3, residual_threshold=float(threshold_m),
                            max_trials=int(max_trials), rng=np.random.default_rng(seed))
    if not model:
        raise ValueError("support plane: RANSAC found no plane in the background points")
    normal = orient(model.normal, np.stack([-points[inliers].mean(axis=0), (0.0, 0.0, -1.0)]))
    offset = model.offset if normal @ model.normal > 0 else -model.offset
    return SupportPlane(normal=normal, offset=float(offset), inlier_fraction=float(np.mean(inliers)),
                        n_points=int(len(points)))
