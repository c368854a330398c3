"""Contact-GraspNet's input file (Sec. IV-G: the masks go to Contact-GraspNet for grasp poses).

Contact-GraspNet (Sundermeyer et al., ICRA 2021; github.com/NVlabs/contact_graspnet) reads
``inference.py --np_path FILE.npy`` with ``np.load(FILE, allow_pickle=True).item()``: a dict
with

* ``depth``  (H, W) float, **metres**, 0 = no measurement;
* ``K``      (3, 3) camera matrix;
* ``segmap`` (H, W) int, 0 = background, 1..K = objects (``--local_regions`` /
  ``--filter_grasps`` crop and filter per object);
* ``rgb``    (H, W, 3) uint8, optional, used for display only. Its loader converts it with
  ``cv2.cvtColor(rgb, cv2.COLOR_BGR2RGB)``, i.e. it expects OpenCV's **BGR** channel order,
  so that is what is written by default (``rgb_order="rgb"`` writes the kit's RGB order for
  other readers).

Nothing else goes into the ``.npy`` (other readers unpack it too); where the masks came from
(stand-in or foundation models, which intrinsics) goes into a JSON file beside it.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..camera import MM_PER_M, require_intrinsics
from ..scenes.scene import relabel_consecutive
from ..validation import as_depth_image, as_label_map, as_rgb_image

GRASPNET_KEYS = ("rgb", "depth", "K", "segmap")
RGB_ORDERS = ("bgr", "rgb")
#: A depth image whose largest value is below this many millimetres was almost surely given in metres.
MIN_PLAUSIBLE_MAX_DEPTH_MM = 20.0


def depth_mm_to_m(depth_mm) -> np.ndarray:
    """Millimetres (kit) to metres (robot), float32; holes stay 0.

    Parameters
    ----------
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole.

    Returns
    -------
    ndarray, shape (H, W), float32
    """
    depth = as_depth_image(depth_mm, "depth_mm")
    valid = depth[depth > 0]
    if valid.size and valid.max() < MIN_PLAUSIBLE_MAX_DEPTH_MM:
        raise ValueError(f"depth_mm: expected millimetres, but the farthest point is {valid.max():.3g}; this looks "
                         "like depth in metres already (multiply by 1000 first)")
    return (depth / MM_PER_M).astype(np.float32)


def contact_graspnet_input(rgb, depth_mm, intrinsics, labels, rgb_order: str = "bgr",
                           allow_default_intrinsics: bool = False) -> dict:
    """The dict Contact-GraspNet's ``inference.py --np_path`` loads.

    Parameters
    ----------
    rgb : array-like, shape (H, W, 3) uint8
        The colour image in the kit's RGB order.
    depth_mm : array-like, shape (H, W)
        Depth in millimetres, 0 = hole (written as metres).
    intrinsics : Intrinsics
        The frame's camera; refused when missing or marked ``defaulted`` unless
        ``allow_default_intrinsics``.
    labels : array-like, shape (H, W)
        Instance labels (0 = not an object); renumbered to 1..K.
    rgb_order : {"bgr", "rgb"}
        Channel order written under ``rgb`` ("bgr": what Contact-GraspNet's loader expects).
    allow_default_intrinsics : bool
        Accept the kit's default intrinsics.

    Returns
    -------
    dict
        ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres, ``K`` (3, 3) float64,
        ``segmap`` (H, W) int32.
    """
    if rgb_order not in RGB_ORDERS:
        raise ValueError(f"rgb_order: expected one of {RGB_ORDERS}, got {rgb_order!r}")
    rgb = as_rgb_image(rgb, "rgb")
    require_intrinsics(intrinsics, allow_default_intrinsics, rgb.shape)  # the principal point in the image
    depth = depth_mm_to_m(depth_mm)
    segmap = relabel_consecutive(as_label_map(labels, "labels"))
    if depth.shape != rgb.shape[:2] or segmap.shape != rgb.shape[:2]:
        raise ValueError(f"depth_mm / labels: expected the RGB image's size {rgb.shape[:2]}, got {depth.shape} and "
                         f"{segmap.shape}")
    colour = np.ascontiguousarray(rgb[..., ::-1] if rgb_order == "bgr" else rgb)
    return {"rgb": colour, "depth": depth, "K": np.asarray(intrinsics.matrix, np.float64), "segmap": segmap}


def save_contact_graspnet_input(path, data: dict, provenance: dict | None = None) -> Path:
    """Write the dict as a pickled 0-d ``.npy`` (``np.save``), and ``provenance`` as JSON beside it.

    Parameters
    ----------
    path : str or Path
        Must end in ``.npy`` (``np.save`` would append it otherwise, and Contact-GraspNet picks
        its loader by the extension).
    data : dict
        From :func:`contact_graspnet_input`.
    provenance : dict, optional
        Written to ``<path without .npy>.json`` (scene, masks' source, intrinsics, units).

    Returns
    -------
    Path
        The ``.npy`` written.
    """
    path = Path(path)
    if path.suffix != ".npy":
        raise ValueError(f"path: expected a file name ending in .npy (Contact-GraspNet's --np_path), got {path.name!r}")
    check_graspnet_dict(data)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, {k: data[k] for k in GRASPNET_KEYS}, allow_pickle=True)
    if provenance is not None:
        path.with_suffix(".json").write_text(json.dumps(provenance, indent=1, sort_keys=True) + "\n")
    return path


def load_contact_graspnet_input(path) -> dict:
    """Read a file as Contact-GraspNet does (``np.load(path, allow_pickle=True).item()``), checked.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
        ``rgb``, ``depth``, ``K``, ``segmap`` as stored.
    """
    data = np.load(Path(path), allow_pickle=True)
    if data.shape != ():
        raise ValueError(f"{path}: expected a pickled dict (a 0-d object array), got an array of shape {data.shape}")
    data = data.item()
    check_graspnet_dict(data)
    return data


def check_graspnet_dict(data) -> None:
    """ValueError unless ``data`` has Contact-GraspNet's keys with consistent shapes and dtypes.

    Parameters
    ----------
    data : dict
        The dict to check: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float metres,
        ``segmap`` (H, W) integers and ``K`` 3x3.

    Raises
    ------
    TypeError
        If ``data`` is not a dict.
    ValueError
        If a key is missing or a shape or dtype is wrong; the message lists every problem.
    """
    if not isinstance(data, dict):
        raise TypeError(f"data: expected a dict with keys {GRASPNET_KEYS}, got {type(data).__name__}")
    if not set(GRASPNET_KEYS) <= set(data):
        raise ValueError(f"data: expected a dict with keys {GRASPNET_KEYS}, got {sorted(data)}")
    shape = np.shape(data["depth"])
    problems = []
    if len(shape) != 2 or np.asarray(data["depth"]).dtype.kind != "f":
        problems.append(f"depth: expected (H, W) float metres, got {np.shape(data['depth'])}")
    if np.shape(data["rgb"]) != tuple(shape) + (3,) or np.asarray(data["rgb"]).dtype != np.uint8:
        problems.append(f"rgb: expected {tuple(shape) + (3,)} uint8, got {np.shape(data['rgb'])} "
                        f"{np.asarray(data['rgb']).dtype}")
    if np.shape(data["segmap"]) != shape or np.asarray(data["segmap"]).dtype.kind not in "iu":
        problems.append(f"segmap: expected {shape} integers, got {np.shape(data['segmap'])}")
    if np.shape(data["K"]) != (3, 3):
        problems.append(f"K: expected 3x3, got {np.shape(data['K'])}")
    if problems:
        raise ValueError("; ".join(problems))
