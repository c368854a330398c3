"""Arrays: masks, label maps, RGB and depth images (shapes, dtypes, depth units), and the image size."""
from __future__ import annotations

import numpy as np

#: Plausible median of the measured depths of a tabletop RGB-D frame, in millimetres.
DEPTH_MEDIAN_RANGE_MM = (20.0, 20000.0)
#: Smallest image side the pipeline accepts (a few 14-pixel ViT patches; region growing needs room).
MIN_IMAGE_SIDE = 32
#: Largest side the kit is tested at; larger frames run (slowly, with progress) or use ``max_side``.
MAX_TESTED_SIDE = 2048


def to_numpy(value, name: str) -> np.ndarray:
    """Return ``value`` as a numpy array; torch tensors are moved to the CPU first.

    Parameters
    ----------
    value : array_like or torch.Tensor
        What was given; None is refused.
    name : str
        The argument's name, used in the error.

    Returns
    -------
    numpy.ndarray
        ``np.asarray(value)`` (a tensor is detached and copied to the CPU first).

    Raises
    ------
    ValueError
        If ``value`` is None or cannot be turned into an array.
    """
    if value is None:
        raise ValueError(f"{name}: expected an array, got None")
    if hasattr(value, "detach") and hasattr(value, "cpu"):  # torch.Tensor, without importing torch
        value = value.detach().cpu().numpy()
    try:
        return np.asarray(value)
    except Exception as exc:  # pragma: no cover - exotic objects
        raise ValueError(f"{name}: expected an array-like, got {type(value).__name__}") from exc


def check_ndim(array: np.ndarray, ndim: int, name: str, layout: str) -> np.ndarray:
    """Check that ``array`` has ``ndim`` dimensions.

    Parameters
    ----------
    array : numpy.ndarray
        The array to check.
    ndim : int
        The number of dimensions expected.
    name : str
        The argument's name, used in the error.
    layout : str
        The expected shape as shown in the error, e.g. ``"(H, W)"``.

    Returns
    -------
    numpy.ndarray
        ``array`` itself.

    Raises
    ------
    ValueError
        If ``array.ndim != ndim``.
    """
    if array.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array of shape {layout}, got shape {array.shape}")
    return array


def check_finite(array: np.ndarray, name: str) -> np.ndarray:
    """Check that a floating-point ``array`` holds no NaN or infinity.

    Parameters
    ----------
    array : numpy.ndarray
        The array to check; non-float dtypes always pass.
    name : str
        The argument's name, used in the error.

    Returns
    -------
    numpy.ndarray
        ``array`` itself.

    Raises
    ------
    ValueError
        If a float ``array`` holds NaN or infinity.
    """
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected finite values, found NaN or infinity")
    return array



def as_mask_stack(masks, name: str = "masks", image_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Validate a stack of binary masks and return it as ``(M, H, W)`` bool.

    ``M`` may be zero (no proposals is a normal case); ``H`` and ``W`` may not.
    Accepted dtypes: bool, or integers / floats holding only 0 and 1.

    Parameters
    ----------
    masks : array_like or torch.Tensor, shape (M, H, W)
        The masks.
    name : str, default "masks"
        The argument's name, used in the error.
    image_shape : tuple of int, optional
        ``(H, W)`` the masks must have (not checked when None).

    Returns
    -------
    numpy.ndarray of bool, shape (M, H, W)
        The masks.

    Raises
    ------
    ValueError
        If the masks are not 3-D, are empty images, have another image size, or hold values
        other than 0 and 1.
    """
    array = to_numpy(masks, name)
    if array.ndim == 2:
        raise ValueError(f"{name}: expected a stack of masks (M, H, W); got one 2-D mask of shape "
                         f"{array.shape} (wrap it as masks[None])")
    check_ndim(array, 3, name, "(M, H, W)")
    if array.shape[1] == 0 or array.shape[2] == 0:
        raise ValueError(f"{name}: expected masks with a non-empty image size, got shape {array.shape}")
    if image_shape is not None and tuple(array.shape[1:]) != tuple(image_shape):
        raise ValueError(f"{name}: expected masks of image size {tuple(image_shape)}, got {tuple(array.shape[1:])}")
    if array.dtype != bool:
        if array.dtype.kind not in "iuf":
            raise ValueError(f"{name}: expected a bool or 0/1 numeric array, got dtype {array.dtype}")
        if array.size and not np.isin(array, (0, 1)).all():
            raise ValueError(f"{name}: expected binary values (0/1 or bool), found other values")
        array = array.astype(bool)
    return array


def as_label_map(labels, name: str, image_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Validate an instance label map ``(H, W)`` of non-negative integers (0 = not an object).

    Parameters
    ----------
    labels : array_like or torch.Tensor, shape (H, W)
        Integer, bool, or whole-valued float labels.
    name : str
        The argument's name, used in the error.
    image_shape : tuple of int, optional
        ``(H, W)`` the map must have (not checked when None).

    Returns
    -------
    numpy.ndarray of int64, shape (H, W)
        The labels; uint64 ids beyond the int64 range are renumbered in id order (0 stays 0).

    Raises
    ------
    ValueError
        If the map is not 2-D, is empty, has another shape, or holds fractional, non-finite or
        negative labels.
    """
    array = to_numpy(labels, name)
    check_ndim(array, 2, name, "(H, W)")
    if array.size == 0:
        raise ValueError(f"{name}: expected a non-empty label map, got shape {array.shape}")
    if image_shape is not None and tuple(array.shape) != tuple(image_shape):
        raise ValueError(f"{name}: expected shape {tuple(image_shape)}, got {tuple(array.shape)}")
    if array.dtype == bool:
        return array.astype(np.int64)
    if array.dtype.kind == "f":
        check_finite(array, name)
        if not np.all(array == np.round(array)):
            raise ValueError(f"{name}: expected integer labels, found fractional values")
        array = array.astype(np.int64)
    elif array.dtype.kind not in "iu":
        raise ValueError(f"{name}: expected integer labels, got dtype {array.dtype}")
    elif array.dtype.kind == "u" and array.dtype.itemsize == 8 and array.max() > np.iinfo(np.int64).max:
        # ids beyond int64 (e.g. 2**64 - 1 as an "ignore" id): renumber in id order, 0 stays 0,
        # so each object keeps its own label and the metrics are unchanged.
        ids, inverse = np.unique(array, return_inverse=True)
        return (inverse.reshape(array.shape) + (0 if ids[0] == 0 else 1)).astype(np.int64)
    if array.size and array.min() < 0:
        raise ValueError(f"{name}: expected labels >= 0 (0 = not an object), found {array.min()}")
    return array.astype(np.int64, copy=False)


def as_rgb_image(image, name: str = "rgb") -> np.ndarray:
    """Validate an RGB image ``(H, W, 3)`` uint8.

    Parameters
    ----------
    image : array_like or torch.Tensor, shape (H, W, 3)
        The image, uint8.
    name : str, default "rgb"
        The argument's name, used in the error.

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The image (not copied).

    Raises
    ------
    ValueError
        If the shape is not (H, W, 3) with H, W > 0, or the dtype is not uint8.
    """
    array = to_numpy(image, name)
    check_ndim(array, 3, name, "(H, W, 3)")
    if array.shape[2] != 3 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"{name}: expected shape (H, W, 3) with H, W > 0, got {array.shape}")
    if array.dtype != np.uint8:
        raise ValueError(f"{name}: expected dtype uint8 (0..255), got {array.dtype}")
    return array


def as_depth_image(depth, name: str = "depth") -> np.ndarray:
    """Validate a depth image ``(H, W)`` in millimetres (0 = hole) and return it as float64.

    Parameters
    ----------
    depth : array_like or torch.Tensor, shape (H, W)
        Numeric depth in millimetres, 0 for holes.
    name : str, default "depth"
        The argument's name, used in the error.

    Returns
    -------
    numpy.ndarray of float64, shape (H, W)
        The depth in millimetres.

    Raises
    ------
    ValueError
        If the image is not 2-D, is empty, is not numeric, or holds NaN, infinity or negative
        values.
    """
    array = to_numpy(depth, name)
    check_ndim(array, 2, name, "(H, W)")
    if array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"{name}: expected a non-empty depth image, got shape {array.shape}")
    if array.dtype.kind not in "iuf":
        raise ValueError(f"{name}: expected a numeric depth image in millimetres, got dtype {array.dtype}")
    array = array.astype(np.float64)
    if np.isnan(array).any():
        raise ValueError(f"{name}: expected depth in millimetres with 0 for holes, found NaN "
                         "(replace NaN with 0 to mark holes)")
    if np.isinf(array).any():
        raise ValueError(f"{name}: expected finite depth in millimetres, found infinity")
    if (array < 0).any():
        raise ValueError(f"{name}: expected depth >= 0 millimetres (0 = hole), found {array.min()}")
    return array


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
