"""Scalars: the settings of PipelineConfig and of the SAM generator."""
from __future__ import annotations

import numpy as np


def check_probability(value, name: str, low: float = 0.0, high: float = 1.0) -> float:
    """A number in ``[low, high]``, by default a share in [0, 1] (:func:`check_number`'s rules).

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.
    low, high : float, default 0.0 and 1.0
        The accepted closed range.

    Returns
    -------
    float
        ``value`` as a float.
    """
    return check_number(value, name, low, high)


def check_positive_int(value, name: str, minimum: int = 1) -> int:
    """A whole number >= ``minimum``, by default >= 1 (:func:`check_int`'s rules).

    Parameters
    ----------
    value : object
        What was given.
    name : str
        The argument's name, used in the error.
    minimum : int, default 1
        The smallest accepted value.

    Returns
    -------
    int
        ``value`` as an int.
    """
    return check_int(value, name, minimum)


def check_number(value, name: str, low: float | None = None, high: float | None = None,
                 high_open: bool = False, hint: str = "", low_open: bool = False) -> float:
    """A real number (not a bool, string or None), finite, in ``[low, high]`` (an end excluded when open).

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

    Raises
    ------
    TypeError
        If ``value`` is not a real number.
    ValueError
        If ``value`` is not finite or lies outside the range.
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

    Raises
    ------
    TypeError
        If ``value`` is not an integer.
    ValueError
        If ``value`` is below ``minimum``.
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

    Raises
    ------
    TypeError
        If ``value`` is not a bool.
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

    Raises
    ------
    TypeError
        If ``value`` is not a str.
    ValueError
        If ``value`` is not in ``choices``.
    """
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected one of {tuple(choices)}, got {type(value).__name__} {value!r}")
    if value not in choices:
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


def check_amg_settings(overrides, accepted: dict, ranges: bool = True) -> dict:
    """Validate overrides of SAM's automatic mask generator by name and by value.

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

    Raises
    ------
    TypeError
        If ``overrides`` is not a dict, or a setting has the wrong type.
    ValueError
        If a setting is unknown or out of range (the error names the setting).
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
        if (key == "points_per_side" and value is None) or (kind is not None and not ranges):
            continue
        if kind == "int":
            check_int(value, name, low)
        elif kind in ("unit", "number", "fraction"):
            check_number(value, name, low, high, high_open=kind == "fraction")
        elif key == "output_mode" and value != "binary_mask":
            raise ValueError(f"{name}: expected 'binary_mask' (stage 1 needs (H, W) bool masks), got {value!r}")
    _check_point_grids(settings.get("point_grids"), settings)
    return overrides
