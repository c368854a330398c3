"""Scenes: the :class:`Scene` type, bundled synthetic scenes with exact labels, and readers
for OCID, OSD, HIOD and plain folders (see ``datasets`` for the UOIS label protocol)."""
from .._lazy import lazy_getattr
from .cli import list_scenes_report
from .datasets import (BUNDLED_DIR, DATASETS, SHARED_SAMPLES_DIR, BundledDataset, DatasetReader, FolderDataset,
                       FrameFiles, HIODDataset, OCIDDataset, OSDDataset, bundled_scenes, ocid_instance_labels,
                       open_dataset, shared_sample_scenes)
from .gallery import colorize_labels, label_colormap, scene_gallery
from .scene import (Intrinsics, Scene, SceneSource, load_scene, read_depth, read_label, read_rgb,
                    relabel_consecutive, save_scene)

_SYNTHETIC = ("BUNDLED", "RECIPES", "generate_scene", "regenerate_bundled")
# Lazy, so that `python -m zisvfm_lite.scenes.synthetic` does not import the package it runs first.
__getattr__ = lazy_getattr(__name__, dict.fromkeys(_SYNTHETIC, ".synthetic"), globals())

__all__ = [
    "Scene", "Intrinsics", "SceneSource", "load_scene", "save_scene", "read_rgb", "read_depth", "read_label",
    "relabel_consecutive", "DatasetReader", "FrameFiles", "OCIDDataset", "OSDDataset", "HIODDataset",
    "FolderDataset", "BundledDataset", "DATASETS", "open_dataset", "ocid_instance_labels", "bundled_scenes",
    "shared_sample_scenes", "BUNDLED_DIR", "SHARED_SAMPLES_DIR", "list_scenes_report", "scene_gallery",
    "label_colormap", "colorize_labels", "generate_scene", "regenerate_bundled", "RECIPES", "BUNDLED",
]
