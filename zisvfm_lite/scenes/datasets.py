"""Readers for OCID, OSD, HIOD and plain folders of ``*_rgb.png`` / ``*_depth.png`` / ``*_label.png``,
and the choice of the scenes a lesson works on (:func:`load_scenes`, :func:`pick_scene`).

Every reader walks a dataset root laid out as its authors publish it, lists the frames
once in a stable (sorted) order and then gives ``len(reader)``, ``reader[i]`` (a
:class:`~zisvfm_lite.scenes.scene.Scene`) and ``reader.frame_id(i)`` (a stable string such as
``ARID20/table/top/seq05/result_2018-08-20-14-36-02``), so a long evaluation can be sharded
by index and resumed by frame id.

Label handling follows the UOIS evaluation code that the ZISVFM authors say they used
(their README: "The code used to evaluate model performance in this project is from
UOAIS", github.com/gist-ailab/uoais, ``eval/eval_utils.py``):

* OCID: label 0 is unlabelled background and label 1 the floor; in the sequences recorded
  on a table (path component ``table``) label 2 is the table. UOAIS removes
  ``BG_LABELS = {"floor": [0, 1], "table": [0, 1, 2]}`` chosen by the ``floor`` / ``table``
  folder of the frame. UCN (NVlabs/UnseenObjectClustering, ``lib/datasets/ocid_object.py``)
  does the same: ``labels[labels == 1] = 0`` always and ``labels[labels == 2] = 0`` when
  ``'table'`` is in the file name, then renumbers the remaining labels consecutively.
  Here the ``table`` test looks only at the path *below the dataset root* (UCN tests the
  whole path string, so a root such as ``/data/tables/OCID`` would trigger it), and a
  frame under neither a ``floor`` nor a ``table`` folder is treated as ``floor`` (only
  label 1 removed), which is what UCN does for it.
* OSD: ``annotation/`` holds 0 = background and 1..K objects, and both UCN
  (``lib/datasets/osd_object.py``, ``process_label``) and UOAIS (``eval_visible_on_OSD``:
  only ``BACKGROUND_LABEL = 0`` is excluded) treat every non-zero label as an object; there
  is no table label to remove. Depth is read from ``disparity/``, which despite its name
  holds 16-bit depth in millimetres (UOAIS reads it as millimetres).
* HIOD and folders (the layout of the shared samples and of the bundled ``data/``): labels
  are already 0 = not an object, 1..K objects.

All readers renumber object labels to consecutive 1..K with 0 kept as 0 (UCN's
``process_label`` maps the sorted unique labels to 0..K-1, which is the same whenever 0
occurs, and would turn the first object into background when it does not).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from ..camera import Intrinsics, as_intrinsics, parse_intrinsics
from ..constants import DATA_DIR_ENV, PAPER_FRAME_COUNTS, data_dir, shared_samples_dir
from .scene import Scene, load_scene

#: The repository's ``data/`` folder (bundled synthetic scenes): ``$ZISVFM_DATA_DIR``, see :mod:`zisvfm_lite.constants`.
BUNDLED_DIR = data_dir()
#: The real sample scenes beside the repository (``../shared/samples``, or ``$ZISVFM_SHARED_SAMPLES``),
#: present only in the development workspace, never in a user's clone.
SHARED_SAMPLES_DIR = shared_samples_dir()

OCID_BACKGROUND_LABELS = {"floor": (0, 1), "table": (0, 1, 2)}


@dataclass(frozen=True)
class FrameFiles:
    """The files of one frame, and for OCID its support ("floor" / "table": which labels are not objects)."""

    frame_id: str
    rgb: Path
    depth: Path
    label: Path | None
    support: str | None = None


def ocid_instance_labels(raw: np.ndarray, support: str) -> np.ndarray:
    """OCID raw labels -> instance labels: background and support labels set to 0.

    The background labels are those of UOAIS ``eval_utils.BG_LABELS`` and UCN
    ``ocid_object.py``. The caller renumbers.

    Parameters
    ----------
    raw : numpy.ndarray of int, shape (H, W)
        The label image as OCID stores it.
    support : {'floor', 'table'}
        ``"floor"`` (labels 0 and 1 are not objects) or ``"table"`` (0, 1 and 2).

    Returns
    -------
    numpy.ndarray of int32, shape (H, W)
        A copy with the background and support labels set to 0.

    Raises
    ------
    ValueError
        If ``support`` is neither ``"floor"`` nor ``"table"``.
    """
    if support not in OCID_BACKGROUND_LABELS:
        raise ValueError(f"support: expected 'floor' or 'table', got {support!r}")
    return np.where(np.isin(raw, OCID_BACKGROUND_LABELS[support]), 0, raw).astype(np.int32)


def ocid_support(relative_path) -> str:
    """``"table"`` when a folder of the path below the OCID root is named ``table``, else ``"floor"``.

    Parameters
    ----------
    relative_path : str or pathlib.Path
        A frame's file path relative to the OCID root.

    Returns
    -------
    str
        ``"table"`` or ``"floor"``.
    """
    return "table" if "table" in Path(relative_path).parts[:-1] else "floor"


class DatasetReader:
    """Base class: a sorted list of :class:`FrameFiles` (``_list_frames``), loaded into scenes on access.

    ``len(reader)``, ``reader[i]`` (negative indices and slices too) and iteration give the
    scenes in the stable frame order.
    """

    kind = "dataset"

    def __init__(self, root, intrinsics=None):
        self.root = Path(root).expanduser()
        self.intrinsics = as_intrinsics(intrinsics)
        self._frames: list[FrameFiles] = self._list_frames()

    def __len__(self) -> int:
        return len(self._frames)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        frame = self.frame_files(i)
        transform = partial(ocid_instance_labels, support=frame.support) if frame.support else None
        return load_scene(frame.rgb, frame.depth, frame.label, name=frame.frame_id, dataset=self.kind,
                          intrinsics=self.intrinsics, label_transform=transform)

    def frame_files(self, i) -> FrameFiles:
        """The files of frame ``i``, without loading them.

        Parameters
        ----------
        i : int
            The frame index; negative counts from the end.

        Returns
        -------
        FrameFiles
            The frame's id, file paths and (OCID) support.

        Raises
        ------
        TypeError
            If ``i`` is not an integer.
        IndexError
            If ``i`` is out of range.
        """
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise TypeError(f"index: expected an integer, got {type(i).__name__}")
        if not -len(self) <= i < len(self):
            raise IndexError(f"index {i} out of range for {self.kind} reader of {len(self)} frames at {self.root}")
        return self._frames[i]

    def frame_id(self, i) -> str:
        """Stable identifier of frame ``i`` (relative path without extension).

        Parameters
        ----------
        i : int
            The frame index; negative counts from the end.

        Returns
        -------
        str
            The frame id.
        """
        return self.frame_files(i).frame_id

    def frame_ids(self) -> list[str]:
        """The ids of all frames, in index order.

        Returns
        -------
        list of str
            One id per frame.
        """
        return [f.frame_id for f in self._frames]

    def __repr__(self) -> str:
        return f"{type(self).__name__}(root={str(self.root)!r}, frames={len(self)})"

    def _require_files(self, rgb: Path, *files: tuple[Path, str]) -> None:
        for path, what in files:
            if not path.is_file():
                raise FileNotFoundError(f"{self.kind} dataset: expected the {what} image {path} for {rgb}, "
                                        "but it does not exist")

    def _require_dir(self, path: Path, expected: str) -> Path:
        if not path.is_dir():
            problem = (f"it is a file; give the dataset's folder{' (--root)' if path == self.root else ''}"
                       if path.exists() else "it does not exist")
            raise FileNotFoundError(f"{self.kind} dataset: expected a folder at {path} ({expected}), but {problem}")
        return path


def _same_name_frames(reader: DatasetReader, rel: Path, folders, support=None) -> list[FrameFiles]:
    """The frames of ``rel`` (below the root) whose rgb / depth / label folders hold PNGs of the same names."""
    rgb_dir, depth_dir, label_dir = (reader._require_dir(reader.root / rel / name, f"{what} PNGs of {rel}")
                                     for name, what in zip(folders, ("8-bit RGB", "16-bit depth (mm)", "label")))
    frames = []
    for rgb in sorted(p for p in rgb_dir.iterdir() if p.is_file() and p.suffix.lower() == ".png"):
        reader._require_files(rgb, (depth_dir / rgb.name, "depth"), (label_dir / rgb.name, "label"))
        frames.append(FrameFiles((rel / rgb.stem).as_posix(), rgb, depth_dir / rgb.name, label_dir / rgb.name, support))
    return frames


class OCIDDataset(DatasetReader):
    """OCID (Suchi et al. 2019) as published: ``<root>/{ARID10,ARID20,YCB10}/.../seqNN/{rgb,depth,label}``.

    ``root`` may be the ``OCID-dataset`` folder or any folder below it (one of ARID10 /
    ARID20 / YCB10, or a single sequence). Every folder that contains an ``rgb/`` folder
    is a sequence; its frames are ``rgb/*.png`` with the same file names in ``depth/``
    (16-bit millimetres) and ``label/``. Frames are sorted by (sequence path, file name).
    Labels: see the module docstring (floor / table handling of the UOIS protocol).
    """

    kind = "ocid"

    def _list_frames(self):
        self._require_dir(self.root, "the OCID-dataset folder: ARID10/, ARID20/, YCB10/ of rgb/, depth/, label/")
        sequences = []
        for dirpath, dirnames, _ in os.walk(self.root, followlinks=True):  # datasets are often symlinked
            if "rgb" in dirnames:
                sequences.append(Path(dirpath).relative_to(self.root))
                dirnames[:] = [d for d in dirnames if d not in ("rgb", "depth", "label", "pcd")]
        if not sequences:
            raise FileNotFoundError(f"ocid dataset: no sequence folder found under {self.root}; expected e.g. "
                                    f"{self.root}/ARID20/table/top/seq05/{{rgb,depth,label}}/*.png")
        return [frame for rel in sorted(sequences, key=lambda p: p.as_posix())
                for frame in _same_name_frames(self, rel, ("rgb", "depth", "label"), ocid_support(rel / "rgb"))]


class OSDDataset(DatasetReader):
    """OSD (Richtsfeld et al. 2012) as used by UOIS: ``image_color/``, ``disparity/``, ``annotation/``.

    ``disparity/*.png`` holds 16-bit depth in millimetres; ``annotation/*.png`` 0 =
    background, 1..K objects (no table label to remove, see the module docstring).
    """

    kind = "osd"

    def _list_frames(self):
        self._require_dir(self.root, "the OSD folder holding image_color/, disparity/ and annotation/")
        frames = _same_name_frames(self, Path(), ("image_color", "disparity", "annotation"))
        if not frames:
            raise FileNotFoundError(f"osd dataset: no PNG found in {self.root / 'image_color'}")
        return frames


class FolderDataset(DatasetReader):
    """A folder of ``<name>_rgb.png`` + ``<name>_depth.png`` (16-bit mm) [+ ``<name>_label.png``].

    The layout of the shared samples and of the bundled ``data/`` folder. ``recursive``
    also looks in sub-folders (frame ids then keep the relative folder). A frame without a
    label file is loaded with ``labels=None`` unless ``require_labels``.
    """

    kind = "folder"

    def __init__(self, root, intrinsics=None, recursive: bool = False, require_labels: bool = False,
                 kind: str | None = None):
        self.recursive, self.require_labels, self.kind = recursive, require_labels, kind or self.kind
        super().__init__(root, intrinsics)

    def _list_frames(self):
        self._require_dir(self.root, "a folder of <name>_rgb.png, <name>_depth.png and <name>_label.png files")
        pattern = "**/*_rgb.png" if self.recursive else "*_rgb.png"
        frames = []
        for rgb in sorted(self.root.glob(pattern), key=lambda p: p.relative_to(self.root).as_posix()):
            stem = rgb.name.removesuffix("_rgb.png")
            depth, label = rgb.with_name(f"{stem}_depth.png"), rgb.with_name(f"{stem}_label.png")
            self._require_files(rgb, (depth, "depth"), *([(label, "label")] if self.require_labels else []))
            frames.append(FrameFiles((rgb.parent.relative_to(self.root) / stem).as_posix(), rgb, depth,
                                     label if label.is_file() else None))
        if not frames:
            raise FileNotFoundError(f"{self.kind} dataset: no *_rgb.png in {self.root}{' or below' * self.recursive}; "
                                    "expected <name>_rgb.png with <name>_depth.png (and <name>_label.png)")
        return frames


class HIODDataset(FolderDataset):
    """HIOD (the ZISVFM authors' hierarchical indoor dataset, Sec. IV-B).

    The full dataset has no public download layout; the authors publish frames such as
    ``scene1_N5_A_001`` as ``*_rgb.png`` / ``*_depth.png`` (and ground-truth *overlay*
    pictures, ``*_gt.png``, which are not label images). This reader takes the folder
    layout with ``<name>_label.png`` index images, searching sub-folders (one per scene
    category: cabinet, drawer, sofa-desktop, handheld).
    """

    kind = "hiod"

    def __init__(self, root, intrinsics=None, require_labels: bool = False):
        super().__init__(root, intrinsics, recursive=True, require_labels=require_labels)


class BundledDataset(FolderDataset):
    """The synthetic scenes committed under ``data/`` (exact labels, the intrinsics of its ``scenes.json``)."""

    kind = "bundled"

    def __init__(self, root=None, intrinsics=None):
        from_env = f" (named by ${DATA_DIR_ENV})" if root is None and os.environ.get(DATA_DIR_ENV, "").strip() else ""
        root = Path(root) if root is not None else BUNDLED_DIR
        if not root.is_dir():
            fix = (f"point ${DATA_DIR_ENV} at the folder of the bundled scenes, or unset it" if from_env
                   else "recreate it with `python -m zisvfm_lite scenes --regenerate`")
            raise FileNotFoundError(f"bundled scenes: expected the folder {root}{from_env}"
                                    f"{', which is a file' if root.exists() else ''}; {fix}")
        if intrinsics is None:  # without scenes.json: the synthetic camera, the kit's defaults (known, not assumed)
            manifest = root / "scenes.json"
            intrinsics = parse_intrinsics(str(manifest)) if manifest.is_file() else Intrinsics()
        super().__init__(root, intrinsics, require_labels=True)


DATASETS = {"ocid": OCIDDataset, "osd": OSDDataset, "hiod": HIODDataset, "folder": FolderDataset,
            "bundled": BundledDataset}


def open_dataset(kind: str, root=None, **kwargs) -> DatasetReader:
    """Open a dataset reader by name: ``"ocid"``, ``"osd"``, ``"hiod"``, ``"folder"`` or ``"bundled"``.

    Parameters
    ----------
    kind : str
        The reader's name (case-insensitive), a key of :data:`DATASETS`.
    root : str or pathlib.Path, optional
        The dataset folder; required except for ``"bundled"`` (default: the repository's
        ``data/``, see :mod:`zisvfm_lite.constants`).
    **kwargs
        Passed to the reader (e.g. ``intrinsics=``).

    Returns
    -------
    DatasetReader
        The reader.

    Raises
    ------
    ValueError
        If ``kind`` is unknown, or ``root`` is None for a reader that needs it.
    """
    key = str(kind).lower()
    if key not in DATASETS:
        raise ValueError(f"kind: expected one of {sorted(DATASETS)}, got {kind!r}")
    if root is None and key != "bundled":
        raise ValueError(f"root: the {key} reader needs the dataset folder, got None")
    return DATASETS[key](root, **kwargs)


def bundled_scenes() -> list[Scene]:
    """All bundled synthetic scenes (``data/``), in sorted name order.

    Returns
    -------
    list of Scene
        The loaded scenes.
    """
    return list(BundledDataset())


def shared_sample_scenes(root=None) -> list[Scene]:
    """The real sample scenes in ``../shared/samples`` (empty list when that folder is absent).

    Their intrinsics are not published, so they carry the defaults marked ``defaulted``.

    Parameters
    ----------
    root : str or pathlib.Path, optional
        The samples folder; default :data:`SHARED_SAMPLES_DIR` (see :mod:`zisvfm_lite.constants`).

    Returns
    -------
    list of Scene
        The loaded scenes, empty when the folder is absent or holds no ``*_rgb.png``.
    """
    root = Path(root) if root is not None else SHARED_SAMPLES_DIR
    return list(FolderDataset(root, kind="samples")) if root.is_dir() and any(root.glob("*_rgb.png")) else []


def paper_coverage(kind: str, n_dataset: int, n_run: int | None = None) -> str | None:
    """How far a dataset root (or a run on it) falls short of the frames the paper evaluated, or None.

    Parameters
    ----------
    kind : str
        The dataset's name; only those of :data:`~zisvfm_lite.constants.PAPER_FRAME_COUNTS` are compared.
    n_dataset : int
        The frames the root holds.
    n_run : int, optional
        The frames the run covers (fewer with ``--limit``).

    Returns
    -------
    str or None
        E.g. "1,200 of the 2,390 ocid frames the paper used (incomplete dataset root)"; None
        when the run covers every frame the paper used (or the dataset has no published count).
    """
    paper = PAPER_FRAME_COUNTS.get(str(kind).lower(), 0)
    if n_dataset < paper:
        return f"{n_dataset:,} of the {paper:,} {kind} frames the paper used (incomplete dataset root)"
    if n_run is not None and n_run < paper:
        return f"{n_run:,} of the {paper:,} {kind} frames the paper used (--limit)"
    return None


def load_scenes(which="bundled") -> list:
    """The scenes a notebook works on.

    Parameters
    ----------
    which : str or path, default "bundled"
        ``"bundled"`` (the repository's synthetic scenes, always present), ``"shared"`` (the
        real samples, :func:`zisvfm_lite.constants.shared_samples_dir`; an empty list when that
        folder is absent), ``"bundled+shared"``, or the path of a folder of ``*_rgb.png`` /
        ``*_depth.png`` / ``*_label.png`` files.

    Returns
    -------
    list of Scene
        The scenes, in the readers' order.

    Raises
    ------
    ValueError
        If ``which`` is neither a name above nor an existing folder.
    """
    named = {"bundled": bundled_scenes, "shared": shared_sample_scenes,
             "bundled+shared": lambda: bundled_scenes() + shared_sample_scenes()}
    if isinstance(which, str) and which in named:
        return named[which]()
    if not Path(str(which)).is_dir():
        raise ValueError(f"scenes: expected 'bundled', 'shared', 'bundled+shared' or a folder, got {which!r}")
    return list(open_dataset("folder", which))


def pick_scene(scenes, name: str | None = None, argument: str = "scene_name"):
    """The scene called ``name`` among ``scenes``.

    Parameters
    ----------
    scenes : iterable of Scene
        The scenes to choose from.
    name : str or None, optional
        The scene's name; None picks the first.
    argument : str, default "scene_name"
        The name that gave ``name`` (a notebook parameter, a command's option), used in the error.

    Returns
    -------
    Scene
        The scene.

    Raises
    ------
    ValueError
        If ``scenes`` is empty, or no scene is called ``name`` (the names are listed).
    """
    scenes = list(scenes)
    if not scenes:
        raise ValueError("scenes: expected at least one scene, got none (is ../shared/samples absent?)")
    found = [s for s in scenes if name in (None, s.name)]
    if not found:
        raise ValueError(f"{argument}: expected one of {[s.name for s in scenes]}, got {name!r}")
    return found[0]
