"""The camera for robot outputs: checked intrinsics and the ways a user can give them.

A grasp pose is computed in the camera frame from the back-projected depth, so wrong
intrinsics put every grasp in the wrong place. The bundled scenes know their camera; the
public datasets do not publish theirs, and their readers fall back to the defaults
(fx = fy = 570, cx = 319.5, cy = 239.5) marked ``defaulted``. Everything in
:mod:`zisvfm_lite.robot` that leaves the kit for a robot refuses such intrinsics unless the
caller says explicitly that the defaults are good enough.
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np

from ..constants import DEFAULT_CX, DEFAULT_CY, DEFAULT_FX, DEFAULT_FY
from ..scenes.scene import Intrinsics

#: How the kit's default intrinsics read in messages.
DEFAULTS_TEXT = ((f"fx = fy = {DEFAULT_FX:g}" if DEFAULT_FX == DEFAULT_FY
                  else f"fx = {DEFAULT_FX:g}, fy = {DEFAULT_FY:g}") + f", cx = {DEFAULT_CX:g}, cy = {DEFAULT_CY:g}")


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
        return f"intrinsics: expected a zisvfm_lite.scenes.Intrinsics, got {type(intrinsics).__name__}"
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
    """
    K = np.asarray(K, dtype=float)
    if K.shape != (3, 3):
        raise ValueError(f"K: expected a 3x3 camera matrix, got shape {K.shape}")
    if not np.allclose(K[2], (0.0, 0.0, 1.0)) or K[0, 1] != 0 or K[1, 0] != 0:
        raise ValueError(f"K: expected a pinhole matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] without skew, got "
                         f"{K.tolist()}")
    return Intrinsics(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]), defaulted)


def _from_numbers(values, where: str) -> Intrinsics:
    try:
        values = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: expected numbers fx,fy,cx,cy or a 3x3 K, got {values!r}") from None
    if values.shape not in ((4,), (9,), (3, 3)):
        raise ValueError(f"{where}: expected 4 numbers fx,fy,cx,cy, the 9 numbers of K or a 3x3 K, got "
                         f"{values.size} number(s) of shape {values.shape}")
    try:
        if values.size == 4:
            return Intrinsics(*(float(v) for v in values))
        return intrinsics_from_matrix(values.reshape(3, 3))
    except ValueError as exc:  # a focal length <= 0, skew, ...: name where the numbers came from
        raise ValueError(f"{where}: {exc}") from None


def _from_json(data, where: str) -> Intrinsics:
    if isinstance(data, dict) and isinstance(data.get("camera"), dict):  # the bundled scenes.json layout
        data = data["camera"]
    if isinstance(data, dict) and {"fx", "fy", "cx", "cy"} <= set(data):
        return Intrinsics(float(data["fx"]), float(data["fy"]), float(data["cx"]), float(data["cy"]))
    if isinstance(data, dict) and "K" in data:
        return _from_numbers(data["K"], where)
    if isinstance(data, list):
        return _from_numbers(data, where)
    raise ValueError(f"{where}: expected JSON with fx, fy, cx, cy, or with K (3x3), or a list of numbers")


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
    if path.is_file():
        where = f"--K file {path}"
        if path.suffix.lower() == ".json":
            try:
                return _from_json(json.loads(path.read_text()), where)
            except json.JSONDecodeError as exc:
                raise ValueError(f"{where}: not valid JSON ({exc})") from exc
        if path.suffix.lower() == ".npy":
            return _from_numbers(np.load(path, allow_pickle=False), where)
        text, where = path.read_text(), where
    else:
        where = "--K"
        if re.search(r"[/\\]|\.(json|npy|txt)$", text):
            raise FileNotFoundError(f"--K: {text!r} looks like a file name, but there is no such file")
    tokens = [t for t in re.split(r"[\s,;\[\]()]+", text) if t]
    try:
        numbers = [float(t) for t in tokens]
    except ValueError:
        raise ValueError(f"{where}: expected numbers fx,fy,cx,cy (or a 3x3 K), got {text!r}") from None
    return _from_numbers(numbers, where)
