"""Input checks shared by every public function, and the optional extras.

A wrong Python type is a ``TypeError``, a wrong value (out of range, not a choice, an array of the
wrong shape or dtype) a ``ValueError``, each naming the argument and what was expected, so a user
learns which argument and why, not a numpy error three calls deeper. ``PipelineConfig`` runs them
when it is made. Arrays: masks, label maps, RGB and depth images (depth in millimetres) and the
image size; scalars: numbers, choices, flags and the SAM generator's settings; imports: the names
a package resolves on first use (PEP 562, :func:`lazy_getattr`) and the optional extras.
"""
from __future__ import annotations

import difflib
import importlib
from typing import Callable

import numpy as np

#: Plausible median of the measured depths of a tabletop RGB-D frame, in millimetres.
DEPTH_MEDIAN_RANGE_MM = (20.0, 20000.0)
#: Smallest image side the pipeline accepts (a few 14-pixel ViT patches; region growing needs room).
MIN_IMAGE_SIDE = 32
#: Largest side the kit is tested at; larger frames run (slowly, with progress) or use ``max_side``.
MAX_TESTED_SIDE = 2048


def to_numpy(value, name: str, ndim: int | None = None, layout: str = "") -> np.ndarray:
    """Return ``value`` as a numpy array (torch tensors moved to the CPU first), of ``ndim`` dimensions.

    Parameters
    ----------
    value : array_like or torch.Tensor
        What was given; None is refused (ValueError).
    name : str
        The argument's name, used in the error.
    ndim : int, optional
        The number of dimensions the array must have (ValueError otherwise); None: any.
    layout : str, default ""
        The expected shape as shown in that error, e.g. ``"(H, W)"``.

    Returns
    -------
    numpy.ndarray
        ``np.asarray(value)`` (a tensor is detached and copied to the CPU first).
    """
    if value is None:
        raise ValueError(f"{name}: expected an array, got None")
    if hasattr(value, "detach") and hasattr(value, "cpu"):  # torch.Tensor, without importing torch
        value = value.detach().cpu().numpy()
    array = np.asarray(value)
    if ndim is not None and array.ndim != ndim:
        raise ValueError(f"{name}: expected a {ndim}-D array of shape {layout}, got shape {array.shape}")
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
    if array.ndim != 3:
        hint = " (one 2-D mask: wrap it as masks[None])" if array.ndim == 2 else ""
        raise ValueError(f"{name}: expected a 3-D array of shape (M, H, W), got shape {array.shape}{hint}")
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

    A map that is not 2-D, empty, of another shape, or holds fractional, non-finite or negative
    labels is refused (ValueError).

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
    """
    array = to_numpy(labels, name, 2, "(H, W)")
    if array.size == 0:
        raise ValueError(f"{name}: expected a non-empty label map, got shape {array.shape}")
    if image_shape is not None and tuple(array.shape) != tuple(image_shape):
        raise ValueError(f"{name}: expected shape {tuple(image_shape)}, got {tuple(array.shape)}")
    if array.dtype == bool:
        return array.astype(np.int64)
    if array.dtype.kind == "f":
        if not np.all(np.isfinite(array)):
            raise ValueError(f"{name}: expected finite values, found NaN or infinity")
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
    """
    array = to_numpy(image, name, 3, "(H, W, 3)")
    if array.shape[2] != 3 or array.shape[0] == 0 or array.shape[1] == 0:
        raise ValueError(f"{name}: expected shape (H, W, 3) with H, W > 0, got {array.shape}")
    if array.dtype != np.uint8:
        raise ValueError(f"{name}: expected dtype uint8 (0..255), got {array.dtype}")
    return array


def as_depth_image(depth, name: str = "depth") -> np.ndarray:
    """Validate a depth image ``(H, W)`` in millimetres (0 = hole) and return it as float64.

    A depth that is not 2-D, empty, not numeric, or holds NaN, infinity or negative values is
    refused (ValueError).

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
    """
    return _depth_array(depth, name, False, np.float64)


def _depth_array(depth, name: str, metric: bool, dtype) -> np.ndarray:
    """Both depth rules: (H, W), not empty, numeric (16-bit or wider when ``metric``), >= 0, as ``dtype``.

    Non-finite values are holes (0) when ``metric``, refused otherwise.
    """
    array = to_numpy(depth, name)
    if array.ndim != 2:
        raise ValueError(f"{name}: expected a 2-D single-channel (H, W) depth image in millimetres, got shape "
                         f"{array.shape}")
    if 0 in array.shape:
        raise ValueError(f"{name}: expected a non-empty depth image, got shape {array.shape}")
    if array.dtype.kind not in "iuf" or array.dtype.itemsize < 1 + metric:
        wanted = "16-bit integer or floating-point" if metric else "a numeric"
        raise ValueError(f"{name}: expected {wanted} depth in millimetres, got dtype {array.dtype}"
                         + (" (an 8-bit image cannot hold metric depth)" if metric else ""))
    array = array.astype(dtype)
    if metric:
        array[~np.isfinite(array)] = 0.0
    elif not np.isfinite(array).all():
        raise ValueError(f"{name}: expected finite depth in millimetres with 0 for holes, found NaN or infinity "
                         "(replace them with 0 to mark holes)")
    if (array < 0).any():
        raise ValueError(f"{name}: expected depth >= 0 millimetres (0 = hole), found {array.min()}")
    return array


def as_metric_depth(depth, name: str = "depth", dtype=np.float32) -> np.ndarray:
    """The one rule for depth entering a :class:`~zisvfm_lite.scenes.Scene` or ``ZISVFM.segment``.

    Depth is (H, W), in millimetres, 0 = hole. 16-bit (or wider) integers or floats are
    accepted; 8-bit or bool images are refused (an 8-bit picture of depth is a
    visualisation, not a measurement); NaN and infinity are holes (as the UOIS loaders
    read them); negative values and implausible units are refused: a median of the measured
    depths below 20 mm (metres read as millimetres) or above 20 m (a smaller unit), with the
    fix, ``depth_scale``. A frame with no measured pixel passes.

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
    out = _depth_array(depth, name, True, dtype)
    valid = out[out > 0]
    low, high = DEPTH_MEDIAN_RANGE_MM
    # a median below 20 mm is depth in metres read as millimetres, one above 20 m a smaller unit
    median = float(np.median(valid)) if valid.size else low   # a frame with no measured pixel passes
    if median < low:
        raise ValueError(f"{name}: the measured depths have median {median:.3g}, implausible in millimetres (metres?); "
                         "depth must be in millimetres (0 = hole): multiply metres by 1000 (depth * 1000 in memory, "
                         "depth_scale=1000 in load_scene / read_depth)")
    if median > high:
        raise ValueError(f"{name}: the measured depths have median {median:.6g} mm ({median / 1000:.3g} m), "
                         "implausible for a tabletop frame; if the unit is smaller than a millimetre, convert it to "
                         "millimetres (depth_scale=0.1 in load_scene / read_depth for tenths of a millimetre)")
    return out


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
    """
    h, w = int(shape[0]), int(shape[1])
    if min(h, w) < MIN_IMAGE_SIDE:
        raise ValueError(f"{name}: the image is {w}x{h} pixels, below the minimum of {MIN_IMAGE_SIDE} pixels per side "
                         f"the pipeline supports ({MIN_IMAGE_SIDE} to {MAX_TESTED_SIDE} tested); use a larger frame "
                         "(or upscale this one, e.g. with cv2.resize)")
    return h, w


# -------------------- scalars

def check_number(value, name: str, low: float | None = None, high: float | None = None,
                 high_open: bool = False, hint: str = "", low_open: bool = False) -> float:
    """A real number (not a bool, string or None), finite, in ``[low, high]`` (an end excluded when open).

    A wrong type raises TypeError, a value out of range ValueError.

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.
    low, high : float, optional
        The accepted range (None: unbounded on that side).
    high_open : bool, default False
        Exclude ``high`` itself.
    hint : str, default ""
        Appended to the error (e.g. what the setting means).
    low_open : bool, default False
        Exclude ``low`` itself.

    Returns
    -------
    float
        ``value`` as a float.
    """
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    wanted = f"a number in {'(' if low_open else '['}{lo}, {hi}{')' if high_open else ']'}"
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected {wanted}{hint}, got {type(value).__name__} {value!r}")
    number = float(value)
    if (not np.isfinite(number) or (low is not None and (number <= low if low_open else number < low))
            or (high is not None and (number >= high if high_open else number > high))):
        raise ValueError(f"{name}: expected {wanted}{hint}, got {value!r}")
    return number


def check_int(value, name: str, minimum: int = 0, hint: str = "") -> int:
    """A whole number (int or numpy integer, not a bool or float) >= ``minimum``.

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.
    minimum : int, default 0
        The smallest accepted value.
    hint : str, default ""
        Appended to the error (e.g. what the setting means).

    Returns
    -------
    int
        ``value`` as an int.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise TypeError(f"{name}: expected a whole number >= {minimum}{hint}, got {type(value).__name__} {value!r}")
    if value < minimum:
        raise ValueError(f"{name}: expected a whole number >= {minimum}{hint}, got {value!r}")
    return int(value)


def check_bool(value, name: str) -> bool:
    """True or False (numpy bools too); 0/1 or strings such as "false" are refused.

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.

    Returns
    -------
    bool
        ``value`` as a Python bool.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}: expected True or False, got {type(value).__name__} {value!r}")
    return bool(value)


def check_choice(value, name: str, choices) -> str:
    """One of ``choices`` (compared exactly).

    Parameters
    ----------
    value : object
        What was given; must be a str.
    name : str
        The argument's name, used in the error.
    choices : collection of str
        The accepted values.

    Returns
    -------
    str
        ``value`` itself.
    """
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected one of {tuple(choices)}, got {type(value).__name__} {value!r}")
    if value not in choices:
        raise ValueError(f"{name}: expected one of {tuple(choices)}, got {value!r}")
    return value


def check_percentiles(value, name: str) -> tuple[float, float] | None:
    """None, or (low, high) percentiles with 0 <= low < high <= 100 (the depth colouring's range).

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.

    Returns
    -------
    tuple of (float, float) or None
        ``(low, high)`` as floats, or None.
    """
    if value is None:
        return None
    if not isinstance(value, (tuple, list)) or len(value) != 2:
        raise TypeError(f"{name}: expected None or (low, high) percentiles, got {value!r}")
    low, high = (check_number(v, f"{name}[{i}]", 0.0, 100.0) for i, v in enumerate(value))
    if low >= high:
        raise ValueError(f"{name}: expected (low, high) percentiles with 0 <= low < high <= 100 (kit default "
                         f"(1, 99), released code None), got {value!r}")
    return low, high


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


#: Value ranges of SAM's automatic mask generator settings: name -> (low, high); an int low means a whole number.
_AMG_RULES = {"points_per_side": (1, None), "points_per_batch": (1, None), "pred_iou_thresh": (0.0, 1.0),
              "stability_score_thresh": (0.0, 1.0), "stability_score_offset": (0.0, None), "box_nms_thresh": (0.0, 1.0),
              "crop_n_layers": (0, None), "crop_nms_thresh": (0.0, 1.0), "crop_overlap_ratio": (0.0, 1.0),
              "crop_n_points_downscale_factor": (1, None), "min_mask_region_area": (0, None)}


def check_amg_settings(overrides, accepted: dict, ranges: bool = True) -> dict:
    """Validate overrides of SAM's automatic mask generator by name and by value.

    A non-dict or a setting of the wrong type raises TypeError; an unknown setting or one out of
    range ValueError, naming it.

    Parameters
    ----------
    overrides : dict
        The settings to change (``PipelineConfig.amg_settings``).
    accepted : dict
        Every name the generator takes, at the paper's value
        (:data:`~zisvfm_lite.constants.PAPER_AMG_SETTINGS`, or SAM 2.1's); the effective
        settings are these values with ``overrides`` applied.
    ranges : bool, default True
        Also check the numbers' types and ranges (``PipelineConfig`` does; the model classes
        take any number, e.g. a negative ``pred_iou_thresh`` that keeps every mask of a test model).

    Returns
    -------
    dict
        ``overrides`` unchanged.
    """
    if not isinstance(overrides, dict):
        raise TypeError(f"amg_settings: expected a dict of SamAutomaticMaskGenerator settings, got "
                        f"{type(overrides).__name__}")
    unknown = sorted(set(overrides) - set(accepted))
    if unknown:
        near = [difflib.get_close_matches(str(k), list(accepted), n=1) for k in unknown]
        guess = " (did you mean " + ", ".join(repr(n[0]) for n in near if n) + "?)" if any(near) else ""
        raise ValueError(f"amg_settings: unknown setting(s) {unknown}{guess}; SamAutomaticMaskGenerator accepts "
                         f"{sorted(accepted)}")
    settings = dict(accepted, **overrides)
    for key, value in overrides.items():
        name = f"amg_settings.{key}"
        low, high = _AMG_RULES.get(key, (None, None))
        if key == "output_mode" and value != "binary_mask":
            raise ValueError(f"{name}: expected 'binary_mask' (stage 1 needs (H, W) bool masks), got {value!r}")
        if low is None or not ranges or (key == "points_per_side" and value is None):
            continue
        if isinstance(low, int):
            check_int(value, name, low)
        else:  # crop_overlap_ratio is a fraction below 1
            check_number(value, name, low, high, high_open=key == "crop_overlap_ratio")
    _check_point_grids(settings.get("point_grids"), settings)
    return overrides


# -------------------- imports: lazy names and the optional extras


def lazy_getattr(package: str, names: dict[str, str], namespace: dict) -> Callable[[str], object]:
    """A module ``__getattr__`` that imports ``names[name]`` (relative to ``package``) on first use.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    names : dict
        ``{attribute: module}``, the module relative to ``package`` (".models", ".sam").
    namespace : dict
        The package's ``globals()``: a resolved name is stored there, so it is looked up once.

    Returns
    -------
    callable
        ``__getattr__(name)``; an unknown name raises AttributeError as Python's own does.
    """
    def __getattr__(name: str):
        if name not in names:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        namespace[name] = getattr(importlib.import_module(names[name], package), name)
        return namespace[name]

    return __getattr__


#: The kit's optional parts (``[project.optional-dependencies]`` in pyproject.toml): what each adds.
#: The base install runs the method, the stand-ins, the loaders, the metrics and SAM / DINOv2.
EXTRAS = {"lessons": "the notebooks (papermill, JupyterLab, ipywidgets)", "sam2": "SAM 2.1",
          "cluster": "cluster runs (submitit)", "test": "the kit's tests (pytest, nbval, ruff)"}


class MissingExtraError(ImportError):
    """An optional dependency is not installed; the message names the extra and the pip line that adds it."""


def import_extra(module: str, extra: str):
    """Import ``module``, part of the optional ``extra``; a :class:`MissingExtraError` says how to add it.

    Parameters
    ----------
    module : str
        The module to import (e.g. ``"papermill"``).
    extra : str
        The extra that installs it, a key of :data:`EXTRAS`.

    Returns
    -------
    module
        The imported module.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingExtraError(
            f"{module} is not installed: {EXTRAS[extra]} need(s) the kit's [{extra}] extra; add it with "
            f"pip install 'zisvfm-lite[{extra}]' (in a clone: pip install -e '.[{extra}]'), or use ./kit") from exc
