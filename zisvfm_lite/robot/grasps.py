"""A top-down grasp candidate per object: a TEACHING HEURISTIC, not Contact-GraspNet.

The paper hands its masks to Contact-GraspNet, a network trained on millions of simulated
grasps, which scores 6-DoF poses on the point cloud (Sec. IV-G). This module does none of
that. It shows, with three lines of geometry, what a grasp pose is made of and why the
masks matter: approach the object from above, close the fingers across the narrow side of
its footprint, and check that the gripper opens wide enough. It knows nothing about
collisions, friction, the table or the robot's reach; never send its poses to a robot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pointcloud import orient, principal_axes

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
        pose = np.eye(4)
        pose[:3, :3] = self.rotation
        pose[:3, 3] = self.position
        return pose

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


def _unit(vector, name: str) -> np.ndarray:
    vector = np.asarray(vector, dtype=np.float64).reshape(-1)
    norm = float(np.linalg.norm(vector)) if vector.size == 3 else 0.0
    if vector.size != 3 or not np.isfinite(norm) or norm == 0:
        raise ValueError(f"{name}: expected a non-zero 3-vector, got {vector.tolist()}")
    return vector / norm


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
       principal axes (:func:`~zisvfm_lite.robot.pointcloud.principal_axes`) give the long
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
    approach = np.array([0.0, 0.0, 1.0]) if up is None else -_unit(up, "up")
    points = np.asarray(cloud.points, dtype=np.float64)
    along = points @ approach
    footprint = points - np.outer(along, approach)
    axes, _ = principal_axes(footprint)
    closing = orient(np.cross(approach, axes[0]), np.eye(3))
    closing /= np.linalg.norm(closing)
    long_axis = np.cross(closing, approach)
    across, lengthwise = footprint @ closing, footprint @ long_axis
    width, length = float(np.ptp(across)), float(np.ptp(lengthwise))
    height = float(np.ptp(along))
    centre = (0.5 * (across.max() + across.min()) * closing + 0.5 * (lengthwise.max() + lengthwise.min()) * long_axis)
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
    rows = []
    for g in grasps:
        cm = np.round(100.0 * g.position, 1) + 0.0
        rows.append({"object": g.label, "x cm": float(cm[0]), "y cm": float(cm[1]), "z cm": float(cm[2]),
                     "width cm": round(100.0 * g.width_m, 1) + 0.0, "opening cm": round(100.0 * g.opening_m, 1) + 0.0,
                     "angle deg": int(round(g.image_angle_deg)) % 180, "feasible": bool(g.feasible)})
    return rows
