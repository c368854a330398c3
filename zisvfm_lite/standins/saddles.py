"""Where touching objects meet: saddles of the height above the support (stage-1 stand-in).

Two fruits that touch on a table are often one region for depth jumps and creases: at
the contact the depth is continuous, and once the sensor noise is smoothed away the valley
between them is shallower than the 35 degrees the object level cuts at. Their *height
above the table* tells them apart: each convex object has its own summit, and the path
from one summit to the other dips at the contact.
This is the classical watershed split of touching blobs (Beucher & Meyer, "The
morphological approach to segmentation: the watershed transformation", 1993), measured
in millimetres of height:

1. :func:`height_above_support` - the signed distance of every back-projected point (of
   the median-filtered depth the planes are found on) to the most upward-facing
   supporting plane of the frame (:mod:`~.planes`). Shelves, a table
   and the floor are parallel, so one plane serves all of them.
2. :func:`saddle_dynamics` - summits are the regional maxima of the (lightly smoothed)
   height that stand at least ``min_prominence_mm`` above their surroundings
   (``skimage.morphology.h_maxima``); a seeded watershed (``skimage.segmentation.watershed``)
   of the negated height, restricted to the pixels on no plane, cuts the objects along
   the lines where two summits' basins meet. Each line gets the *dynamics* of its pair
   of basins: the lower summit's height minus the highest point of the line between them
   (the pass). A shallow pass between two tall fruits is a deep saddle; the noise ripples
   of one surface give passes within a few millimetres of their summits.
3. Only where the surface is also a valley (a concave crease of at least ``valley_deg``,
   :func:`~.geometry.crease_cues`) is a watershed line a wall: a contact is always a
   valley, while the line the watershed must draw somewhere across a flat box front or
   a table strip between two basins is not.

:func:`~.proposals.boundary_strength` divides the result by each granularity's
``saddle_mm`` (1 cm at the "object" level): touching objects are cut apart at the part
and object levels and stay together at the "union" level, where ZISVFM's Algorithm 1
expects their union.

skimage's watershed returns the lines but not their dynamics, and no maintained library
computes per-line dynamics on a float image, so that step (a group-by maximum over the
line pixels) is written here. Everything is float64 and element-wise (no BLAS reduction),
so the result does not depend on the machine's SIMD kernels.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage

from .planes import SupportPlanes

#: Summits less prominent than this (mm) are noise of one surface, not objects.
DEFAULT_MIN_PROMINENCE_MM = 4.0
#: Gaussian smoothing of the height before the summits are found (pixels).
DEFAULT_HEIGHT_SIGMA = 2.0
#: A watershed line is a wall only where the surface is a valley of at least this angle.
#: Flat supports show concave "creases" of 10-13 deg (median) from sensor noise alone, on
#: the real samples and on the calibrated tuning set alike; 25 deg is twice that, and the
#: middle of the range (12-45 deg) over which the synthetic scores vary by 0.4 points.
DEFAULT_VALLEY_DEG = 25.0


def height_above_support(points: np.ndarray, planes: SupportPlanes) -> np.ndarray | None:
    """Height (mm) of every point above the frame's most upward-facing plane.

    "Upward" is against the image's y axis (camera y points down the image): of the planes
    whose normal has a negative y component, the one with the most negative; when none
    has (a camera looking straight down), the largest plane. The normals point towards
    the camera, so the height is positive above the support.

    Parameters
    ----------
    points : (H, W, 3) float64
        Back-projected points, mm.
    planes : SupportPlanes
        The frame's planes (:func:`~.planes.find_planes`).

    Returns
    -------
    numpy.ndarray or None
        (H, W) float64 heights in mm; None when the frame has no plane.
    """
    if not planes.models:
        return None
    upward = [m for m in planes.models if m.normal[1] < 0]
    support = min(upward, key=lambda m: m.normal[1]) if upward else planes.models[0]
    return support.distance(points)


def saddle_dynamics(height: np.ndarray, region: np.ndarray, min_prominence_mm: float = DEFAULT_MIN_PROMINENCE_MM,
                    sigma: float = DEFAULT_HEIGHT_SIGMA) -> np.ndarray:
    """Dynamics (mm) of the watershed lines that separate the summits of ``height``.

    Parameters
    ----------
    height : (H, W) float64
        Height above the support, mm (:func:`height_above_support`).
    region : (H, W) bool
        Pixels that may be split (measured and on no plane).
    min_prominence_mm : float
        Smallest prominence of a summit (``h`` of ``skimage.morphology.h_maxima``).
    sigma : float
        Gaussian smoothing of the height, pixels (0: none).

    Returns
    -------
    numpy.ndarray
        (H, W) float64: on each watershed line pixel (and the pixel after it, so that both
        sides of the straddling pixel pairs see it), min(summit a, summit b) - pass(a, b)
        for the two basins it separates; 0 elsewhere.
    """
    from skimage.morphology import h_maxima
    from skimage.segmentation import watershed

    out = np.zeros(height.shape)
    if not region.any():
        return out
    h = np.where(region, height, 0.0)
    if sigma > 0:
        # Normalised convolution: pixels outside the region do not drag the height down.
        weight = ndimage.gaussian_filter(region.astype(np.float64), sigma)
        h = ndimage.gaussian_filter(h, sigma) / np.maximum(weight, 1e-12)
    floor = h[region].min() - 1.0
    h = np.where(region, h, floor)
    markers, count = ndimage.label(h_maxima(h, min_prominence_mm).astype(bool) & region)
    if count < 2:
        return out
    basins = watershed(-h, markers, mask=region, watershed_line=True)
    summit = np.concatenate([[0.0], ndimage.maximum(h, markers, index=np.arange(1, count + 1))])
    # Line pixels (label 0 inside the region) and the two basins on either side of them.
    above = ndimage.maximum_filter(basins, 3)
    below = ndimage.minimum_filter(np.where(basins > 0, basins, count + 1), 3)
    line = region & (basins == 0) & (above > 0) & (below <= count) & (above != below)
    ys, xs = np.nonzero(line)
    if ys.size == 0:
        return out
    a, b = below[ys, xs].astype(np.int64), above[ys, xs].astype(np.int64)
    pairs, inverse = np.unique(a * (count + 1) + b, return_inverse=True)
    passes = np.full(pairs.size, -np.inf)
    np.maximum.at(passes, inverse, h[ys, xs])
    dynamics = np.minimum(summit[pairs // (count + 1)], summit[pairs % (count + 1)]) - passes
    out[ys, xs] = np.maximum(dynamics[inverse], 0.0)
    return ndimage.grey_dilation(out, size=(2, 2))


def contact_walls(dynamics: np.ndarray, crease_deg: np.ndarray, concave: np.ndarray,
                  valley_deg: float = DEFAULT_VALLEY_DEG) -> np.ndarray:
    """The saddle dynamics kept only on valleys (see the module docstring, step 3).

    Parameters
    ----------
    dynamics : (H, W) float64
        :func:`saddle_dynamics`.
    crease_deg, concave : (H, W)
        :func:`~.geometry.crease_cues`.
    valley_deg : float
        Smallest valley angle, degrees; the valley mask is grown by one pixel, because the
        watershed line and the crease maximum need not fall on the same pixel.

    Returns
    -------
    numpy.ndarray
        (H, W) float64 dynamics in mm, 0 off the valleys.
    """
    valley = ndimage.binary_dilation(concave & (crease_deg >= valley_deg))
    return np.where(valley, dynamics, 0.0)
