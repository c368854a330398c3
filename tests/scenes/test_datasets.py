"""Dataset readers on miniature copies of the published OCID / OSD / HIOD / folder layouts
(tiny PNGs written here), with the UOIS label protocol checked by hand-computed labels."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from zisvfm_lite.scenes import (BUNDLED, FolderDataset, HIODDataset, OCIDDataset, OSDDataset, ocid_instance_labels,
                                open_dataset, shared_sample_scenes)
from zisvfm_lite.scenes.datasets import SHARED_SAMPLES_DIR, ocid_support

SAMPLES = SHARED_SAMPLES_DIR
H, W = 6, 8


def _rgb(value: int) -> np.ndarray:
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[..., 0] = value  # red only: a BGR swap would move it to channel 2
    return rgb


def _raw_labels() -> np.ndarray:
    """0 unlabelled, 1 floor, 2 table (or an object on the floor), objects 3 and 5."""
    lab = np.zeros((H, W), np.uint8)
    lab[3:, :] = 1
    lab[1:3, :] = 2
    lab[0, 0:2] = 3
    lab[4, 4:6] = 5
    return lab


def _write_frame(rgb_path: Path, depth_path: Path, label_path: Path | None, value: int = 100, labels=None,
                 depth=None):
    for p in (rgb_path, depth_path, label_path):
        if p is not None:
            p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(_rgb(value)).save(rgb_path)
    cv2.imwrite(str(depth_path), depth if depth is not None else np.full((H, W), 700 + value, np.uint16))
    if label_path is not None:
        Image.fromarray(_raw_labels() if labels is None else labels).save(label_path)


def _ocid_tree(root: Path) -> Path:
    seqs = {"ARID20/table/top/seq05": ["result_b.png", "result_a.png"],
            "ARID20/floor/bottom/seq01": ["result_c.png"],
            "YCB10/table/top/cuboid/seq02": ["result_d.png"]}
    for value, (seq, names) in enumerate(seqs.items()):
        for name in names:
            base = root / seq
            _write_frame(base / "rgb" / name, base / "depth" / name, base / "label" / name, value=10 + value)
        (root / seq / "pcd").mkdir(exist_ok=True)
    return root


# ------------------------------------------------------------------------------------------
# OCID
# ------------------------------------------------------------------------------------------

def test_ocid_label_protocol_by_hand():
    raw = _raw_labels()
    table = ocid_instance_labels(raw, "table")
    assert set(np.unique(table)) == {0, 3, 5}  # 0 unlabelled, 1 floor, 2 table removed
    floor = ocid_instance_labels(raw, "floor")
    assert set(np.unique(floor)) == {0, 2, 3, 5}  # on the floor, label 2 is an object
    with pytest.raises(ValueError, match="support"):
        ocid_instance_labels(raw, "shelf")
    assert ocid_support("ARID20/table/top/seq05/rgb/x.png") == "table"
    assert ocid_support("ARID10/floor/bottom/box/seq03/rgb/x.png") == "floor"


def test_ocid_reader_order_ids_and_labels(tmp_path):
    reader = OCIDDataset(_ocid_tree(tmp_path / "OCID-dataset"))
    assert len(reader) == 4
    assert reader.frame_ids() == ["ARID20/floor/bottom/seq01/result_c", "ARID20/table/top/seq05/result_a",
                                  "ARID20/table/top/seq05/result_b", "YCB10/table/top/cuboid/seq02/result_d"]
    floor_scene, table_scene = reader[0], reader[1]
    expected_table = np.zeros((H, W), np.int32)
    expected_table[0, 0:2] = 1   # raw 3
    expected_table[4, 4:6] = 2   # raw 5
    np.testing.assert_array_equal(table_scene.labels, expected_table)
    expected_floor = np.zeros((H, W), np.int32)
    expected_floor[1:3, :] = 1   # raw 2: an object in a floor sequence
    expected_floor[0, 0:2] = 2
    expected_floor[4, 4:6] = 3
    np.testing.assert_array_equal(floor_scene.labels, expected_floor)
    assert table_scene.rgb[0, 0, 0] == 10 and table_scene.rgb[0, 0, 2] == 0  # RGB, not BGR
    assert table_scene.depth[0, 0] == 710 and table_scene.intrinsics.defaulted
    assert table_scene.name == reader.frame_id(1) and table_scene.source.dataset == "ocid"
    assert reader[-1].name == reader.frame_id(3)
    assert [s.name for s in reader[1:3]] == reader.frame_ids()[1:3]
    assert [s.name for s in reader] == reader.frame_ids()  # iteration follows the index order
    with pytest.raises(IndexError, match="ocid reader of 4 frames"):
        reader[4]
    with pytest.raises(TypeError, match="index: expected an integer"):
        reader["ARID20/table/top/seq05/result_b"]


def test_ocid_reader_on_a_sub_folder_and_table_named_root(tmp_path):
    root = _ocid_tree(tmp_path / "tables" / "OCID")  # "table" in the root path must not matter
    sub = OCIDDataset(root / "ARID20" / "floor")
    assert sub.frame_ids() == ["bottom/seq01/result_c"]
    # below this root the path has no table/floor folder: treated as floor (label 1 removed only)
    assert set(np.unique(sub[0].labels)) == {0, 1, 2, 3}
    full = OCIDDataset(root)
    assert set(np.unique(full[0].labels)) == {0, 1, 2, 3}  # floor sequence under a 'tables' root


def test_ocid_reader_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"absent.*ARID10"):
        OCIDDataset(tmp_path / "absent")
    (tmp_path / "empty").mkdir()
    with pytest.raises(FileNotFoundError, match="no sequence folder"):
        OCIDDataset(tmp_path / "empty")
    root = _ocid_tree(tmp_path / "OCID")
    (root / "ARID20/table/top/seq05/depth/result_a.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"depth image .*result_a.png"):
        OCIDDataset(root)


# ------------------------------------------------------------------------------------------
# OSD
# ------------------------------------------------------------------------------------------

def _osd_tree(root: Path) -> Path:
    for value, name in enumerate(["learn2.png", "learn10.png", "test0.png"]):
        labels = np.zeros((H, W), np.uint8)
        labels[0:2, 0:2] = 7
        labels[3:5, 3:6] = 2
        _write_frame(root / "image_color" / name, root / "disparity" / name, root / "annotation" / name,
                     value=20 + value, labels=labels)
    return root


def test_osd_reader_labels_and_order(tmp_path):
    reader = OSDDataset(_osd_tree(tmp_path / "OSD-0.2-depth"))
    assert reader.frame_ids() == ["learn10", "learn2", "test0"]  # sorted file names, as UOIS sorts
    scene = reader[1]
    expected = np.zeros((H, W), np.int32)
    expected[3:5, 3:6] = 1  # raw 2
    expected[0:2, 0:2] = 2  # raw 7; only 0 is background in OSD
    np.testing.assert_array_equal(scene.labels, expected)
    assert scene.depth[0, 0] == 720 and scene.rgb[0, 0, 0] == 20


def test_osd_reader_errors(tmp_path):
    root = _osd_tree(tmp_path / "OSD")
    # 8-bit "depth" is refused when the frame is read
    cv2.imwrite(str(root / "disparity" / "test0.png"), np.full((H, W), 9, np.uint8))
    reader = OSDDataset(root)
    with pytest.raises(ValueError, match=r"test0.png.*16-bit"):
        reader[2]
    # RGB / depth size mismatch
    cv2.imwrite(str(root / "disparity" / "learn2.png"), np.full((H + 1, W), 900, np.uint16))
    with pytest.raises(ValueError, match=r"learn2.png.*size"):
        reader[1]
    # colour annotation instead of indices
    colour = np.zeros((H, W, 3), np.uint8)
    colour[1, 1] = (0, 255, 0)
    Image.fromarray(colour).save(root / "annotation" / "learn10.png")
    with pytest.raises(ValueError, match="colour"):
        reader[0]
    (root / "annotation" / "learn10.png").unlink()
    with pytest.raises(FileNotFoundError, match=r"annotation.*learn10.png"):
        OSDDataset(root)
    for p in (root / "annotation").iterdir():
        p.unlink()
    (root / "annotation").rmdir()
    with pytest.raises(FileNotFoundError, match="annotation"):
        OSDDataset(root)


# ------------------------------------------------------------------------------------------
# HIOD and folders
# ------------------------------------------------------------------------------------------

def _folder_frame(folder: Path, name: str, value=30, label=True, labels=None):
    _write_frame(folder / f"{name}_rgb.png", folder / f"{name}_depth.png",
                 folder / f"{name}_label.png" if label else None, value=value, labels=labels)


def test_hiod_reader_walks_scene_folders(tmp_path):
    root = tmp_path / "HIOD"
    objects = np.zeros((H, W), np.uint8)
    objects[1, 1] = 4
    objects[2:4, 5:7] = 9
    _folder_frame(root / "drawer", "scene3_N4_B_002", labels=objects)
    _folder_frame(root / "cabinet", "scene1_N5_A_001", labels=objects)
    reader = open_dataset("hiod", root)
    assert isinstance(reader, HIODDataset)
    assert reader.frame_ids() == ["cabinet/scene1_N5_A_001", "drawer/scene3_N4_B_002"]
    scene = reader[0]
    assert scene.num_objects == 2 and scene.labels[1, 1] == 1 and scene.labels[2, 5] == 2
    assert scene.source.dataset == "hiod"


def test_folder_reader_labels_optional_and_errors(tmp_path):
    folder = tmp_path / "mine"
    _folder_frame(folder, "b", value=40)
    _folder_frame(folder, "a", value=41, label=False)
    reader = FolderDataset(folder)
    assert reader.frame_ids() == ["a", "b"]
    assert reader[0].labels is None and reader[1].num_objects == 4
    with pytest.raises(FileNotFoundError, match="a_label.png"):
        FolderDataset(folder, require_labels=True)
    (folder / "b_depth.png").unlink()
    with pytest.raises(FileNotFoundError, match="b_depth.png"):
        FolderDataset(folder)
    (tmp_path / "nothing").mkdir()
    with pytest.raises(FileNotFoundError, match=r"no \*_rgb.png"):
        FolderDataset(tmp_path / "nothing")


def test_open_dataset_kinds_and_errors(tmp_path):
    with pytest.raises(ValueError, match="kind"):
        open_dataset("coco", tmp_path)
    with pytest.raises(ValueError, match="root"):
        open_dataset("ocid")
    bundled = open_dataset("bundled")
    assert len(bundled) == len(BUNDLED) and sorted(BUNDLED) == bundled.frame_ids()
    scene = bundled[0]
    assert scene.labels is not None and not scene.intrinsics.defaulted and scene.source.dataset == "bundled"
    custom = open_dataset("folder", bundled.root, intrinsics=(600.0, 600.0, 320.0, 240.0))
    assert custom[0].intrinsics.fx == 600.0 and not custom[0].intrinsics.defaulted


# ------------------------------------------------------------------------------------------
# Real shared samples (development workspace only)
# ------------------------------------------------------------------------------------------

def test_shared_samples_load_when_present():
    if not SAMPLES.is_dir():
        pytest.skip(f"{SAMPLES} not present")
    scenes = {s.name: s for s in shared_sample_scenes(SAMPLES)}
    assert {"ocid_a", "ocid_b", "hiod_cabinet"} <= set(scenes)
    for scene in scenes.values():
        assert scene.shape == (480, 640) and scene.intrinsics.defaulted
        assert scene.num_objects >= 3 and scene.depth.max() > 300  # millimetres, not metres
        assert 0.0 < float(np.mean(scene.depth == 0)) < 0.5


def test_shared_samples_absent_gives_empty_list(tmp_path):
    assert shared_sample_scenes(tmp_path / "nowhere") == []


def test_data_and_samples_folders_come_from_one_setting(tmp_path, monkeypatch):
    from zisvfm_lite import constants

    monkeypatch.delenv(constants.DATA_DIR_ENV, raising=False)
    monkeypatch.delenv(constants.SHARED_SAMPLES_ENV, raising=False)
    assert constants.data_dir() == constants.CHECKOUT_DIR / "data" and (constants.data_dir() / "scenes.json").is_file()
    assert constants.shared_samples_dir() == constants.CHECKOUT_DIR.parent / "shared" / "samples"
    monkeypatch.setenv(constants.DATA_DIR_ENV, str(tmp_path / "elsewhere"))
    monkeypatch.setenv(constants.SHARED_SAMPLES_ENV, str(tmp_path / "samples"))
    assert constants.data_dir() == tmp_path / "elsewhere" and constants.shared_samples_dir() == tmp_path / "samples"
    monkeypatch.setenv(constants.DATA_DIR_ENV, "")      # empty: the default
    assert constants.data_dir() == constants.CHECKOUT_DIR / "data"


def test_bundled_dir_follows_the_environment_variable(tmp_path):
    import os
    import subprocess
    import sys

    code = ("from zisvfm_lite.scenes import BUNDLED_DIR, SHARED_SAMPLES_DIR; "
            "print(BUNDLED_DIR); print(SHARED_SAMPLES_DIR)")
    env = dict(os.environ, ZISVFM_DATA_DIR=str(tmp_path / "d"), ZISVFM_SHARED_SAMPLES=str(tmp_path / "s"))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True).stdout
    assert out.split() == [str(tmp_path / "d"), str(tmp_path / "s")]
