"""Frames: depth units and image size."""
from __future__ import annotations

import numpy as np

from .arrays import to_numpy


#: Plausible median of the measured depths of a tabletop RGB-D frame, in millimetres.
DEPTH_MEDIAN_RANGE_MM = (20.0, 20000.0)
#: Smallest image side the pipeline accepts (a few 14-pixel ViT patches; region growing needs room).
MIN_IMAGE_SIDE = 32
#: Largest side the kit is tested at; larger frames run (slowly, with progress) or use ``max_side``.
MAX_TESTED_SIDE = 2048


def check_depth_units(depth_mm: np.ndarray, name: str = "depth") -> np.ndarray:
    """Refuse depth whose measured values cannot be millimetres of a tabletop scene.

    A median below 20 mm is depth in metres (0.3-3 for a table) read as millimetres; one
    above 20 m is a smaller unit (e.g. 0.1 mm). Both are refused with the fix,
    ``depth_scale``. A frame with no measured pixel passes.

    Parameters
    ----------
    depth_mm : numpy.ndarray, shape (H, W)
        Depth in millimetres, 0 (or less) = hole.
    name : str, default "depth"
        The argument's name, used in the error.

    Returns
    -------
    numpy.ndarray
        ``depth_mm`` itself.

    Raises
    ------
    ValueError
        If the median of the measured depths lies outside :data:`DEPTH_MEDIAN_RANGE_MM`.
    """
    valid = depth_mm[depth_mm > 0]
    if not valid.size:
        return depth_mm
    median = float(np.median(valid))
    low, high = DEPTH_MEDIAN_RANGE_MM
    if median < low:
        raise ValueError(f"{name}: the measured depths have median {median:.3g}, implausible in millimetres (metres?); "
                         "depth must be in millimetres (0 = hole): multiply metres by 1000 (depth * 1000 in memory, "
                         "depth_scale=1000 in load_scene / read_depth)")
    if median > high:
        raise ValueError(f"{name}: the measured depths have median {median:.6g} mm ({median / 1000:.3g} m), "
                         "implausible for a tabletop frame; if the unit is smaller than a millimetre, convert it to "
                         "millimetres (depth_scale=0.1 in load_scene / read_depth for tenths of a millimetre)")
    return depth_mm


def as_metric_depth(depth, name: str = "depth", dtype=np.float32) -> np.ndarray:
    """The one rule for depth entering a :class:`~zisvfm_lite.scenes.Scene` or ``ZISVFM.segment``.

    Depth is (H, W), in millimetres, 0 = hole. 16-bit (or wider) integers or floats are
    accepted; 8-bit or bool images are refused (an 8-bit picture of depth is a
    visualisation, not a measurement); NaN and infinity are holes (as the UOIS loaders
    read them); negative values and implausible units (:func:`check_depth_units`) are
    refused.

    Parameters
    ----------
    depth : array_like or torch.Tensor, shape (H, W)
        Depth in millimetres.
    name : str, default "depth"
        The argument's name, used in the error.
    dtype : numpy dtype, default numpy.float32
        The dtype of the result (float32 for a Scene, float64 in ``segment``).

    Returns
    -------
    numpy.ndarray, shape (H, W)
        Millimetres as ``dtype``, non-finite values set to 0 (holes).

    Raises
    ------
    ValueError
        If the image is not 2-D, is empty, is 8-bit / bool / non-numeric, holds negative
        values, or its units are implausible.
    """
    array = to_numpy(depth, name)
    if array.ndim != 2:
        raise ValueError(f"{name}: expected a single-channel (H, W) depth image in millimetres, got shape "
                         f"{array.shape}")
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"{name}: expected a non-empty depth image, got shape {array.shape}")
    if array.dtype.kind not in "iuf" or array.dtype.itemsize < 2:
        raise ValueError(f"{name}: expected 16-bit integer or floating-point depth in millimetres, got dtype "
                         f"{array.dtype} (an 8-bit image cannot hold metric depth)")
    out = array.astype(dtype)
    out[~np.isfinite(out)] = 0.0
    if (out < 0).any():
        raise ValueError(f"{name}: expected depth >= 0 millimetres (0 = hole), found {out.min()}")
    return check_depth_units(out, name)


def check_image_size(shape, name: str = "rgb") -> tuple[int, int]:
    """(H, W) with both sides >= :data:`MIN_IMAGE_SIDE`; returns it.

    Parameters
    ----------
    shape : tuple of int
        The image's shape; only the first two entries (H, W) are read.
    name : str, default "rgb"
        The argument's name, used in the error.

    Returns
    -------
    tuple of int
        ``(H, W)``.

    Raises
    ------
    ValueError
        If either side is below :data:`MIN_IMAGE_SIDE`.
    """
    h, w = int(shape[0]), int(shape[1])
    if min(h, w) < MIN_IMAGE_SIDE:
        raise ValueError(f"{name}: the image is {w}x{h} pixels, below the minimum of {MIN_IMAGE_SIDE} pixels per side "
                         f"the pipeline supports ({MIN_IMAGE_SIDE} to {MAX_TESTED_SIDE} tested); use a larger frame "
                         "(or upscale this one, e.g. with cv2.resize)")
    return h, w
