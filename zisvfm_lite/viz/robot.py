"""Figures for notebook 07 (from masks to grasps): object point clouds in 3D and grasp candidates.

Camera-frame points (x right, y down, z forward) are drawn with matplotlib's 3D axes as
(x, z, -y), so that the picture's vertical is the image's vertical and depth goes into the
screen. Point clouds are thinned (every k-th point) so the figures stay light.
"""

import math

import matplotlib.pyplot as plt
import numpy as np
from matplotlib import patheffects

from .common import finish, instance_colors, overlay_labels, panels, titled

#: Most points drawn per object.
MAX_POINTS_PER_OBJECT = 1500
#: Clouds wider than this (a wall or the table taken for an object) are left out of the 3D picture.
MAX_OBJECT_EXTENT_M = 0.6
#: Colours of feasible and refused grasp candidates.
FEASIBLE_COLOUR, REFUSED_COLOUR = "black", "dimgray"


def _to_plot(points) -> np.ndarray:
    """Camera frame (x, y, z) -> plotting frame (x, z, -y)."""
    return np.asarray(points, dtype=np.float64).reshape(-1, 3)[:, [0, 2, 1]] * (1, 1, -1)


def _gripper(grasp, finger_m: float = 0.04) -> tuple:
    """(colour, [finger, finger, palm], approach line) of a parallel-jaw gripper at ``grasp``, each segment (2, 3).

    The fingertips sit at the grasp position +- half the opening along the closing direction;
    the approach line runs from the pre-grasp point (10 cm back) to the palm.
    """
    tips = grasp.position + np.outer([-0.5, 0.5], grasp.width_m * grasp.closing)
    bases = tips - finger_m * grasp.approach
    jaw = [np.stack([bases[0], tips[0]]), np.stack([bases[1], tips[1]]), bases]
    return FEASIBLE_COLOUR if grasp.feasible else REFUSED_COLOUR, jaw, np.stack([grasp.pregrasp(0.10), bases.mean(0)])


def show_object_clouds(clouds, grasps=None, plane=None, source=None, title: str = "object point clouds"):
    """Every object's points in 3D, in its instance colour, with its grasp candidate and the support normal.

    At most :data:`MAX_POINTS_PER_OBJECT` points of each object are drawn, and "objects" wider
    than :data:`MAX_OBJECT_EXTENT_M` (a wall or the table taken for an object) are not drawn,
    so the real ones stay visible; the legend names them with their size. The view looks 20
    degrees down, from 70 degrees left of the camera.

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

    Returns
    -------
    matplotlib.figure.Figure
        The figure (one 3D axes).
    """
    fig = plt.figure(figsize=(9.6, 7.2), layout="constrained")
    ax = fig.add_subplot(projection="3d", computed_zorder=False)  # grippers drawn over the points
    colours = instance_colors(max([c.label for c in clouds], default=0))
    drawn = {}
    for c in clouds:
        if c.valid and float(np.max(c.extent)) > MAX_OBJECT_EXTENT_M:
            ax.plot([], [], " ", label=f"object {c.label}: {np.max(c.extent):.1f} m across, not drawn")
            continue
        drawn[c.label] = _to_plot(c.points[::math.ceil(len(c.points) / MAX_POINTS_PER_OBJECT) or 1])
        ax.scatter(*drawn[c.label].T, s=2.0, color=colours[c.label - 1], depthshade=False, label=f"object {c.label}")
    for colour, jaw, approach in [_gripper(g) for g in grasps or [] if g.label in drawn]:
        for segment, width, style in [(s, 3.0, "-") for s in jaw] + [(approach, 1.2, "--")]:
            ax.plot(*_to_plot(segment).T, color=colour, lw=width, ls=style, zorder=10)
    everything = np.concatenate([np.zeros((0, 3)), *drawn.values()])
    if len(everything):
        low, high = everything.min(axis=0), everything.max(axis=0)
        centre, radius = 0.5 * (low + high), 0.5 * float((high - low).max()) or 0.1
        ax.set(**{f"{axis}lim": (c - radius, c + radius) for axis, c in zip("xyz", centre)})
        if plane is not None:           # the support's normal as a red arrow "up" from a corner, out of the way
            start, arrow = np.array([low[0], centre[1], low[2]]), _to_plot(0.12 * plane.normal)[0]
            ax.quiver(*start, *arrow, color="tab:red", lw=2.5, zorder=11)
            ax.text(*(start + 1.1 * arrow), "up", color="tab:red", weight="bold")
    ax.set(xlabel="x (m, right)", ylabel="z (m, away from camera)", zlabel="-y (m, up in the image)")
    ax.view_init(elev=20.0, azim=-70.0)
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
    uvz = np.asarray(points, dtype=np.float64).reshape(-1, 3) @ intrinsics.matrix.T
    return uvz[:, :2] / np.where(uvz[:, 2:] > 0, uvz[:, 2:], np.nan)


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
    fig, (ax,) = panels([(titled(title + " (black: feasible, grey: refused)", source),
                          overlay_labels(rgb, labels, alpha=0.45))], figsize=(7.0, 7.0 * h / w))
    for g in grasps:
        colour, jaw, approach = _gripper(g)
        ax.plot(*project(approach, intrinsics).T, color=colour, lw=1.2, ls="--")
        for segment in jaw:             # a white edge keeps the jaws visible on dark and grey objects
            ax.plot(*project(segment, intrinsics).T, color=colour, lw=2.5, solid_capstyle="round",
                    path_effects=[patheffects.withStroke(linewidth=4.5, foreground="white")])
        u, v = project(g.position, intrinsics)[0]
        ax.text(u + 6, v - 6, str(g.label), color="white", fontsize=10, weight="bold",
                bbox={"facecolor": colour, "edgecolor": "none", "pad": 1.0})
    ax.set(xlim=(0, w - 1), ylim=(h - 1, 0))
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
    return "\n".join([
        f"rgb     {tuple(np.shape(data['rgb']))} {np.asarray(data['rgb']).dtype}",
        f"depth   {depth.shape} {depth.dtype}, metres: {valid.min():.2f} to {valid.max():.2f} "
        f"({100.0 * np.mean(depth == 0):.1f} % holes = 0)" if valid.size else f"depth   {depth.shape}: all holes",
        f"segmap  {segmap.shape} {segmap.dtype}, 0 = background, objects {ids.min()}..{ids.max()} ({len(ids)})"
        if len(ids) else f"segmap  {segmap.shape} {segmap.dtype}: no objects",
        f"K       fx = {K[0, 0]:g}, fy = {K[1, 1]:g}, cx = {K[0, 2]:g}, cy = {K[1, 2]:g}"])
