"""Point clouds: one per segmented object (metres, camera frame), as PLY files, the support plane,
and a top-down grasp candidate per object (a TEACHING HEURISTIC, not Contact-GraspNet).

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

The paper hands its masks to Contact-GraspNet, a network trained on millions of simulated
grasps, which scores 6-DoF poses on the point cloud (Sec. IV-G). This module does none of
that. It shows, with three lines of geometry, what a grasp pose is made of and why the
masks matter: approach the object from above, close the fingers across the narrow side of
its footprint, and check that the gripper opens wide enough. It knows nothing about
collisions, friction, the table or the robot's reach; never send its poses to a robot.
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
    variances, vectors = variances[::-1], vectors[:, ::-1].T  # largest spread first (eigh sorts ascending)
    major = orient(vectors[0], np.eye(3))
    # The minor axis towards the camera: against the mean viewing ray (or -z if it is edge-on).
    minor = orient(vectors[2], np.stack([-points.mean(axis=0), (0.0, 0.0, -1.0)]))
    return np.stack([major, np.cross(minor, major), minor]), np.clip(variances, 0.0, None)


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
    return [{"object": c.label, "pixels": c.n_pixels, "points": c.n_points, **_xyz_cm(c.centroid),
             "extent cm": " x ".join(f"{v:.1f}" for v in _cm(c.extent)) if c.valid else "-"} for c in clouds]


def _cm(metres) -> list[float]:
    """Centimetres, 1 decimal; + 0.0 turns -0.0 into 0.0 so the text is the same on every machine."""
    return (np.round(100.0 * np.asarray(metres, dtype=np.float64), 1) + 0.0).tolist()


def _xyz_cm(point) -> dict[str, float]:
    """A point's ``x cm``, ``y cm``, ``z cm`` table columns."""
    return dict(zip(("x cm", "y cm", "z cm"), _cm(point)))


#: (PLY property, numpy dtype, PLY type) of each vertex column the kit writes.
PLY_PROPERTIES = (("x", "<f4", "float"), ("y", "<f4", "float"), ("z", "<f4", "float"), ("red", "u1", "uchar"),
                  ("green", "u1", "uchar"), ("blue", "u1", "uchar"), ("label", "<i4", "int"))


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
    dtype = [(name, kind) for name, kind, _ in PLY_PROPERTIES]
    table = np.concatenate([np.rec.fromarrays([*c.points.T, *(np.full((c.n_points, 3), 128) if c.colors is None
                                                              else c.colors).T, np.full(c.n_points, c.label)], dtype)
                            for c in clouds] + [np.zeros(0, dtype)])
    header = ["ply", f"format {'binary_little_endian' if binary else 'ascii'} 1.0",
              "comment zisvfm-lite object point clouds: metres, camera frame (x right, y down, z forward)",
              *(["comment " + " ".join(str(comment).split())] if comment else []), f"element vertex {len(table)}",
              *(f"property {ply_type} {name}" for name, _, ply_type in PLY_PROPERTIES), "end_header"]
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as handle:
        handle.write(("\n".join(header) + "\n").encode("ascii"))
        if binary:
            handle.write(table.tobytes())
        else:
            np.savetxt(handle, table, fmt=["%.9g"] * 3 + ["%d"] * 4)
    return path


class _PlaneModel:
    """A plane n . p = d (unit n) for ``skimage.measure.ransac``: least squares through >= 3 points."""

    def __init__(self, normal, offset: float):
        self.normal, self.offset = normal, offset

    @classmethod
    def from_estimate(cls, points):
        centre = points.mean(axis=0)
        _, singular, vt = np.linalg.svd(points - centre, full_matrices=False)
        # collinear samples define no plane: None, which ransac skips (and returns when nothing fits)
        return cls(vt[2], float(vt[2] @ centre)) if singular[1] > 1e-12 else None

    def residuals(self, points):
        return np.abs(points @ self.normal - self.offset)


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
    grid = (np.indices(depth.shape) % max(int(stride), 1) == 0).all(axis=0)  # every stride-th row and column
    points, _ = backproject(depth, intrinsics, grid & (labels == 0))
    if len(points) < 3:
        raise ValueError(f"labels: expected background pixels with depth to fit a support plane, found {len(points)}")
    model, inliers = ransac(points, _PlaneModel, min_samples=3, residual_threshold=float(threshold_m),
                            max_trials=int(max_trials), rng=np.random.default_rng(seed))
    if model is None:
        raise ValueError("support plane: RANSAC found no plane in the background points")
    normal = orient(model.normal, np.stack([-points[inliers].mean(axis=0), (0.0, 0.0, -1.0)]))
    offset = model.offset if normal @ model.normal > 0 else -model.offset
    return SupportPlane(normal=normal, offset=float(offset), inlier_fraction=float(np.mean(inliers)),
                        n_points=int(len(points)))


#: Printed with every candidate so nobody mistakes it for a grasp planner.
TEACHING_HEURISTIC = "top-down teaching heuristic from principal axes (not Contact-GraspNet; not for a robot)"
#: Maximum opening of a Franka Panda gripper, the gripper Contact-GraspNet was trained for.
PANDA_MAX_WIDTH_M = 0.08


@dataclass
class GraspCandidate:
    """A parallel-jaw grasp in the camera frame (metres).

    ``position`` is where the midpoint between the fingertips goes, ``approach`` the
    direction the gripper moves in along, ``closing`` the direction the fingers close along,
    ``width_m`` the object's width there and ``opening_m`` the jaw opening it needs (width
    plus clearance), ``length_m`` the footprint's long side, ``height_m`` its visible height.
    ``pose`` is the 4x4 gripper pose with x = closing, y = approach x closing, z = approach
    (Contact-GraspNet's gripper axes).
    """

    label: int
    position: np.ndarray
    approach: np.ndarray
    closing: np.ndarray
    width_m: float
    height_m: float
    feasible: bool
    reason: str
    opening_m: float = float("nan")
    length_m: float = float("nan")
    method: str = TEACHING_HEURISTIC

    @property
    def rotation(self) -> np.ndarray:
        """3x3, columns closing, approach x closing, approach."""
        return np.stack([self.closing, np.cross(self.approach, self.closing), self.approach], axis=1)

    @property
    def pose(self) -> np.ndarray:
        """4x4 homogeneous gripper pose in the camera frame."""
        return np.block([[self.rotation, np.reshape(self.position, (3, 1))], [np.zeros((1, 3)), np.ones((1, 1))]])

    def pregrasp(self, standoff_m: float = 0.10) -> np.ndarray:
        """The position ``standoff_m`` back along the approach (where the motion to the grasp starts).

        Parameters
        ----------
        standoff_m : float, default 0.10
            The distance back along ``approach``, in metres.

        Returns
        -------
        numpy.ndarray of float64, shape (3,)
            The pre-grasp position in the camera frame (metres).
        """
        return self.position - float(standoff_m) * self.approach

    @property
    def image_angle_deg(self) -> float:
        """Direction of ``closing`` in the image plane, degrees in [0, 180) (a jaw is symmetric)."""
        return float(np.degrees(np.arctan2(self.closing[1], self.closing[0])) % 180.0)


def judge_grasp(width_m: float, length_m: float, max_width_m: float = PANDA_MAX_WIDTH_M,
                clearance_m: float = 0.005, min_width_m: float = 0.005, max_length_m: float = 0.5) -> tuple[bool, str]:
    """Whether a parallel-jaw gripper can take a footprint ``width_m`` across and ``length_m`` long.

    The jaws must open to the width plus ``clearance_m`` on each side; a footprint thinner
    than ``min_width_m`` is a vertical surface seen from above (a wall, a panel), and one
    longer than ``max_length_m`` is not an object a gripper lifts (a table edge, a shelf).

    Parameters
    ----------
    width_m : float
        The footprint's extent along the closing direction, in metres.
    length_m : float
        The footprint's long side, in metres.
    max_width_m : float, default 0.08
        The gripper's largest opening (:data:`PANDA_MAX_WIDTH_M`, Franka Panda).
    clearance_m : float, default 0.005
        Free space wanted between each finger and the object.
    min_width_m : float, default 0.005
        Thinner footprints are vertical surfaces, not objects.
    max_length_m : float, default 0.5
        Longer footprints are not objects a gripper lifts.

    Returns
    -------
    (bool, str)
        Feasible, and the reason in words.
    """
    opening = width_m + 2.0 * clearance_m
    if width_m < min_width_m:
        return False, f"only {100 * width_m:.1f} cm across from above: a vertical surface, not an object to grasp"
    if length_m > max_length_m:
        return False, f"{100 * length_m:.0f} cm long: larger than an object a gripper lifts"
    if opening > max_width_m:
        return False, f"needs a {100 * opening:.1f} cm opening, wider than the {100 * max_width_m:.0f} cm gripper"
    return True, f"a {100 * opening:.1f} cm opening fits the {100 * max_width_m:.0f} cm gripper"


def top_down_grasp(cloud, up=None, max_width_m: float = PANDA_MAX_WIDTH_M, finger_depth_m: float = 0.03,
                   clearance_m: float = 0.005, min_points: int = 20) -> GraspCandidate | None:
    """The teaching heuristic: approach from above, close across the footprint's minor axis.

    1. approach a = -up (default: the camera's viewing direction +z, "down" as the camera
       sees the scene; give ``up`` in the camera frame, e.g. the table normal, for real down);
    2. project the points on the plane perpendicular to a: the object's *footprint*; its
       principal axes (:func:`principal_axes`) give the long
       direction, and the fingers close along the other in-plane axis;
    3. width = the footprint's extent along the closing direction; the jaws open to the
       width plus ``clearance_m`` per side, and :func:`judge_grasp` says whether that is
       feasible; the fingertips go ``finger_depth_m`` below the top surface (at most half the
       visible height), centred on the footprint's box.

    Parameters
    ----------
    cloud : ObjectCloud
        One object's points (metres, camera frame).
    up : array-like, shape (3,), optional
        The world's up direction in the camera frame.
    max_width_m : float
        The gripper's largest opening (Franka Panda: 0.08 m).
    finger_depth_m : float
        How far below the top surface the fingertips go.
    clearance_m : float
        Free space wanted between each finger and the object when the jaws close in.
    min_points : int
        Objects with fewer points get no candidate (None).

    Returns
    -------
    GraspCandidate or None
    """
    if float(max_width_m) <= 0 or float(finger_depth_m) < 0 or float(clearance_m) < 0:
        raise ValueError(f"max_width_m / finger_depth_m / clearance_m: expected > 0, >= 0, >= 0, got {max_width_m}, "
                         f"{finger_depth_m}, {clearance_m}")
    if cloud.n_points < max(int(min_points), 3):
        return None
    approach = -np.asarray((0.0, 0.0, -1.0) if up is None else up, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(approach)) if approach.size == 3 else 0.0
    if not np.isfinite(norm) or norm == 0:
        raise ValueError(f"up: expected a non-zero 3-vector, got {(-approach).tolist()}")
    approach /= norm
    points = np.asarray(cloud.points, dtype=np.float64)
    along = points @ approach
    footprint = points - np.outer(along, approach)
    axes, _ = principal_axes(footprint)
    closing = orient(np.cross(approach, axes[0]), np.eye(3))
    closing /= np.linalg.norm(closing)
    frame = np.stack([closing, np.cross(closing, approach)])  # across and along the footprint
    local = footprint @ frame.T
    (width, length), height = (float(v) for v in np.ptp(local, axis=0)), float(np.ptp(along))
    centre = 0.5 * (local.max(axis=0) + local.min(axis=0)) @ frame
    depth = along.min() + min(float(finger_depth_m), 0.5 * height)
    feasible, reason = judge_grasp(width, length, float(max_width_m), float(clearance_m))
    return GraspCandidate(label=cloud.label, position=centre + depth * approach, approach=approach, closing=closing,
                          width_m=width, height_m=height, feasible=feasible, reason=reason,
                          opening_m=width + 2.0 * float(clearance_m), length_m=length)


def top_down_grasps(clouds, **kwargs) -> list[GraspCandidate]:
    """:func:`top_down_grasp` for every cloud that gets a candidate (same keyword arguments).

    Parameters
    ----------
    clouds : iterable of ObjectCloud
        The objects' point clouds.
    **kwargs
        Passed to :func:`top_down_grasp` (``up``, ``max_width_m``, ``finger_depth_m``,
        ``clearance_m``, ``min_points``).

    Returns
    -------
    list of GraspCandidate
        One candidate per cloud with enough points, in the clouds' order.
    """
    return [g for g in (top_down_grasp(c, **kwargs) for c in clouds) if g is not None]


def grasps_table(grasps) -> list[dict]:
    """Rows for printing: object, position, width and opening (cm, 1 decimal), image angle, feasible.

    Parameters
    ----------
    grasps : list of GraspCandidate

    Returns
    -------
    list of dict
    """
    return [{"object": g.label, **_xyz_cm(g.position), "width cm": _cm(g.width_m), "opening cm": _cm(g.opening_m),
             "angle deg": int(round(g.image_angle_deg)) % 180, "feasible": bool(g.feasible)} for g in grasps]
