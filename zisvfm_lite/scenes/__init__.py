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
