"""The :class:`Scene` type (one RGB-D frame with instance labels) and file loading.

Conventions used everywhere in zisvfm-lite:

* ``rgb``: (H, W, 3) uint8 in RGB order (OpenCV reads BGR; the loaders here convert).
* ``depth``: (H, W) float32 in millimetres, 0 = hole (no measurement). The same rule holds
  wherever depth enters (``Scene``, ``read_depth`` / ``load_scene`` with ``depth_scale``,
  ``ZISVFM.segment``): 8-bit depth is refused, NaN is a hole, and a median outside
  20 mm .. 20 m (e.g. metres read as millimetres) is refused naming ``depth_scale``.
* ``rgb`` files may be 8-bit, or 16-bit PNGs scaled by the bits they use (:func:`read_rgb`).
* ``labels``: (H, W) int32 instance labels, 0 = not an object (background, table, floor,
  furniture), 1..K = one object each; ``None`` when a frame has no ground truth.
* ``intrinsics``: pinhole fx, fy, cx, cy in pixels. When a dataset does not publish them
  the defaults fx = fy = 570, cx = 319.5, cy = 239.5 (an ASUS Xtion / Kinect-class sensor
  at 640x480) are used and ``intrinsics.defaulted`` is True, so a result that depends
  on them can say so.
"""
from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
from PIL import Image

from ..camera import Intrinsics, as_intrinsics, point_map
from ..evaluation import compact_labels
from ..validation import as_label_map, as_metric_depth, as_rgb_image


@dataclass(frozen=True)
class SceneSource:
    """Where a scene came from: the dataset kind and the file (or recipe) it was read from."""

    dataset: str
    path: str

    def __str__(self) -> str:
        return f"{self.dataset}:{self.path}"


@dataclass
class Scene:
    """One RGB-D frame with optional instance labels (see the module docstring for conventions)."""

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray | None = None
    intrinsics: Intrinsics = field(default_factory=Intrinsics.default)
    name: str = "scene"
    source: SceneSource = field(default_factory=lambda: SceneSource("memory", ""))

    def __post_init__(self):
        self.rgb = as_rgb_image(self.rgb, "rgb")
        self.depth = as_metric_depth(self.depth, f"depth of scene {self.name!r}")
        if self.depth.shape != self.shape:
            raise ValueError(f"depth: expected the RGB image size {self.shape}, got {self.depth.shape} ({self.name})")
        if self.labels is not None:
            self.labels = as_label_map(self.labels, "labels", self.shape).astype(np.int32)
        self.intrinsics = as_intrinsics(self.intrinsics)

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W) of the frame."""
        return self.rgb.shape[:2]

    @property
    def object_ids(self) -> np.ndarray:
        """Sorted object labels present in ``labels`` (0 left out); empty when unlabelled."""
        ids = np.zeros(0, np.int32) if self.labels is None else np.unique(self.labels)
        return ids[ids > 0]

    @property
    def num_objects(self) -> int:
        """Number of labelled objects (0 for an unlabelled frame)."""
        return int(self.object_ids.size)

    @property
    def valid_depth(self) -> np.ndarray:
        """(H, W) bool, True where depth was measured."""
        return self.depth > 0

    def object_masks(self) -> np.ndarray:
        """One mask per object id, in ``object_ids`` order.

        Returns
        -------
        numpy.ndarray of bool, shape (K, H, W)
            The object masks; K = 0 for an unlabelled frame.
        """
        labels = np.zeros(self.shape, np.int32) if self.labels is None else self.labels
        return labels[None] == self.object_ids[:, None, None]

    def points(self) -> np.ndarray:
        """Every pixel back-projected through ``intrinsics`` into the camera frame.

        Returns
        -------
        numpy.ndarray of float32, shape (H, W, 3)
            (x, y, z) camera-frame points in millimetres (0 at holes).
        """
        return point_map(self.depth, self.intrinsics).astype(np.float32)

    def __repr__(self) -> str:
        (h, w), holes = self.shape, 100.0 * float(np.mean(self.depth == 0))
        objects = "unlabelled" if self.labels is None else f"{self.num_objects} objects"
        return (f"Scene(name={self.name!r}, {w}x{h}, {objects}, holes={holes:.1f}%, "
                f"source={str(self.source)!r}, intrinsics={'default' if self.intrinsics.defaulted else 'known'})")


# --------------------------------------------------------------------------------------------
# Reading image files
# --------------------------------------------------------------------------------------------

def _require_file(path, what: str) -> Path:
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{what}: expected a file at {path}, but it does not exist")
    return path


def _png_sbit(path: Path) -> int | None:
    """The significant bits of a PNG's sBIT chunk (e.g. 12 for many 16-bit cameras), None without one.

    Written by hand because neither Pillow nor OpenCV reports the chunk; only the chunks
    before the image data are read.
    """
    with open(path, "rb") as handle:
        if handle.read(8) != b"\x89PNG\r\n\x1a\n":
            return None
        while len(head := handle.read(8)) == 8:
            length, kind = struct.unpack(">I4s", head)
            data = handle.read(length + 4)[:length]  # the chunk and its CRC
            if kind == b"sBIT" and data:
                return max(data[:3])
            if kind in (b"IDAT", b"IEND"):
                return None
    return None


def _rgb16_to_uint8(array: np.ndarray, path: Path, bits: int | None) -> np.ndarray:
    """Scale 16-bit RGB to 0..255 by the bits it uses: ``bits`` (given or the PNG's sBIT), else the data's range."""
    if bits is None:
        top = int(array.max(initial=0))
        bits = next(b for b in (10, 12, 14, 16) if top < 2 ** b)
        if bits < 16:
            warnings.warn(f"rgb image {path}: a 16-bit PNG without an sBIT chunk whose values stay below 2**{bits}; "
                          f"read as {bits}-bit data (pass rgb_bits=16 if it is a dark 16-bit image)", stacklevel=3)
    if not (isinstance(bits, (int, np.integer)) and 1 <= bits <= 16):
        raise ValueError(f"rgb_bits: expected the bits per channel of the image (1..16) or None, got {bits!r}")
    scaled = np.floor(array.astype(np.float64) * (255.0 / (2 ** int(bits) - 1)) + 0.5)
    return np.clip(scaled, 0, 255).astype(np.uint8)


def read_rgb(path, bits: int | None = None) -> np.ndarray:
    """Read a colour image as (H, W, 3) uint8 RGB (alpha dropped, palette expanded).

    8-bit images are read as they are. A 16-bit RGB(A) PNG is scaled to 0..255 by the bits
    per channel it really uses: ``bits`` if given, else the file's sBIT chunk, else the
    smallest of 10/12/14/16 bits that holds its values (with a warning), so 12-bit camera
    data is not read almost black.

    Parameters
    ----------
    path : str or pathlib.Path
        The image file.
    bits : int, optional
        The bits per channel (1..16) a 16-bit PNG really uses; None reads the sBIT chunk or
        guesses from the values.

    Returns
    -------
    numpy.ndarray of uint8, shape (H, W, 3)
        The RGB image.

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file cannot be decoded or is not a 3-channel colour image, or ``bits`` is out of range.
    """
    path = _require_file(path, "rgb image")
    array = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)  # palette images expanded, alpha a 4th channel
    if array is None:
        raise ValueError(f"rgb image {path}: could not be decoded by OpenCV")
    if array.ndim != 3 or array.shape[2] not in (3, 4) or array.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"rgb image {path}: expected an 8-bit or 16-bit 3-channel colour image, got shape "
                         f"{array.shape} and dtype {array.dtype}")
    rgb = cv2.cvtColor(array[..., :3], cv2.COLOR_BGR2RGB)
    return rgb if rgb.dtype == np.uint8 else _rgb16_to_uint8(rgb, path, _png_sbit(path) if bits is None else bits)


def read_depth(path, depth_scale: float = 1.0) -> np.ndarray:
    """Read a depth image as (H, W) float32 millimetres (0 = hole).

    Accepted: 16-bit single-channel PNG / TIFF (values in units of ``depth_scale`` mm; 1.0 for
    OCID, OSD, HIOD), floating-point TIFF / EXR, or ``.npy`` (``depth_scale=1000`` for metres).
    8-bit or multi-channel images are refused: an 8-bit "depth" is almost always a
    visualisation, not a measurement. Depth whose median is implausible in millimetres
    (below 20 mm or above 20 m) is refused with the ``depth_scale`` to use.

    Parameters
    ----------
    path : str or pathlib.Path
        The depth file.
    depth_scale : float, default 1.0
        Millimetres per stored unit (> 0; 1000 for depth stored in metres).

    Returns
    -------
    numpy.ndarray of float32, shape (H, W)
        Depth in millimetres, 0 = hole.

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file cannot be decoded, is not single-channel 16-bit / float depth, the depth is
        implausible in millimetres, or ``depth_scale`` is not a number > 0.
    """
    path = _require_file(path, "depth image")
    array = np.load(path) if path.suffix.lower() == ".npy" else cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if array is None:
        raise ValueError(f"depth image {path}: could not be decoded by OpenCV")
    if array.ndim == 3:  # a colourised picture of depth
        raise ValueError(f"depth image {path}: expected one channel of depth (mm), got {array.shape[2]} channels")
    if array.dtype not in (np.uint16, np.int16, np.int32, np.uint32) and array.dtype.kind != "f":
        raise ValueError(f"depth image {path}: expected 16-bit integer or float depth (mm), got {array.dtype}")
    if isinstance(depth_scale, bool) or not isinstance(depth_scale, (int, float, np.number)) \
            or not np.isfinite(depth_scale) or depth_scale <= 0:
        raise ValueError(f"depth_scale: expected millimetres per stored unit (> 0; 1000 for metres), "
                         f"got {depth_scale!r}")
    # scaled before the unit check, which is on millimetres (a scale of 1 changes no value)
    return as_metric_depth(array.astype(np.float32) * np.float32(depth_scale), f"depth image {path}")


def read_label(path) -> np.ndarray:
    """Read an instance index image as (H, W) int32 (palette images give their indices).

    A 3-channel image whose channels are identical is read as its first channel; a colour
    (RGB) label picture is refused because colours are not instance indices.

    Parameters
    ----------
    path : str or pathlib.Path
        The label file (0 = not an object, 1..K = objects).

    Returns
    -------
    numpy.ndarray of int32, shape (H, W)
        The instance indices, as stored (not renumbered).

    Raises
    ------
    FileNotFoundError
        If there is no file at ``path``.
    ValueError
        If the file cannot be decoded, is a colour picture, or holds non-integer or negative values.
    """
    path = _require_file(path, "label image")
    try:
        with Image.open(path) as image:
            array = np.array(image)  # mode 'P' gives palette indices, 'I;16' gives uint16
    except OSError as exc:
        raise ValueError(f"label image {path}: could not be decoded ({exc})") from exc
    if array.ndim == 3 and array.shape[2] >= 3 and (array[..., :3] == array[..., :1]).all():
        array = array[..., 0]  # a grey picture of the indices
    if array.ndim != 2:
        raise ValueError(f"label image {path}: expected a single-channel index image (0 = not an object, 1..K = "
                         f"objects), got a colour image of shape {array.shape}; convert colour masks to indices first")
    return as_label_map(array, f"label image {path}").astype(np.int32)  # whole, non-negative indices


def relabel_consecutive(labels: np.ndarray) -> np.ndarray:
    """Renumber object labels to 1..K in increasing order of the old label, 0 kept as 0.

    Parameters
    ----------
    labels : numpy.ndarray of int, shape (H, W)
        Instance labels of non-negative integers.

    Returns
    -------
    numpy.ndarray of int32, shape (H, W)
        The renumbered labels.
    """
    return compact_labels(np.asarray(labels).astype(np.int64, copy=False))[0]


def _sized_as(rgb: np.ndarray, rgb_path: Path, array: np.ndarray, what: str) -> np.ndarray:
    """``array`` when it has the RGB image's size; a ValueError naming both files otherwise."""
    if array.shape[:2] != rgb.shape[:2]:
        raise ValueError(f"{what}: expected the size of the RGB image {rgb_path} ({rgb.shape[1]}x{rgb.shape[0]}), "
                         f"got {array.shape[1]}x{array.shape[0]}")
    return array


def load_scene(rgb_path, depth_path, label_path=None, *, name: str | None = None, dataset: str = "file",
               intrinsics=None, depth_scale: float = 1.0, label_transform=None, rgb_bits: int | None = None) -> Scene:
    """Load one RGB-D frame (and its instance labels) from image files.

    Parameters
    ----------
    rgb_path : str or pathlib.Path
        8-bit or 16-bit colour image (read as RGB, not OpenCV's BGR; 16-bit scaled to
        0..255 by ``rgb_bits`` / the PNG's sBIT, see :func:`read_rgb`).
    depth_path : str or pathlib.Path
        16-bit PNG in millimetres (0 = hole), float TIFF/EXR, or .npy; multiplied by
        ``depth_scale`` to get millimetres. Depth whose median is implausible in millimetres
        is refused, naming ``depth_scale``.
    label_path : str or pathlib.Path, optional
        Index image (0 = not an object, 1..K objects, any integer depth). Labels are always
        renumbered to consecutive 1..K.
    name : str, optional
        The scene's name; default the RGB file's stem without a trailing ``_rgb``.
    dataset : str, default 'file'
        The dataset kind recorded in ``Scene.source``.
    intrinsics : Intrinsics, dict, sequence of 4 float or array_like of shape (3, 3), optional
        ``Intrinsics``, dict, (fx, fy, cx, cy) or 3x3 K; when omitted the defaults
        (fx = fy = 570, cx = 319.5, cy = 239.5) are used and marked ``defaulted``.
    depth_scale : float, default 1.0
        Millimetres per stored depth unit (1000 for depth stored in metres).
    label_transform : callable, optional
        ``f(raw_labels) -> labels`` applied before renumbering (the dataset readers pass their
        protocol's background/table handling here).
    rgb_bits : int, optional
        The bits per channel of a 16-bit RGB image (see :func:`read_rgb`).

    Returns
    -------
    Scene
        The frame, with ``labels`` None when ``label_path`` is None.

    Raises
    ------
    FileNotFoundError
        For a missing file.
    ValueError
        Naming the file, for a wrong format or an RGB / depth / label size mismatch.
    """
    rgb_path = Path(rgb_path)
    rgb = read_rgb(rgb_path, rgb_bits)
    depth = _sized_as(rgb, rgb_path, read_depth(depth_path, depth_scale), f"depth image {depth_path}")
    labels = None
    if label_path is not None:
        labels = _sized_as(rgb, rgb_path, read_label(label_path), f"label image {label_path}")
        labels = relabel_consecutive(labels if label_transform is None else label_transform(labels))
    return Scene(rgb=rgb, depth=depth, labels=labels, intrinsics=as_intrinsics(intrinsics),
                 name=rgb_path.stem.removesuffix("_rgb") if name is None else name,
                 source=SceneSource(dataset, str(rgb_path)))


def save_scene(scene: Scene, folder, name: str | None = None) -> dict[str, Path]:
    """Write a scene as ``<name>_rgb.png``, ``<name>_depth.png`` (uint16 mm), ``<name>_label.png``.

    Depth is rounded to whole millimetres; labels are written as 8-bit when K < 256, else
    16-bit. This is the layout :class:`~zisvfm_lite.scenes.datasets.FolderDataset` reads.

    Parameters
    ----------
    scene : Scene
        The scene to write; the label file is written only when it has labels.
    folder : str or pathlib.Path
        The folder (created when missing).
    name : str, optional
        The file name prefix; default ``scene.name``.

    Returns
    -------
    dict of str to pathlib.Path
        The written files under ``"rgb"``, ``"depth"`` and (with labels) ``"label"``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    name = name or scene.name
    paths = {"rgb": folder / f"{name}_rgb.png", "depth": folder / f"{name}_depth.png"}
    _imwrite(paths["rgb"], cv2.cvtColor(scene.rgb, cv2.COLOR_RGB2BGR))
    _imwrite(paths["depth"], np.clip(np.floor(scene.depth.astype(np.float64) + 0.5), 0, 65535).astype(np.uint16))
    if scene.labels is not None:
        paths["label"] = folder / f"{name}_label.png"
        _imwrite(paths["label"], scene.labels.astype(np.uint8 if scene.labels.max(initial=0) < 256 else np.uint16))
    return paths


def _imwrite(path: Path, array: np.ndarray) -> None:
    if not cv2.imwrite(str(path), array, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise OSError(f"could not write {path}")
