"""Depth geometry for the stage-1 stand-in: hole filling, surface normals, boundary cues.

These are the cues a person would use to cut a depth image into surfaces, and the
ones :class:`~zisvfm_lite.standins.proposals.DepthProposalGenerator` grows regions over:

* **depth jumps** (occlusion boundaries): neighbouring pixels whose depths differ by
  more than a fraction of the depth itself;
* **creases**: the angle between surface normals on either side of a pixel;
* **concavity**: whether a crease is a valley (an object standing on its support, two
  walls meeting) or a ridge (the edge of a box). Regions may grow across ridges but
  not across valleys at the "object" granularity: the classical local-convexity idea
  (Stein et al., LCCP, CVPR 2014) that objects are mostly convex.

Nothing here is learned. SAM sees only the colorized depth image; the stand-in reads
the depth in millimetres instead (or recovers a relative depth from the colours).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from ..camera import Intrinsics, point_map
from ..validation import as_depth_image


def fill_holes_nearest(depth_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Replace holes (depth 0) by the nearest measured depth.

    Returns (filled depth, hole mask). Uses the exact Euclidean distance transform's
    nearest-index output, so it is one pass however large the holes are. A frame without
    any measurement is returned as ones (a flat wall at 1 mm) with every pixel a hole.

    Parameters
    ----------
    depth_mm : (H, W) float64
        Depth in mm, 0 = hole.

    Returns
    -------
    (filled, holes)
        The filled float64 depth and the bool hole mask.
    """
    holes = depth_mm <= 0
    if holes.all():
        return np.ones_like(depth_mm), holes
    _, (iy, ix) = ndimage.distance_transform_edt(holes, return_indices=True)
    return depth_mm[iy, ix], holes


def smooth_depth(depth_mm: np.ndarray, sigma: float) -> np.ndarray:
    """Gaussian-smoothed depth that ignores holes (normalised convolution).

    Parameters
    ----------
    depth_mm : (H, W) array
        Depth in mm, 0 = hole.
    sigma : float
        Gaussian sigma in pixels (<= 0: no smoothing).

    Returns
    -------
    numpy.ndarray
        (H, W) float64 smoothed depth (0 where no valid pixel is near).
    """
    if sigma <= 0:
        return depth_mm
    valid = (depth_mm > 0).astype(np.float64)
    num = cv2.GaussianBlur(depth_mm * valid, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    den = cv2.GaussianBlur(valid, (0, 0), sigma, borderType=cv2.BORDER_REFLECT)
    return np.divide(num, den, out=np.zeros_like(num), where=den > 1e-6)


#: Smoothing of the normals in the two depth regimes (:func:`smoothing_for`), pixels.
DITHERED_SIGMA = 2.0
TERRACED_SIGMA = 3.0
#: Mean run of equal neighbours (pixels) from which a depth image counts as terraced: 4 px
#: = 2 sigma of the finer smoothing, beyond which that Gaussian no longer averages a step away.
TERRACE_RUN_PX = 4.0


def equal_neighbour_run(depth_mm: np.ndarray) -> float:
    """Mean run length (pixels) of equal depth values along the rows of smooth surfaces.

    Among horizontal neighbours that both have depth and differ by less than 1 % (the same
    surface), p is the share with exactly equal values; the mean run is 1 / (1 - p).
    Depth quantised in steps larger than its noise (a noise-free or heavily filtered
    sensor) is a staircase of flat terraces, long runs; a sensor whose noise dithers the
    quantisation (real OCID / HIOD frames: p ~ 0.6, runs of ~2.5 px) has short runs.

    Parameters
    ----------
    depth_mm : (H, W) array
        Depth in mm, 0 = hole.

    Returns
    -------
    float
        The mean run in pixels (``inf`` when every such pair is equal, 1.0 when no pair
        qualifies).
    """
    d = as_depth_image(depth_mm, "depth_mm")
    a, b = d[:, :-1], d[:, 1:]
    same_surface = (a > 0) & (b > 0) & (np.abs(a - b) < 0.01 * np.maximum(a, b))
    n = int(same_surface.sum())
    if n == 0:
        return 1.0
    equal = int((same_surface & (a == b)).sum())    # integer counts: exact on every machine
    return float("inf") if equal == n else n / (n - equal)


def smoothing_for(depth_mm: np.ndarray) -> float:
    """The Gaussian sigma (px) of the normals for this depth image: ``"auto"`` smoothing.

    Terraced depth (mean equal run >= :data:`TERRACE_RUN_PX`, :func:`equal_neighbour_run`)
    gets :data:`TERRACED_SIGMA` = 3 px, enough to turn the terraces back into a slope,
    so their 1-mm steps make no creases; dithered depth gets :data:`DITHERED_SIGMA` = 2 px,
    which keeps the narrow valleys between touching objects (fruit ~35 px across) that 3 px
    fills in. Chosen on the synthetic scenes: the noise-free bundled ones are terraced, the
    tuning set's calibrated sensor is dithered.

    Parameters
    ----------
    depth_mm : (H, W) array
        Depth in mm, 0 = hole.

    Returns
    -------
    float
        The sigma in pixels.
    """
    return TERRACED_SIGMA if equal_neighbour_run(depth_mm) >= TERRACE_RUN_PX else DITHERED_SIGMA


def surface_normals(points: np.ndarray) -> np.ndarray:
    """Unit surface normals (H, W, 3) from a point image: the cross product of the image
    derivatives dP/du x dP/dv (central differences), oriented towards the camera.

    Parameters
    ----------
    points : (H, W, 3) float64
        Back-projected points.

    Returns
    -------
    numpy.ndarray
        (H, W, 3) unit normals (zero where undefined).
    """
    n = np.cross(np.gradient(points, axis=1), np.gradient(points, axis=0))
    n[np.sum(n * points, axis=-1) > 0] *= -1     # towards the camera at the origin: n . P < 0
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


@dataclass
class BoundaryCues:
    """Per-pixel boundary cues of a depth image (all (H, W) float64 unless said).

    jump: relative depth jump, max |z(p) - z(q)| / z(p) over the 4 neighbours q.
    crease_deg: angle in degrees between the normals ``crease_radius`` pixels on either
        side of p (max over the horizontal and vertical direction).
    concave: bool, the crease of largest angle at p is a valley (not a ridge).
    holes: bool, no depth measured.
    """

    jump: np.ndarray
    crease_deg: np.ndarray
    concave: np.ndarray
    holes: np.ndarray


def depth_jumps(z: np.ndarray) -> np.ndarray:
    """Relative depth jump at each pixel: max over its 4 neighbours of |z_p - z_q| / z_p.

    Both pixels on either side of an occlusion edge get the jump, so a wall is two
    pixels thick. Image borders compare with themselves (jump 0).

    Parameters
    ----------
    z : (H, W) float64
        Hole-filled depth in mm.

    Returns
    -------
    numpy.ndarray
        (H, W) float64 relative jumps.
    """
    cross = ndimage.generate_binary_structure(2, 1)
    # max_q |z_p - z_q| = max(max_q z_q - z_p, z_p - min_q z_q), exactly (rounding is monotonic)
    jump = np.maximum(ndimage.grey_dilation(z, footprint=cross, mode="nearest") - z,
                      z - ndimage.grey_erosion(z, footprint=cross, mode="nearest"))
    return jump / np.maximum(z, 1e-6)


def crease_cues(points: np.ndarray, normals: np.ndarray, radius: int) -> tuple[np.ndarray, np.ndarray]:
    """Crease angle (degrees) and concavity at each pixel.

    For the horizontal and the vertical direction, the normals n_a, n_b and points P_a,
    P_b ``radius`` pixels before and after p are compared: the angle is
    arccos(n_a . n_b), and the crease is concave (a valley) when
    (n_b - n_a) . (P_b - P_a) < 0, convex (a ridge) otherwise: on a convex surface the
    normal turns the way one walks (the LCCP convexity criterion). The direction with
    the larger angle decides the concavity.

    Parameters
    ----------
    points : (H, W, 3) float64
        Back-projected points.
    normals : (H, W, 3) float64
        Unit normals.
    radius : int
        Offset in pixels on either side.

    Returns
    -------
    (angle, concave)
        (H, W) float64 crease angle in degrees and (H, W) bool valley mask.
    """
    r = int(radius)
    pn = np.pad(normals, ((r, r), (r, r), (0, 0)), mode="edge")
    pp = np.pad(points, ((r, r), (r, r), (0, 0)), mode="edge")
    h, w = normals.shape[:2]
    best_angle = np.zeros((h, w))
    concave = np.zeros((h, w), bool)
    for (ay, ax), (by, bx) in (((r, 0), (r, 2 * r)), ((0, r), (2 * r, r))):
        na, nb = pn[ay:ay + h, ax:ax + w], pn[by:by + h, bx:bx + w]
        xa, xb = pp[ay:ay + h, ax:ax + w], pp[by:by + h, bx:bx + w]
        angle = np.degrees(np.arccos(np.clip(np.sum(na * nb, axis=-1), -1.0, 1.0)))
        valley = np.sum((nb - na) * (xb - xa), axis=-1) < 0
        take = angle > best_angle
        best_angle = np.where(take, angle, best_angle)
        concave = np.where(take, valley, concave)
    return best_angle, concave


def boundary_cues(depth_mm: np.ndarray, intrinsics: Intrinsics, smoothing_sigma: float = 2.0,
                  crease_radius: int = 3) -> BoundaryCues:
    """All cues of one depth image (see :class:`BoundaryCues`).

    Jumps are read from the hole-filled depth after a 5x5 median filter (removes single
    flying pixels, keeps steps sharp); normals from a Gaussian-smoothed depth
    (``smoothing_sigma`` px, holes ignored), because raw sensor depth is quantised in
    steps of a few millimetres and per-pixel normals would be noise.

    Parameters
    ----------
    depth_mm : (H, W) float64
        Depth in mm, 0 = hole (validated by the caller).
    intrinsics : Intrinsics
        The camera.
    smoothing_sigma : float
        Smoothing of the depth for the normals, pixels.
    crease_radius : int
        See :func:`crease_cues`.

    Returns
    -------
    BoundaryCues
    """
    filled, holes = fill_holes_nearest(depth_mm)
    median = cv2.medianBlur(filled.astype(np.float32), 5).astype(np.float64)
    smooth = smooth_depth(np.where(holes, 0.0, median), smoothing_sigma)
    smooth = np.where(smooth > 0, smooth, filled)
    points = point_map(smooth, intrinsics)
    crease, concave = crease_cues(points, surface_normals(points), crease_radius)
    return BoundaryCues(jump=depth_jumps(median), crease_deg=crease, concave=concave, holes=holes)


def depth_from_colorized(colorized_depth: np.ndarray, colormap: str = "viridis",
                         near_mm: float = 500.0, far_mm: float = 2000.0) -> np.ndarray:
    """Recover a relative depth from a colorized depth image by inverting the colormap.

    Each pixel takes the index of the nearest colormap entry (k-d tree over the 256
    entries), mapped linearly to [near_mm, far_mm]; pixels far from every entry (the
    black hole colour) become holes (0). The true scale is lost in colorization, so this
    is only a fallback for when ``depth_mm`` is not given.

    Parameters
    ----------
    colorized_depth : (H, W, 3) uint8
        The colorized depth.
    colormap : str
        The matplotlib colormap it was painted with.
    near_mm, far_mm : float
        The range the colormap is mapped to.

    Returns
    -------
    numpy.ndarray
        (H, W) float64 relative depth in mm, 0 = hole.
    """
    import matplotlib
    from scipy.spatial import cKDTree

    lut = matplotlib.colormaps[colormap](np.linspace(0.0, 1.0, 256))[:, :3] * 255.0
    dist, index = cKDTree(lut).query(np.asarray(colorized_depth, dtype=np.float64).reshape(-1, 3))
    depth = near_mm + index.astype(np.float64) / 255.0 * (far_mm - near_mm)
    depth[dist > 20.0] = 0.0
    return depth.reshape(colorized_depth.shape[:2])


#: How the stand-in reads a photo (not a colorized depth): lightness as relief, this many
#: millimetres per 8-bit level on a plane at 1 m, so colour and texture edges become walls.
PHOTO_RELIEF_MM_PER_LEVEL = 2.0


def photo_relief(rgb: np.ndarray) -> np.ndarray:
    """A relief (mm) from a photo: 1000 mm plus :data:`PHOTO_RELIEF_MM_PER_LEVEL` per level of
    CIELAB lightness (OpenCV's 8-bit L*, exact integer arithmetic).

    SAM on an RGB image cuts at colour and texture edges; reading lightness as depth makes the
    stand-in do the same (stripes, checks and shading split an object into parts).

    Parameters
    ----------
    rgb : (H, W, 3) uint8
        The photo.

    Returns
    -------
    numpy.ndarray
        (H, W) float64 relief in mm, no holes.
    """
    lightness = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8), cv2.COLOR_RGB2LAB)[..., 0]
    return 1000.0 + PHOTO_RELIEF_MM_PER_LEVEL * lightness.astype(np.float64)
