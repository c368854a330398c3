"""The camera: pinhole intrinsics, every way a user can give them, and back-projection.

``intrinsics`` are fx, fy, cx, cy in pixels (u = column, v = row, pixel centres at integers).
When a dataset does not publish them the defaults fx = fy = 570, cx = 319.5, cy = 239.5 (an
ASUS Xtion / Kinect-class sensor at 640x480) are used and marked ``defaulted``. Everything that
leaves the kit for a robot refuses such intrinsics unless the caller says the defaults fit
(:func:`require_intrinsics`): a grasp in a wrong camera frame is dangerous.

The camera frame is OpenCV's (and Contact-GraspNet's): x to the right in the image, y down,
z forward along the optical axis, origin at the camera centre.
"""
from __future__ import annotations

import json
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .constants import DEFAULT_CX, DEFAULT_CY, DEFAULT_FX, DEFAULT_FY
from .validation import as_depth_image

#: How the kit's default intrinsics read in messages.
DEFAULTS_TEXT = ((f"fx = fy = {DEFAULT_FX:g}" if DEFAULT_FX == DEFAULT_FY
                  else f"fx = {DEFAULT_FX:g}, fy = {DEFAULT_FY:g}") + f", cx = {DEFAULT_CX:g}, cy = {DEFAULT_CY:g}")
#: Millimetres (the kit's depth unit) per metre (the robot's unit).
MM_PER_M = 1000.0
_EXPECTED = "an Intrinsics, a dict with fx, fy, cx, cy, 4 numbers (fx, fy, cx, cy), a 3x3 matrix K or None"


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole camera intrinsics in pixels; ``defaulted`` records that they were not known."""

    fx: float = DEFAULT_FX
    fy: float = DEFAULT_FY
    cx: float = DEFAULT_CX
    cy: float = DEFAULT_CY
    defaulted: bool = False

    def __post_init__(self):
        for name, what in (("fx", "a focal length > 0 in pixels"), ("fy", "a focal length > 0 in pixels"),
                           ("cx", "a finite principal point"), ("cy", "a finite principal point")):
            value = getattr(self, name)
            if not np.isfinite(value) or (name in ("fx", "fy") and value <= 0):
                raise ValueError(f"intrinsics.{name}: expected {what}, got {value!r}")

    @classmethod
    def default(cls) -> "Intrinsics":
        """The defaults (fx = fy = 570, cx = 319.5, cy = 239.5), marked as defaulted.

        Returns
        -------
        Intrinsics
            The kit's default camera (:mod:`zisvfm_lite.constants`) with ``defaulted=True``.
        """
        return cls(defaulted=True)

    @property
    def matrix(self) -> np.ndarray:
        """The 3x3 camera matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def scaled(self, sx: float, sy: float) -> "Intrinsics":
        """Intrinsics for the image resized by (sx, sy) (pixel centres kept aligned).

        Parameters
        ----------
        sx : float
            The horizontal scale factor (new width / old width).
        sy : float
            The vertical scale factor (new height / old height).

        Returns
        -------
        Intrinsics
            The scaled camera; ``defaulted`` is kept.
        """
        return Intrinsics(self.fx * sx, self.fy * sy, (self.cx + 0.5) * sx - 0.5, (self.cy + 0.5) * sy - 0.5,
                          self.defaulted)


def intrinsics_from_matrix(K, defaulted: bool = False) -> Intrinsics:
    """A pinhole 3x3 camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]`` as :class:`Intrinsics`.

    Parameters
    ----------
    K : array-like, shape (3, 3)
        The camera matrix; skew must be 0 and the last row (0, 0, 1).
    defaulted : bool
        Mark the result as not this camera's own.

    Returns
    -------
    Intrinsics
        The camera of ``K``.
    """
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected a 3x3 camera matrix, got shape {K.shape}")
    if not np.allclose(K[2], (0.0, 0.0, 1.0)) or K[0, 1] != 0 or K[1, 0] != 0:
        raise ValueError(f"K: expected a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] without skew, got "
                         f"{K.tolist()}")
    return Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), defaulted)


def as_intrinsics(value, shape: tuple[int, int] | None = None) -> Intrinsics:
    """Any accepted form of a camera as :class:`Intrinsics`: the one conversion of the kit.

    Parameters
    ----------
    value : Intrinsics, dict, sequence of 4 float, array_like of shape (3, 3) or None
        ``Intrinsics``, ``{"fx": .., "fy": .., "cx": .., "cy": ..}``, (fx, fy, cx, cy) or a
        pinhole K. None gives the kit's defaults, marked ``defaulted``.
    shape : tuple of int, optional
        The image's (H, W): defaults are then scaled from 640x480 to it.

    Returns
    -------
    Intrinsics
        The camera.

    Raises
    ------
    TypeError
        If ``value`` is text or not numbers.
    ValueError
        If it has the wrong number of values or a focal length <= 0.
    """
    if value is None:
        camera = Intrinsics.default()
        return camera if shape is None else camera.scaled(shape[1] / 640.0, shape[0] / 480.0)
    if isinstance(value, Intrinsics):
        return value
    if isinstance(value, dict):
        if set(value) - {"fx", "fy", "cx", "cy", "defaulted"} or not {"fx", "fy", "cx", "cy"} <= set(value):
            raise ValueError(f"intrinsics: expected a dict with the keys fx, fy, cx, cy, got {sorted(value)}")
        return Intrinsics(**value)
    try:
        if isinstance(value, (str, bytes)):
            raise TypeError(value)
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"intrinsics: expected {_EXPECTED}, got {value!r}") from None
    if array.shape == (3, 3):
        return intrinsics_from_matrix(array)
    if array.shape == (4,):
        return Intrinsics(*(float(v) for v in array))
    raise ValueError(f"intrinsics: expected {_EXPECTED}, got shape {array.shape}: {value!r}")


def intrinsics_problem(intrinsics, allow_default: bool = False, image_shape=None) -> str | None:
    """Why ``intrinsics`` must not be used for a robot, or None when they may.

    Parameters
    ----------
    intrinsics : Intrinsics or None
        The frame's camera (``Scene.intrinsics``).
    allow_default : bool
        Accept intrinsics marked ``defaulted`` (the caller vouches for them).
    image_shape : tuple of int, optional
        The frame's (H, W): the principal point of intrinsics not ``defaulted`` must lie in the image.

    Returns
    -------
    str or None
        A sentence naming the problem and the way out, or None.
    """
    if intrinsics is None:
        return ("intrinsics: missing; the camera matrix K is needed to put points and grasps in the camera frame "
                "(give --K fx,fy,cx,cy or a file)")
    if not isinstance(intrinsics, Intrinsics):
        return f"intrinsics: expected a zisvfm_lite.Intrinsics, got {type(intrinsics).__name__}"
    if intrinsics.defaulted and not allow_default:
        return (f"intrinsics: these are the kit's defaults ({DEFAULTS_TEXT}), not this "
                "camera's; grasp poses in a wrong camera frame are dangerous. Give the real K (--K fx,fy,cx,cy "
                "or a file), or pass --assume-default-intrinsics (allow_default_intrinsics=True) if you know "
                "the defaults fit")
    if image_shape is not None and not intrinsics.defaulted:  # the defaults are vouched for (allow_default)
        h, w = image_shape[:2]
        if not (0 <= intrinsics.cx <= w and 0 <= intrinsics.cy <= h):
            return (f"intrinsics: the principal point (cx, cy) = ({intrinsics.cx:g}, {intrinsics.cy:g}) lies outside "
                    f"the {w}x{h} image; give K in pixels of this image, in the order fx,fy,cx,cy (--K), or the "
                    "intrinsics of the resolution the frame was taken at")
    return None


def require_intrinsics(intrinsics, allow_default: bool = False, image_shape=None) -> Intrinsics:
    """Return ``intrinsics`` if :func:`intrinsics_problem` finds none; raise ValueError otherwise.

    Parameters
    ----------
    intrinsics : Intrinsics or None
        The frame's camera.
    allow_default : bool
        Accept intrinsics marked ``defaulted``.
    image_shape : tuple of int, optional
        The frame's (H, W), for the principal point.

    Returns
    -------
    Intrinsics
        The same object.
    """
    problem = intrinsics_problem(intrinsics, allow_default, image_shape)
    if problem is not None:
        raise ValueError(problem)
    return intrinsics


def _from_numbers(values, where: str) -> Intrinsics:
    try:
        values = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected numbers fx,fy,cx,cy or a 3x3 K, got {values!r}") from None
    if values.shape not in ((4,), (9,), (3, 3)):
        raise ValueError(f"{where}: expected 4 numbers fx,fy,cx,cy, the 9 numbers of K or a 3x3 K, got "
                         f"{values.size} number(s) of shape {values.shape}")
    try:
        return as_intrinsics(values.reshape(3, 3) if values.size == 9 else values)
    except ValueError as exc:  # a focal length <= 0, skew, ...: name where the numbers came from
        raise ValueError(f"{where}: {exc}") from None


def _from_json(data, where: str) -> Intrinsics:
    if isinstance(data, dict):
        data = data["camera"] if isinstance(data.get("camera"), dict) else data  # the bundled scenes.json layout
        data = [data[k] for k in ("fx", "fy", "cx", "cy")] if {"fx", "fy", "cx", "cy"} <= set(data) else data.get("K")
    if not isinstance(data, list):
        raise ValueError(f"{where}: expected JSON with fx, fy, cx, cy, or with K (3x3), or a list of numbers")
    return _from_numbers(data, where)


def parse_intrinsics(text: str) -> Intrinsics:
    """Intrinsics from the command line: ``"fx,fy,cx,cy"``, 9 numbers of K, or a file.

    Parameters
    ----------
    text : str
        ``"570,570,319.5,239.5"`` (commas or spaces; brackets allowed, so Contact-GraspNet's
        ``"[fx, 0, cx, 0, fy, cy, 0, 0, 1]"`` works too), or the path of a ``.json`` file
        (``{"fx":..,"fy":..,"cx":..,"cy":..}``, ``{"K": [[...]]}`` or a ``scenes.json`` with
        ``camera``), a ``.npy`` file (4 values or 3x3) or a text file of 4 or 9 numbers.

    Returns
    -------
    Intrinsics
        Not marked ``defaulted``: the user gave them.
    """
    text = str(text).strip()
    path = Path(text).expanduser()
    where = "--K"
    if path.is_file():
        where = f"--K file {path}"
        if path.suffix.lower() == ".json":
            try:
                return _from_json(json.loads(path.read_text()), where)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{where}: not valid JSON ({exc})") from exc
        if path.suffix.lower() == ".npy":
            return _from_numbers(np.load(path, allow_pickle=False), where)
        text = path.read_text()
    elif re.search(r"[/\\]|\.(json|npy|txt)$", text):
        raise FileNotFoundError(f"--K: {text!r} looks like a file name, but there is no such file")
    return _from_numbers([t for t in re.split(r"[\s,;\[\]()]+", text) if t], where)   # numbers as text


def _pinhole(u, v, z, k: Intrinsics) -> np.ndarray:
    """X = (u - cx) z / fx, Y = (v - cy) z / fy, Z = z, stacked on a last axis of 3."""
    return np.stack([(u - k.cx) * z / k.fx, (v - k.cy) * z / k.fy, z], axis=-1)


def point_map(depth, intrinsics) -> np.ndarray:
    """Every pixel back-projected: the organised point map (H, W, 3) in the depth's unit.

    Parameters
    ----------
    depth : array_like, shape (H, W)
        Depth (millimetres in the kit), 0 = hole.
    intrinsics : Intrinsics or any form :func:`as_intrinsics` accepts
        The camera.

    Returns
    -------
    numpy.ndarray of float64, shape (H, W, 3)
        (x, y, z) camera-frame points (0 at holes).
    """
    depth = np.asarray(depth, dtype=np.float64)
    rows, cols = np.indices(depth.shape)
    return _pinhole(cols, rows, depth, as_intrinsics(intrinsics))


def backproject(depth_mm, intrinsics, mask=None) -> tuple[np.ndarray, np.ndarray]:
    """The measured pixels as camera-frame points in metres: X = (u - cx) Z / fx, Y = (v - cy) Z / fy.

    Parameters
    ----------
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole (holes give no point).
    intrinsics : Intrinsics
        The camera (pixel units; u = column, v = row, pixel centres at integers).
    mask : array-like of bool, shape (H, W), optional
        Only these pixels.

    Returns
    -------
    points : ndarray, shape (N, 3), float64
        Camera-frame points in metres, in row-major pixel order.
    pixels : ndarray, shape (N, 2), int64
        The (row, column) of each point.
    """
    depth = as_depth_image(depth_mm, "depth_mm")
    keep = depth > 0
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise ValueError(f"mask: expected the depth image's shape {depth.shape}, got {mask.shape}")
        keep &= mask
    rows, cols = np.nonzero(keep)
    points = _pinhole(cols, rows, depth[rows, cols] / MM_PER_M, as_intrinsics(intrinsics))
    return points, np.stack([rows, cols], axis=1).astype(np.int64)
