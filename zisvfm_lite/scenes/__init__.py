"""Scenes: the :class:`Scene` type, bundled synthetic scenes with exact labels, and readers
for OCID, OSD, HIOD and plain folders (see ``datasets`` for the UOIS label protocol)."""
from ..camera import Intrinsics
from .cli import list_scenes_report
from .datasets import (BUNDLED_DIR, DATASETS, SHARED_SAMPLES_DIR, BundledDataset, DatasetReader, FolderDataset,
                       FrameFiles, HIODDataset, OCIDDataset, OSDDataset, bundled_scenes, ocid_instance_labels,
                       open_dataset, shared_sample_scenes)
from .scene import (Scene, SceneSource, load_scene, read_depth, read_label, read_rgb,
                    relabel_consecutive, save_scene)
from .synthetic import BUNDLED, RECIPES, generate_scene, regenerate_bundled

__all__ = [
    "Scene", "Intrinsics", "SceneSource", "load_scene", "save_scene", "read_rgb", "read_depth", "read_label",
    "relabel_consecutive", "DatasetReader", "FrameFiles", "OCIDDataset", "OSDDataset", "HIODDataset",
    "FolderDataset", "BundledDataset", "DATASETS", "open_dataset", "ocid_instance_labels", "bundled_scenes",
    "shared_sample_scenes", "BUNDLED_DIR", "SHARED_SAMPLES_DIR", "list_scenes_report",
    "generate_scene", "regenerate_bundled", "RECIPES", "BUNDLED",
]
