"""From masks to grasps: back-projection, object clouds, principal axes, PLY, Contact-GraspNet's
input file, the teaching grasp heuristic, the support plane and ``export-grasp-input``.

Oracles: back-projection and statistics computed by hand on tiny images, point sets built from
known rotations, the .npy read back exactly as Contact-GraspNet's loader reads it (and its
depth2pc formula applied to it), PLY files parsed back with a reader written here.
"""
from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from zisvfm_lite import robot
from zisvfm_lite.pipeline import PipelineConfig
from zisvfm_lite.reproduce import run_reproduction
from zisvfm_lite.reproduce.records import FrameLog, read_label_png
from zisvfm_lite.robot.cli import export_main
from zisvfm_lite.scenes import Intrinsics, Scene, bundled_scenes, generate_scene, relabel_consecutive, save_scene

K_SMALL = Intrinsics(fx=2.0, fy=4.0, cx=1.0, cy=0.5)


def rotation(axis, degrees) -> np.ndarray:
    """Rotation matrix about a unit axis (Rodrigues), for building oracles."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    a = np.radians(degrees)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(a) * k + (1 - np.cos(a)) * k @ k


def box_cloud(label, size, centre, rot=np.eye(3), step=0.005) -> robot.ObjectCloud:
    """A grid of points filling a box of ``size`` (m), rotated by ``rot`` about its centre."""
    axes = [np.arange(-s / 2, s / 2 + 1e-12, step) if s > 0 else np.zeros(1) for s in size]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    points = grid @ rot.T + np.asarray(centre, float)
    stats = robot.cloud_statistics(points)
    return robot.ObjectCloud(label=label, points=points, pixels=np.zeros((len(points), 2), np.int64), colors=None,
                             n_pixels=len(points), **stats)


# ------------------------------------------------------------------------------------------------
# Back-projection and object clouds
# ------------------------------------------------------------------------------------------------

def test_backprojection_matches_hand_computation():
    depth = np.array([[1000.0, 0.0, 2000.0],
                      [500.0, 1500.0, 0.0]])
    points, pixels = robot.backproject(depth, K_SMALL)
    # X = (u - cx) Z / fx, Y = (v - cy) Z / fy, Z in metres; holes (0) give no point.
    expected = [[(0 - 1) * 1.0 / 2, (0 - 0.5) * 1.0 / 4, 1.0],
                [(2 - 1) * 2.0 / 2, (0 - 0.5) * 2.0 / 4, 2.0],
                [(0 - 1) * 0.5 / 2, (1 - 0.5) * 0.5 / 4, 0.5],
                [(1 - 1) * 1.5 / 2, (1 - 0.5) * 1.5 / 4, 1.5]]
    assert np.allclose(points, expected, rtol=0, atol=1e-15)
    assert pixels.tolist() == [[0, 0], [0, 2], [1, 0], [1, 1]]
    only, _ = robot.backproject(depth, K_SMALL, mask=np.array([[0, 0, 1], [1, 0, 0]], bool))
    assert np.allclose(only, [expected[1], expected[2]])
    with pytest.raises(ValueError, match="mask"):
        robot.backproject(depth, K_SMALL, mask=np.ones((3, 3), bool))


def test_object_clouds_statistics_and_colours():
    depth = np.array([[1000.0, 1000.0, 2000.0, 2000.0],
                      [1000.0, 0.0, 2000.0, 2000.0],
                      [800.0, 800.0, 800.0, 800.0]])
    labels = np.array([[4, 4, 9, 9], [4, 4, 9, 9], [0, 0, 0, 0]])
    rgb = np.arange(depth.size * 3, dtype=np.uint8).reshape(depth.shape + (3,))
    clouds = robot.object_clouds(labels, depth, K_SMALL, rgb=rgb)
    assert [c.label for c in clouds] == [4, 9]
    first, second = clouds
    assert (first.n_pixels, first.n_points) == (4, 3)  # one pixel of object 4 is a hole
    pts = np.array([[-0.5, -0.125, 1.0], [0.0, -0.125, 1.0], [-0.5, 0.125, 1.0]])
    assert np.allclose(first.points, pts)
    assert np.allclose(first.centroid, pts.mean(axis=0))
    assert np.allclose(first.bbox_min, [-0.5, -0.125, 1.0]) and np.allclose(first.bbox_max, [0.0, 0.125, 1.0])
    assert np.array_equal(first.colors, rgb[[0, 0, 1], [0, 1, 0]])
    # Object 9: a 2x2 patch at 2 m: x in {1, 2}, y in {-0.25, 0.25}; flat, so its minor extent is 0.
    assert second.n_points == 4 and np.allclose(second.centroid, [1.5, 0.0, 2.0])
    assert np.allclose(sorted(second.extent), [0.0, 0.5, 1.0], atol=1e-12)
    assert np.allclose(np.abs(second.axes[2]), [0, 0, 1]) and second.axes[2][2] < 0  # normal faces the camera
    rows = robot.clouds_table(clouds)
    assert rows[1] == {"object": 9, "pixels": 4, "points": 4, "x cm": 150.0, "y cm": 0.0, "z cm": 200.0,
                       "extent cm": "100.0 x 50.0 x 0.0"}


def test_principal_axes_of_a_rotated_box_are_its_edges():
    rot = rotation([1, 2, 0.5], 35.0)
    cloud = box_cloud(1, (0.12, 0.06, 0.02), (0.1, -0.05, 0.8), rot)
    assert np.allclose(cloud.extent, [0.12, 0.06, 0.02], atol=1e-9)
    assert np.allclose(cloud.centroid, [0.1, -0.05, 0.8], atol=1e-12)
    for k in range(3):  # each axis is the box edge direction, up to sign
        assert abs(abs(cloud.axes[k] @ rot[:, k]) - 1) < 1e-9
    assert np.allclose(np.cross(cloud.axes[0], cloud.axes[1]), cloud.axes[2])  # right-handed
    assert cloud.axes[2] @ cloud.centroid < 0  # the minor axis points back to the camera
    # The sign rules do not depend on the order of the points.
    shuffled = robot.cloud_statistics(cloud.points[np.random.default_rng(0).permutation(cloud.n_points)])
    assert np.allclose(shuffled["axes"], cloud.axes)
    with pytest.raises(ValueError, match="N >= 3"):
        robot.principal_axes(np.zeros((2, 3)))
    few = robot.cloud_statistics(np.ones((2, 3)))
    assert np.isnan(few["axes"]).all() and np.allclose(few["centroid"], 1.0)


def test_default_or_missing_intrinsics_are_refused_unless_asked():
    depth, labels = np.full((4, 5), 900.0), np.ones((4, 5), int)
    for bad in (Intrinsics.default(), None):
        with pytest.raises(ValueError, match="intrinsics"):
            robot.object_clouds(labels, depth, bad)
        with pytest.raises(ValueError, match="intrinsics"):
            robot.contact_graspnet_input(np.zeros((4, 5, 3), np.uint8), depth, bad, labels)
    assert "--assume-default-intrinsics" in robot.intrinsics_problem(Intrinsics.default())
    assert robot.intrinsics_problem(Intrinsics.default(), allow_default=True) is None
    assert len(robot.object_clouds(labels, depth, Intrinsics.default(), allow_default_intrinsics=True)) == 1


# ------------------------------------------------------------------------------------------------
# Contact-GraspNet's input file
# ------------------------------------------------------------------------------------------------

def cgn_depth2pc(depth, K):
    """Contact-GraspNet's data.depth2pc, restated: points of the pixels with depth > 0."""
    rows, cols = np.where(depth > 0)
    z = depth[rows, cols]
    return np.stack([(cols - K[0, 2]) * z / K[0, 0], (rows - K[1, 2]) * z / K[1, 1], z], axis=1)


def test_graspnet_file_round_trip_as_contact_graspnet_loads_it(tmp_path):
    scene = generate_scene("tabletop_stacked", seed=2, size=(64, 48))
    depth = scene.depth.copy()
    depth[:3, :4] = 0  # holes
    labels = np.where(scene.labels > 0, scene.labels * 3 + 1, 0)  # labels 4, 7, 10, ...: renumbered
    data = robot.contact_graspnet_input(scene.rgb, depth, scene.intrinsics, labels)
    path = robot.save_contact_graspnet_input(tmp_path / "frame.npy", data, provenance={"scene": scene.name})

    loaded = np.load(path, allow_pickle=True).item()  # what inference.py --np_path does
    assert sorted(loaded) == ["K", "depth", "rgb", "segmap"]
    assert loaded["depth"].dtype == np.float32 and loaded["depth"].shape == (48, 64)
    assert np.array_equal(loaded["depth"], (depth / 1000.0).astype(np.float32))
    assert (loaded["depth"][:3, :4] == 0).all()
    assert np.array_equal(loaded["K"], scene.intrinsics.matrix)
    assert loaded["segmap"].dtype.kind == "i"
    assert np.array_equal(loaded["segmap"], np.where(labels > 0, (labels - 1) // 3, 0))
    assert np.array_equal(cv2.cvtColor(loaded["rgb"], cv2.COLOR_BGR2RGB), scene.rgb)  # its loader's conversion
    # Contact-GraspNet's own back-projection of the file gives the kit's point cloud.
    ours, _ = robot.backproject(depth, scene.intrinsics)
    assert np.allclose(cgn_depth2pc(loaded["depth"].astype(np.float64), loaded["K"]), ours, atol=1e-6)
    assert json.loads(path.with_suffix(".json").read_text()) == {"scene": scene.name}
    checked = robot.load_contact_graspnet_input(path)
    assert all(np.array_equal(checked[k], loaded[k]) for k in robot.GRASPNET_KEYS)

    as_rgb = robot.contact_graspnet_input(scene.rgb, depth, scene.intrinsics, labels, rgb_order="rgb")
    assert np.array_equal(as_rgb["rgb"], scene.rgb)


def test_graspnet_input_refuses_wrong_units_names_and_shapes(tmp_path):
    scene = generate_scene("tabletop_stacked", seed=2, size=(64, 48))
    with pytest.raises(ValueError, match="metres"):
        robot.contact_graspnet_input(scene.rgb, scene.depth / 1000.0, scene.intrinsics, scene.labels)
    data = robot.contact_graspnet_input(scene.rgb, scene.depth, scene.intrinsics, scene.labels)
    with pytest.raises(ValueError, match=".npy"):
        robot.save_contact_graspnet_input(tmp_path / "frame.npz", data)
    with pytest.raises(ValueError, match="segmap"):
        robot.save_contact_graspnet_input(tmp_path / "bad.npy", dict(data, segmap=data["segmap"][:-1]))
    with pytest.raises(ValueError, match="rgb_order"):
        robot.contact_graspnet_input(scene.rgb, scene.depth, scene.intrinsics, scene.labels, rgb_order="hsv")
    np.save(tmp_path / "plain.npy", np.zeros((4, 4)))
    with pytest.raises(ValueError, match="pickled dict"):
        robot.load_contact_graspnet_input(tmp_path / "plain.npy")


# ------------------------------------------------------------------------------------------------
# PLY
# ------------------------------------------------------------------------------------------------

def read_ply(path):
    """A minimal PLY reader (header + vertex table), written for the test."""
    data = path.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    count = int(next(h for h in header if h.startswith("element vertex")).split()[-1])
    types = {"float": "<f4", "uchar": "u1", "int": "<i4"}
    dtype = [(h.split()[2], types[h.split()[1]]) for h in header if h.startswith("property")]
    if "format binary_little_endian 1.0" in header:
        return header, np.frombuffer(data[end:], dtype=dtype, count=count)
    rows = np.loadtxt(data[end:].decode().splitlines(), ndmin=2)
    table = np.zeros(count, dtype=dtype)
    for k, (name, _) in enumerate(dtype):
        table[name] = rows[:, k]
    return header, table


@pytest.mark.parametrize("binary", [True, False])
def test_ply_parses_back_to_the_clouds(tmp_path, binary):
    depth = np.array([[1000.0, 1000.0, 2000.0], [1000.0, 0.0, 2000.0]])
    labels = np.array([[1, 1, 2], [1, 1, 2]])
    rgb = np.arange(18, dtype=np.uint8).reshape(2, 3, 3) * 10
    clouds = robot.object_clouds(labels, depth, K_SMALL, rgb=rgb)
    path = robot.write_ply(tmp_path / "objects.ply", clouds, binary=binary, comment="masks: test\nsecond line")
    header, table = read_ply(path)
    assert header[0] == "ply" and "comment masks: test second line" in header
    assert len(table) == 5
    points = np.concatenate([c.points for c in clouds])
    assert np.array_equal(np.stack([table["x"], table["y"], table["z"]], axis=1), points.astype(np.float32))
    assert table["label"].tolist() == [1, 1, 1, 2, 2]
    assert np.array_equal(np.stack([table["red"], table["green"], table["blue"]], axis=1),
                          np.concatenate([c.colors for c in clouds]))
    with pytest.raises(ValueError, match=".ply"):
        robot.write_ply(tmp_path / "objects.txt", clouds)


# ------------------------------------------------------------------------------------------------
# --K
# ------------------------------------------------------------------------------------------------

def test_parse_intrinsics_from_text_and_files(tmp_path):
    expected = Intrinsics(600.0, 610.0, 320.0, 240.0)
    assert robot.parse_intrinsics("600,610,320,240") == expected
    assert robot.parse_intrinsics("[600, 0, 320, 0, 610, 240, 0, 0, 1]") == expected  # Contact-GraspNet's --K
    (tmp_path / "k.json").write_text(json.dumps({"fx": 600, "fy": 610, "cx": 320, "cy": 240}))
    (tmp_path / "m.json").write_text(json.dumps({"K": [[600, 0, 320], [0, 610, 240], [0, 0, 1]]}))
    (tmp_path / "scenes.json").write_text(json.dumps({"camera": {"fx": 600, "fy": 610, "cx": 320, "cy": 240}}))
    np.save(tmp_path / "k.npy", expected.matrix)
    (tmp_path / "k.txt").write_text("600 0 320\n0 610 240\n0 0 1\n")
    for name in ("k.json", "m.json", "scenes.json", "k.npy", "k.txt"):
        assert robot.parse_intrinsics(str(tmp_path / name)) == expected, name
    assert not robot.parse_intrinsics("600,610,320,240").defaulted
    with pytest.raises(ValueError, match="4 numbers"):
        robot.parse_intrinsics("600,610,320")
    with pytest.raises(ValueError, match="numbers"):
        robot.parse_intrinsics("fx=600")
    with pytest.raises(ValueError, match="skew"):
        robot.parse_intrinsics("600,5,320,0,610,240,0,0,1")
    with pytest.raises(FileNotFoundError, match="no such file"):
        robot.parse_intrinsics(str(tmp_path / "missing.json"))
    with pytest.raises(ValueError, match="focal length"):
        robot.parse_intrinsics("0,610,320,240")


# ------------------------------------------------------------------------------------------------
# The teaching grasp heuristic and the support plane
# ------------------------------------------------------------------------------------------------

def test_top_down_grasp_closes_across_the_narrow_side():
    yaw = rotation([0, 0, 1], 30.0)  # footprint rotated 30 degrees in the image plane
    cloud = box_cloud(3, (0.15, 0.06, 0.0), (0.02, 0.01, 0.9), yaw)  # a flat top face, camera looking down
    grasp = robot.top_down_grasp(cloud)  # default: approach along the camera's viewing direction
    assert np.allclose(grasp.approach, [0, 0, 1])
    assert abs(abs(grasp.closing @ yaw[:, 1]) - 1) < 1e-9  # across the 6 cm side
    assert grasp.width_m == pytest.approx(0.06, abs=1e-9) and grasp.feasible
    assert grasp.opening_m == pytest.approx(0.07, abs=1e-9) and grasp.length_m == pytest.approx(0.15, abs=1e-9)
    assert np.allclose(grasp.position, [0.02, 0.01, 0.9], atol=1e-9)
    assert grasp.image_angle_deg == pytest.approx(120.0, abs=1e-6)
    assert np.allclose(grasp.rotation.T @ grasp.rotation, np.eye(3)) and np.linalg.det(grasp.rotation) > 0
    assert np.allclose(grasp.pose[:3, 2], grasp.approach) and np.allclose(grasp.pose[:3, 3], grasp.position)
    assert np.allclose(grasp.pregrasp(0.1), [0.02, 0.01, 0.8])
    assert "not Contact-GraspNet" in grasp.method
    wide = robot.top_down_grasp(box_cloud(4, (0.15, 0.075, 0.0), (0, 0, 0.9)))  # 7.5 cm + 2 x 0.5 cm > 8 cm
    assert not wide.feasible and "wider than" in wide.reason
    assert robot.top_down_grasp(box_cloud(4, (0.15, 0.075, 0.0), (0, 0, 0.9)), clearance_m=0.002).feasible
    assert robot.grasps_table([grasp])[0] == {"object": 3, "x cm": 2.0, "y cm": 1.0, "z cm": 90.0, "width cm": 6.0,
                                              "opening cm": 7.0, "angle deg": 120, "feasible": True}


def test_grasp_judgement_refuses_walls_and_furniture():
    assert robot.judge_grasp(0.06, 0.15)[0]
    ok, reason = robot.judge_grasp(0.001, 1.2)  # a wall seen from above: a thin line
    assert not ok and "vertical surface" in reason
    ok, reason = robot.judge_grasp(0.05, 0.9)  # a shelf edge
    assert not ok and "90 cm long" in reason
    wall = box_cloud(9, (0.4, 0.0, 0.3), (0.0, 0.0, 1.0))  # a panel in the x-z plane: edge-on from above
    grasp = robot.top_down_grasp(wall)
    assert grasp.width_m < 1e-9 and not grasp.feasible


def test_top_down_grasp_follows_the_world_when_the_camera_tilts():
    """The same box and table seen by a tilted camera: with ``up`` given, the grasp turns with them."""
    box = box_cloud(1, (0.12, 0.05, 0.04), (0.0, 0.0, 0.0), rotation([0, 0, 1], 20.0))
    world_up = np.array([0.0, 0.0, 1.0])
    tilt = rotation([1, 0, 0], 130.0)  # world -> camera: looking down at the table from the side
    shift = np.array([0.05, 0.1, 0.9])
    seen = robot.ObjectCloud(1, box.points @ tilt.T + shift, box.pixels, None, box.n_pixels,
                             **robot.cloud_statistics(box.points @ tilt.T + shift))
    in_world = robot.top_down_grasp(box, up=world_up, finger_depth_m=0.01)
    in_camera = robot.top_down_grasp(seen, up=tilt @ world_up, finger_depth_m=0.01)
    assert in_camera.width_m == pytest.approx(in_world.width_m, abs=1e-9) == pytest.approx(0.05, abs=1e-9)
    assert in_camera.height_m == pytest.approx(0.04, abs=1e-9)
    assert np.allclose(in_camera.position, tilt @ in_world.position + shift, atol=1e-9)
    assert np.allclose(in_world.position, [0, 0, 0.01], atol=1e-9)  # 1 cm below the top face
    assert abs(abs(in_camera.closing @ (tilt @ in_world.closing)) - 1) < 1e-9
    with pytest.raises(ValueError, match="up"):
        robot.top_down_grasp(box, up=[0, 0, 0])
    assert robot.top_down_grasp(box_cloud(2, (0.01, 0.0, 0.0), (0, 0, 1)), min_points=20) is None


def test_support_plane_is_found_despite_objects_and_a_wall():
    intr = Intrinsics(300.0, 300.0, 79.5, 59.5)
    normal = rotation([1, 0, 0], 40.0) @ np.array([0.0, 0.0, -1.0])  # a table tilted 40 degrees, facing us
    offset = -0.8
    v, u = np.mgrid[0:120, 0:160]
    rays = np.stack([(u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy, np.ones_like(u, float)], axis=-1)
    depth = offset / (rays @ normal) * 1000.0  # ray-plane intersection, in mm
    labels = np.zeros(depth.shape, int)
    labels[40:70, 50:90] = 1
    depth[labels == 1] -= 60.0  # an object above the table
    depth[:, :30] = 1500.0  # a wall on the left: background, not on the plane
    plane = robot.support_plane(depth, labels, intr, threshold_m=0.002, stride=2, seed=0)
    assert np.allclose(plane.normal, normal, atol=1e-6)
    assert plane.offset == pytest.approx(offset, abs=1e-6)
    assert 0.7 < plane.inlier_fraction < 0.85  # the wall's share of the background is left out
    with pytest.raises(ValueError, match="background"):
        robot.support_plane(depth, np.ones_like(labels), intr)


# ------------------------------------------------------------------------------------------------
# export-grasp-input
# ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    root = tmp_path_factory.mktemp("frames")
    for i in range(2):
        save_scene(generate_scene("tabletop_stacked", seed=i, size=(240, 180)), root, name=f"frame{i}")
    return root


def test_export_from_a_bundled_scene_with_ground_truth(tmp_path, capsys):
    out = tmp_path / "grasp.npy"
    code = export_main(["--scene", "tabletop_stacked", "--ground-truth", "--out", str(out), "--ply",
                        str(tmp_path / "objects.ply")])
    assert code == 0, capsys.readouterr().err
    scene = next(s for s in bundled_scenes() if s.name == "tabletop_stacked")
    data = np.load(out, allow_pickle=True).item()
    assert np.array_equal(data["segmap"], relabel_consecutive(scene.labels))
    assert np.array_equal(data["K"], scene.intrinsics.matrix)
    provenance = json.loads(out.with_suffix(".json").read_text())
    assert provenance["masks"] == "ground-truth labels" and provenance["intrinsics"]["defaulted"] is False
    _, table = read_ply(tmp_path / "objects.ply")
    assert len(table) == int(((scene.labels > 0) & (scene.depth > 0)).sum())
    text = capsys.readouterr().out
    assert f"({scene.num_objects} objects;" in text and "--np_path" in text


def test_export_from_your_own_frame_needs_real_intrinsics(frames, tmp_path, capsys):
    base = ["--rgb", str(frames / "frame0_rgb.png"), "--depth", str(frames / "frame0_depth.png"),
            "--backend", "standin", "--out", str(tmp_path / "own.npy")]
    assert export_main(base) == 2
    assert "--assume-default-intrinsics" in capsys.readouterr().err
    assert not (tmp_path / "own.npy").exists()
    assert export_main(base + ["--K", "285,285,119.5,89.5"]) == 0
    text = capsys.readouterr().out
    assert "STAND-IN" in text
    provenance = json.loads((tmp_path / "own.json").read_text())
    assert provenance["is_standin"] is True and provenance["intrinsics"]["fx"] == 285.0
    assert export_main(base + ["--assume-default-intrinsics"]) == 0
    assert "DEFAULT intrinsics were assumed" in capsys.readouterr().out
    assert json.loads((tmp_path / "own.json").read_text())["intrinsics"]["defaulted"] is True


def test_export_from_a_reproduction_runs_stored_prediction(frames, tmp_path, capsys):
    run = tmp_path / "run"
    run_reproduction("folder", frames, "zisvfm-", run, config=PipelineConfig(backend="standin"), plots=False,
                     progress=False, verbose=False)
    record = FrameLog(run / "frames.jsonl").load()[0][1]
    out = tmp_path / "stored.npy"
    args = ["--run", str(run), "--frame", record["frame_id"], "--out", str(out)]
    assert export_main(args) == 2  # the folder reader's intrinsics are the defaults
    assert "defaults" in capsys.readouterr().err
    assert export_main(args + ["--K", "285,285,119.5,89.5"]) == 0
    data = robot.load_contact_graspnet_input(out)
    assert np.array_equal(data["segmap"], relabel_consecutive(read_label_png(run / record["prediction"])))
    provenance = json.loads(out.with_suffix(".json").read_text())
    assert provenance["frame_id"] == record["frame_id"] and provenance["method"] == "zisvfm-"
    assert export_main(["--run", str(run), "--frame", "nope", "--K", "1,1,1,1", "--out", str(out)]) == 2
    assert "not recorded" in capsys.readouterr().err
    assert export_main(["--scene", "no_such_scene", "--out", str(out)]) == 2
    assert "tabletop_stacked" in capsys.readouterr().err


def test_export_from_a_merged_run_finds_the_shard_that_holds_the_frame(frames, tmp_path):
    from zisvfm_lite.reproduce import merge_runs

    shards = [tmp_path / f"shard{i}" for i in range(2)]
    for i, folder in enumerate(shards):
        run_reproduction("folder", frames, "zisvfm-", folder, config=PipelineConfig(backend="standin"), shard=(i, 2),
                         plots=False, progress=False, verbose=False)
    merge_runs(shards, out=tmp_path / "merged", plots=False, verbose=False, progress=False)
    record = FrameLog(shards[1] / "frames.jsonl").load()[0][0]
    out = tmp_path / "from_merged.npy"
    assert export_main(["--run", str(tmp_path / "merged"), "--frame", str(record["index"]), "--K",
                        "285,285,119.5,89.5", "--out", str(out)]) == 0
    expected = relabel_consecutive(read_label_png(shards[1] / record["prediction"]))
    assert np.array_equal(np.load(out, allow_pickle=True).item()["segmap"], expected)


def test_scene_points_agree_with_the_robot_clouds():
    """The kit has two back-projections (Scene.points in mm for the notebooks, the robot's in m)."""
    scene = Scene(rgb=np.zeros((3, 4, 3), np.uint8), depth=np.arange(12, dtype=np.float32).reshape(3, 4) * 100 + 500,
                  labels=np.ones((3, 4), np.int32), intrinsics=K_SMALL)
    cloud = robot.object_clouds(scene.labels, scene.depth, scene.intrinsics)[0]
    assert np.allclose(cloud.points * 1000.0, scene.points().reshape(-1, 3), rtol=1e-6)


# ------------------------------------------------------------------------------------------------
# The lesson's figures
# ------------------------------------------------------------------------------------------------

def test_figures_project_by_K_tag_the_backend_and_leave_out_walls():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from zisvfm_lite.viz import robot as robot_viz

    intr = Intrinsics(500.0, 400.0, 60.0, 40.0)
    uv = robot_viz.project([[0.1, -0.05, 1.0], [0.0, 0.0, 2.0]], intr)
    assert np.allclose(uv, [[110.0, 20.0], [60.0, 40.0]])  # u = fx X / Z + cx, v = fy Y / Z + cy
    cup = box_cloud(1, (0.06, 0.06, 0.0), (0.0, 0.0, 0.8))
    wall = box_cloud(2, (2.0, 1.0, 0.0), (0.0, -0.5, 2.5), step=0.05)
    grasps = robot.top_down_grasps([cup, wall])
    fig = robot_viz.show_object_clouds([cup, wall], grasps, source=True)
    ax = fig.axes[0]
    assert "STAND-IN" in ax.get_title()
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["object 1", "object 2: 2.0 m across, not drawn"]
    assert len(ax.collections) == 1  # only the cup's points
    assert ax.get_xlim()[1] - ax.get_xlim()[0] < 0.2  # the view is the cup's, not the wall's
    image = robot_viz.show_grasps_on_image(np.zeros((80, 120, 3), np.uint8), np.zeros((80, 120), int), grasps[:1],
                                           intr, source=False)
    assert "SAM + DINOv2" in image.axes[0].get_title()
    plt.close("all")
    text = robot_viz.graspnet_file_summary({"rgb": np.zeros((2, 3, 3), np.uint8),
                                            "depth": np.array([[0.5, 0.0, 1.25], [0.0, 0.0, 0.0]], np.float32),
                                            "segmap": np.array([[1, 0, 2], [0, 0, 0]], np.int32), "K": intr.matrix})
    assert "metres: 0.50 to 1.25 (66.7 % holes = 0)" in text and "objects 1..2 (2)" in text


def test_support_plane_description_says_which_side_it_is_seen_from():
    below = robot.SupportPlane(normal=np.array([0.0, -np.sqrt(0.5), -np.sqrt(0.5)]), offset=-0.5,
                               inlier_fraction=0.8, n_points=100)
    assert below.view_angle_deg == pytest.approx(45.0)
    assert str(below) == ("up in the camera frame: [0.0, -0.71, -0.71]; the camera looks 45 degrees down onto "
                                "the support (80 % of the background on it)")
    above = robot.SupportPlane(normal=np.array([0.0, 0.6, -0.8]), offset=-0.5, inlier_fraction=0.3, n_points=100)
    assert "seen from below" in str(above)


def test_a_graspnet_dict_of_the_wrong_type_or_keys_is_refused_by_name():
    with pytest.raises(TypeError, match="data: expected a dict"):
        robot.check_graspnet_dict([1, 2])
    with pytest.raises(ValueError, match=r"data: expected a dict with keys .* got \['depth'\]"):
        robot.check_graspnet_dict({"depth": np.zeros((2, 2))})
