"""Figures for notebook 07 (from masks to grasps): object point clouds in 3D and grasp candidates.

Camera-frame points (x right, y down, z forward) are drawn with matplotlib's 3D axes as
(x, z, -y), so that the picture's vertical is the image's vertical and depth goes into the
screen. Point clouds are thinned (every k-th point) so the figures stay light.
"""
from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from .common import finish, hide_axes, instance_colors, overlay_labels, subplots, titled

#: Most points drawn per object.
MAX_POINTS_PER_OBJECT = 1500
#: Colours of feasible and refused grasp candidates.
FEASIBLE_COLOUR, REFUSED_COLOUR = "black", "dimgray"


def _to_plot(points) -> np.ndarray:
    """Camera frame (x, y, z) -> plotting frame (x, z, -y)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    return np.stack([points[:, 0], points[:, 2], -points[:, 1]], axis=1)


def _thin(points, limit: int) -> np.ndarray:
    step = max(1, int(np.ceil(len(points) / max(int(limit), 1))))
    return points[::step]


def _gripper_segments(grasp, finger_m: float = 0.04) -> tuple[list[np.ndarray], np.ndarray]:
    """A parallel-jaw gripper at ``grasp`` as line segments (2, 3): ([finger, finger, palm], approach).

    The fingertips sit at the grasp position +- half the opening along the closing direction;
    the approach line runs from the pre-grasp point (10 cm back) to the palm.
    """
    half = 0.5 * grasp.width_m * grasp.closing
    tips = [grasp.position - half, grasp.position + half]
    bases = [t - finger_m * grasp.approach for t in tips]
    palm_centre = 0.5 * (bases[0] + bases[1])
    return ([np.stack([bases[0], tips[0]]), np.stack([bases[1], tips[1]]), np.stack(bases)],
            np.stack([grasp.pregrasp(0.10), palm_centre]))


def _set_equal_3d(ax, points) -> None:
    low, high = points.min(axis=0), points.max(axis=0)
    centre, radius = 0.5 * (low + high), 0.5 * float((high - low).max()) or 0.1
    for set_lim, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        set_lim(c - radius, c + radius)


def _draw_grippers(ax, grasps, shown) -> None:
    """Each grasp of an object in ``shown`` as a parallel-jaw gripper and its dashed approach line."""
    for g in [g for g in grasps or [] if g.label in shown]:
        jaw, approach = _gripper_segments(g)
        colour = FEASIBLE_COLOUR if g.feasible else REFUSED_COLOUR
        for segment, width, style in [(s, 3.0, "-") for s in jaw] + [(approach, 1.2, "--")]:
            seg = _to_plot(segment)
            ax.plot(seg[:, 0], seg[:, 1], seg[:, 2], color=colour, lw=width, ls=style, zorder=10)


def _draw_up_arrow(ax, plane, everything) -> None:
    """The support plane's normal as a red arrow "up" from a corner of the scene, out of the way."""
    low, high = everything.min(axis=0), everything.max(axis=0)
    start = np.array([low[0], 0.5 * (low[1] + high[1]), low[2]])
    arrow = _to_plot(0.12 * plane.normal)[0]
    ax.quiver(*start, *arrow, color="tab:red", lw=2.5, zorder=11)
    ax.text(*(start + 1.1 * arrow), "up", color="tab:red", weight="bold")


def show_object_clouds(clouds, grasps=None, plane=None, source=None, title: str = "object point clouds",
                       max_points: int = MAX_POINTS_PER_OBJECT, max_extent_m: float = 0.6, elev: float = 20.0,
                       azim: float = -70.0):
    """Every object's points in 3D, in its instance colour, with its grasp candidate and the support normal.

    "Objects" wider than ``max_extent_m`` (a wall or the table taken for an object) are not
    drawn, so the real ones stay visible; the legend names them with their size.

    Parameters
    ----------
    clouds : list of ObjectCloud
        The objects' camera-frame point clouds (metres), from :mod:`zisvfm_lite.robot.pointcloud`.
    grasps : list of GraspCandidate, optional
        Drawn as black (feasible) or grey (refused) parallel-jaw grippers with their approach line.
    plane : SupportPlane, optional
        Its normal is drawn as an arrow ("up") from a corner of the scene.
    source : object or bool, optional
        Tags the title with the backend (stand-in or SAM + DINOv2).
    title : str, default "object point clouds"
        Start of the axes title.
    max_points : int, default MAX_POINTS_PER_OBJECT
        Most points drawn per object.
    max_extent_m : float, default 0.6
        Clouds whose largest extent exceeds this are left out of the picture (and named).
    elev, azim : float, default 20.0 and -70.0
        The 3D view, in degrees.

    Returns
    -------
    matplotlib.figure.Figure
        The figure (one 3D axes).
    """
    fig = plt.figure(figsize=(9.6, 7.2), layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)  # grippers drawn over the points
    colours = instance_colors(max([c.label for c in clouds], default=0))
    drawn, shown = [np.zeros((0, 3))], set()
    for c in clouds:
        if c.valid and float(np.max(c.extent)) > max_extent_m:
            ax.plot([], [], " ", label=f"object {c.label}: {np.max(c.extent):.1f} m across, not drawn")
            continue
        pts = _to_plot(_thin(c.points, max_points))
        drawn.append(pts)
        shown.add(c.label)
        ax.scatter(pts[:, 0], pts[:, 1], pts[:, 2], s=2.0, color=colours[c.label - 1], depthshade=False,
                   label=f"object {c.label}")
    _draw_grippers(ax, grasps, shown)
    everything = np.concatenate(drawn)
    if len(everything):
        _set_equal_3d(ax, everything)
        if plane is not None:
            _draw_up_arrow(ax, plane, everything)
    ax.set(xlabel="x (m, right)", ylabel="z (m, away from camera)", zlabel="-y (m, up in the image)")
    ax.view_init(elev=elev, azim=azim)
    ax.set_box_aspect((1, 1, 1), zoom=0.9)
    ax.set_title(titled(title + "\nand grasp candidates (black: feasible, grey: refused)", source))
    if clouds:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), markerscale=5, frameon=False)
    return fig


def project(points, intrinsics) -> np.ndarray:
    """Camera-frame points (N, 3) to pixel coordinates (N, 2) as (u, v) = (column, row).

    Parameters
    ----------
    points : array_like, shape (N, 3) or (3,)
        Camera-frame points (x right, y down, z forward).
    intrinsics : Intrinsics
        The pinhole camera (``fx``, ``fy``, ``cx``, ``cy`` in pixels).

    Returns
    -------
    numpy.ndarray of float64, shape (N, 2)
        ``(u, v)`` per point; NaN for points with z <= 0.
    """
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z = np.where(points[:, 2] > 0, points[:, 2], np.nan)
    return np.stack([intrinsics.fx * points[:, 0] / z + intrinsics.cx,
                     intrinsics.fy * points[:, 1] / z + intrinsics.cy], axis=1)


def show_grasps_on_image(rgb, labels, grasps, intrinsics, source=None, title: str = "grasp candidates"):
    """The masks on the image with each grasp candidate's gripper projected by K.

    Black grippers are feasible candidates, grey ones refused (too wide, a wall, furniture); each is
    numbered by its object.

    Parameters
    ----------
    rgb : numpy.ndarray of uint8, shape (H, W, 3)
        The colour image.
    labels : numpy.ndarray of int, shape (H, W)
        Instance label map, 0 = background (drawn as coloured overlays).
    grasps : list of GraspCandidate
        The candidates, in the camera frame (metres).
    intrinsics : Intrinsics
        The camera that projects them (:func:`project`).
    source : object or bool, optional
        Tags the title with the backend.
    title : str, default "grasp candidates"
        Start of the axes title.

    Returns
    -------
    matplotlib.figure.Figure
        The figure.
    """
    h, w = np.asarray(labels).shape
    fig, ax = subplots(figsize=(7.0, 7.0 * h / w))
    ax.imshow(overlay_labels(rgb, labels, alpha=0.45))
    for g in grasps:
        colour = FEASIBLE_COLOUR if g.feasible else REFUSED_COLOUR
        jaw, approach = _gripper_segments(g)
        uv = project(approach, intrinsics)
        ax.plot(uv[:, 0], uv[:, 1], color=colour, lw=1.2, ls="--")
        for segment in jaw:
            uv = project(segment, intrinsics)
            ax.plot(uv[:, 0], uv[:, 1], color="white", lw=4.5, solid_capstyle="round")
            ax.plot(uv[:, 0], uv[:, 1], color=colour, lw=2.5, solid_capstyle="round")
        u, v = project(g.position, intrinsics)[0]
        ax.text(u + 6, v - 6, str(g.label), color="white", fontsize=10, weight="bold",
                bbox={"facecolor": colour, "edgecolor": "none", "pad": 1.0})
    ax.set_xlim(0, w - 1)
    ax.set_ylim(h - 1, 0)
    hide_axes(ax)
    ax.set_title(titled(title + " (black: feasible, grey: refused)", source))
    return finish(fig)


def graspnet_file_summary(data: dict) -> str:
    """What a Contact-GraspNet input dict holds: one line per key with shape, dtype and range.

    Parameters
    ----------
    data : dict
        As read back with ``np.load(path, allow_pickle=True).item()``.

    Returns
    -------
    str
        Depth range in metres over the measured pixels (2 decimals), the object ids, K.
    """
    depth, segmap = np.asarray(data["depth"]), np.asarray(data["segmap"])
    valid = depth[depth > 0]
    ids = np.unique(segmap[segmap > 0])
    K = np.asarray(data["K"])
    lines = [f"rgb     {tuple(np.shape(data['rgb']))} {np.asarray(data['rgb']).dtype}",
             f"depth   {depth.shape} {depth.dtype}, metres: {valid.min():.2f} to {valid.max():.2f} "
             f"({100.0 * np.mean(depth == 0):.1f} % holes = 0)" if valid.size else f"depth   {depth.shape}: all holes",
             f"segmap  {segmap.shape} {segmap.dtype}, 0 = background, objects {ids.min()}..{ids.max()} ({len(ids)})"
             if len(ids) else f"segmap  {segmap.shape} {segmap.dtype}: no objects",
             f"K       fx = {K[0, 0]:g}, fy = {K[1, 1]:g}, cx = {K[0, 2]:g}, cy = {K[1, 2]:g}"]
    return "\n".join(lines)
