"""Input checks shared by every public function.

Each helper raises ``ValueError`` naming the argument and what was expected, so a
user who passes the wrong thing learns which argument and why, not a numpy
broadcast error three calls deeper.
"""
from __future__ import annotations

import numpy as np


def to_numpy(value, name: str) -> np.ndarray:
    """Return ``value`` as a numpy array; torch tensors are moved to the CPU first."""
    if value is None:
        raise ValueError(f"{name}: expected an array, got None")
    if hasattr(value, "detach") and hasattr(value, "cpu"):  # torch.Tensor, without importing torch
        value = value.detach().cpu().numpy()
    try:
        return np.asarray(value)
    except Exception as exc:  # pragma: no cover - exotic objects
        raise ValueError(f"{name}: expected an array-like, got {type(value).__name__}") from exc


def check_ndim(array: np.ndarray, ndim: int, name: str, layout: str) -> np.ndarray:
    if array.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array of shape {layout}, got shape {array.shape}")
    return array


def check_finite(array: np.ndarray, name: str) -> np.ndarray:
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        raise ValueError(f"{name}: expected finite values, found NaN or infinity")
    return array



def as_mask_stack(masks, name: str = "masks", image_shape: tuple[int, int] | None = None) -> np.ndarray:
    """Validate a stack of binary masks and return it as ``(M, H, W)`` bool.

    ``M`` may be zero (no proposals is a normal case); ``H`` and ``W`` may not.
    Accepted dtypes: bool, or integers / floats holding only 0 and 1.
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
    """Validate an instance label map ``(H, W)`` of non-negative integers (0 = not an object)."""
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
    """Validate an RGB image ``(H, W, 3)`` uint8."""
    array = to_numpy(image, name)
    check_ndim(array, 3, name, "(H, W, 3)")
    if array.shape[2] != 3 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"{name}: expected shape (H, W, 3) with H, W > 0, got {array.shape}")
    if array.dtype != np.uint8:
        raise ValueError(f"{name}: expected dtype uint8 (0..255), got {array.dtype}")
    return array


def as_depth_image(depth, name: str = "depth") -> np.ndarray:
    """Validate a depth image ``(H, W)`` in millimetres (0 = hole) and return it as float64."""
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


def check_probability(value: float, name: str, low: float = 0.0, high: float = 1.0) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name}: expected a number in [{low}, {high}], got {type(value).__name__} {value!r}")
    value = float(value)
    if not (low <= value <= high) or np.isnan(value):
        raise ValueError(f"{name}: expected a number in [{low}, {high}], got {value}")
    return value


def check_positive_int(value, name: str, minimum: int = 1) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < minimum:
        raise ValueError(f"{name}: expected an integer >= {minimum}, got {value!r}")
    return int(value)


# ----------------------------------------------------------------------------------------------
# Scalars (PipelineConfig and the SAM generator settings)
# ----------------------------------------------------------------------------------------------

def check_number(value, name: str, low: float | None = None, high: float | None = None,
                 high_open: bool = False, hint: str = "") -> float:
    """A real number (not a bool, string or None), finite, in ``[low, high]`` (``high`` excluded if ``high_open``).

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.
    low, high : float, optional
        The accepted range (None: unbounded on that side).
    high_open : bool
        Exclude ``high`` itself.
    hint : str
        Appended to the error (e.g. what the setting means).

    Returns
    -------
    float
        ``value`` as a float.
    """
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    wanted = f"a number in [{lo}, {hi}{')' if high_open else ']'}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected {wanted}{hint}, got {type(value).__name__} {value!r}")
    number = float(value)
    if (not np.isfinite(number) or (low is not None and number < low) or (high is not None and number > high)
            or (high_open and high is not None and number >= high)):
        raise ValueError(f"{name}: expected {wanted}{hint}, got {value!r}")
    return number


def check_int(value, name: str, minimum: int = 0, hint: str = "") -> int:
    """A whole number (int or numpy integer, not a bool or float) >= ``minimum``."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected a whole number >= {minimum}{hint}, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}{hint}, got {value!r}")
    return int(value)


def check_bool(value, name: str) -> bool:
    """True or False (numpy bools too); 0/1 or strings such as "false" are refused."""
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}: expected True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def check_choice(value, name: str, choices) -> str:
    """One of ``choices`` (compared exactly)."""
    if not isinstance(value, str) or value not in choices:
        raise ValueError(f"{name}: expected one of {tuple(choices)}, got {value!r}")
    return value


def _check_point_grids(grids, settings: dict) -> None:
    if grids is None:
        if settings.get("points_per_side") is None:
            raise ValueError("amg_settings: points_per_side and point_grids are both None; give one of them "
                             "(points_per_side: 32 in the paper)")
        return
    if settings.get("points_per_side") is not None:
        raise ValueError("amg_settings: point_grids replaces points_per_side; set points_per_side to None "
                         "when giving point_grids")
    if not isinstance(grids, (list, tuple)) or len(grids) != int(settings.get("crop_n_layers", 0)) + 1:
        raise ValueError("amg_settings.point_grids: expected a list of crop_n_layers + 1 arrays of (x, y) points, "
                         f"got {type(grids).__name__}")
    for i, grid in enumerate(grids):
        g = np.asarray(grid, dtype=float)
        if g.ndim != 2 or g.shape[1] != 2 or not len(g) or not np.isfinite(g).all() or g.min() < 0 or g.max() > 1:
            raise ValueError(f"amg_settings.point_grids[{i}]: expected (N, 2) points in [0, 1] (fractions of the "
                             f"image size), got shape {g.shape}")


#: Value rules of SAM's automatic mask generator settings: name -> (kind, low, high).
_AMG_RULES = {
    "points_per_side": ("int", 1, None), "points_per_batch": ("int", 1, None),
    "pred_iou_thresh": ("unit", 0.0, 1.0), "stability_score_thresh": ("unit", 0.0, 1.0),
    "stability_score_offset": ("number", 0.0, None), "box_nms_thresh": ("unit", 0.0, 1.0),
    "crop_n_layers": ("int", 0, None), "crop_nms_thresh": ("unit", 0.0, 1.0),
    "crop_overlap_ratio": ("fraction", 0.0, 1.0), "crop_n_points_downscale_factor": ("int", 1, None),
    "min_mask_region_area": ("int", 0, None),
}


def check_amg_settings(overrides, accepted: dict) -> dict:
    """Validate overrides of SAM's automatic mask generator by name and by value.

    Parameters
    ----------
    overrides : dict
        The settings to change (``PipelineConfig.amg_settings``).
    accepted : dict
        Every name the generator takes, with its default
        (:func:`zisvfm_lite.models.sam.amg_accepted_settings`); the effective settings
        are these defaults, the paper's values and ``overrides``, in that order.

    Returns
    -------
    dict
        ``overrides`` unchanged. Raises ValueError / TypeError naming the setting.
    """
    if not isinstance(overrides, dict):
        raise TypeError(f"amg_settings: expected a dict of SamAutomaticMaskGenerator settings, got "
                        f"{type(overrides).__name__}")
    unknown = sorted(set(overrides) - set(accepted))
    if unknown:
        import difflib

        near = [difflib.get_close_matches(str(k), list(accepted), n=1) for k in unknown]
        guess = " (did you mean " + ", ".join(repr(n[0]) for n in near if n) + "?)" if any(near) else ""
        raise ValueError(f"amg_settings: unknown setting(s) {unknown}{guess}; SamAutomaticMaskGenerator accepts "
                         f"{sorted(accepted)}")
    settings = dict(accepted, **overrides)
    for key, value in overrides.items():
        name = f"amg_settings.{key}"
        kind, low, high = _AMG_RULES.get(key, (None, None, None))
        if key == "points_per_side" and value is None:
            continue
        if kind == "int":
            check_int(value, name, low)
        elif kind in ("unit", "number", "fraction"):
            check_number(value, name, low, high, high_open=kind == "fraction")
        elif key == "output_mode" and value != "binary_mask":
            raise ValueError(f"{name}: expected 'binary_mask' (stage 1 needs (H, W) bool masks), got {value!r}")
    _check_point_grids(settings.get("point_grids"), settings)
    return overrides


# ----------------------------------------------------------------------------------------------
# Frames: depth units and image size
# ----------------------------------------------------------------------------------------------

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
    refused. Returns millimetres as ``dtype`` (float32 for a Scene, float64 in ``segment``).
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
    """(H, W) with both sides >= :data:`MIN_IMAGE_SIDE`; returns it."""
    h, w = int(shape[0]), int(shape[1])
    if min(h, w) < MIN_IMAGE_SIDE:
        raise ValueError(f"{name}: the image is {w}x{h} pixels, below the minimum of {MIN_IMAGE_SIDE} pixels per side "
                         f"the pipeline supports ({MIN_IMAGE_SIDE} to {MAX_TESTED_SIDE} tested); use a larger frame "
                         "(or upscale this one, e.g. with cv2.resize)")
    return h, w
