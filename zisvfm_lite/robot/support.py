"""The support plane under the objects (table, shelf, floor): which way is up in the camera frame.

A grasp "from above" needs the world's up direction, and the camera is usually tilted. The
background pixels (label 0) of a tabletop frame are mostly the table, so the plane that
most of them lie on is the support, and its normal facing the camera is up. RANSAC
(``skimage.measure.ransac``) ignores the walls and the floor beyond; in a cabinet or a
cluttered room the largest plane may be a wall, so look at the result before trusting it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import as_depth_image, as_label_map
from .camera import require_intrinsics
from .pointcloud import backproject, orient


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

    def describe(self) -> str:
        """One sentence: the normal (2 decimals), how the camera sees the plane, the inlier share.

        Returns
        -------
        str
            The sentence; it warns when the plane is seen from below (no support to grasp from).
        """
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
    from skimage.measure import ransac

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
