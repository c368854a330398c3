"""Scene type, file loading, the synthetic renderer (against analytic oracles), the bundled
scenes (bit-for-bit regeneration), the gallery figure and the scenes report."""
from __future__ import annotations

import json

import cv2
import matplotlib
import numpy as np
import pytest
from PIL import Image

matplotlib.use("Agg")

from zisvfm_lite.scenes import (BUNDLED_DIR, Intrinsics, Scene, bundled_scenes, generate_scene, list_scenes_report,
                                load_scene, read_label, relabel_consecutive, save_scene)
from zisvfm_lite.scenes import synthetic
from zisvfm_lite.scenes.cli import scenes_main
from zisvfm_lite.scenes.synthetic import (BUNDLED, GENERATOR_VERSION, array_digest, bundled_arrays, camera_frame,
                                          make_spec, regenerate_bundled, render)


def _tiny_scene(h=6, w=8, labels=True):
    rgb = np.zeros((h, w, 3), np.uint8)
    rgb[..., 0] = 200  # red channel only: catches a BGR/RGB swap
    rgb[..., 2] = 10
    depth = np.full((h, w), 1000.0, np.float32)
    depth[0, 0] = 0.0
    lab = np.zeros((h, w), np.int32)
    lab[2:4, 2:4] = 1
    lab[4:, 5:] = 2
    return Scene(rgb=rgb, depth=depth, labels=lab if labels else None, name="tiny")


# ------------------------------------------------------------------------------------------
# Scene and Intrinsics
# ------------------------------------------------------------------------------------------

def test_scene_defaults_and_properties():
    scene = _tiny_scene()
    assert scene.intrinsics.defaulted and (scene.intrinsics.fx, scene.intrinsics.cx) == (570.0, 319.5)
    assert scene.num_objects == 2 and list(scene.object_ids) == [1, 2]
    masks = scene.object_masks()
    assert masks.shape == (2, 6, 8) and masks[0].sum() == 4 and masks[1].sum() == 6
    assert scene.depth.dtype == np.float32 and scene.labels.dtype == np.int32
    assert not scene.valid_depth[0, 0] and scene.valid_depth.sum() == 47


def test_intrinsics_matrix_points_and_scaling():
    k = Intrinsics(500.0, 400.0, 3.5, 2.5)
    assert not k.defaulted
    np.testing.assert_allclose(k.matrix, [[500, 0, 3.5], [0, 400, 2.5], [0, 0, 1]])
    scene = Scene(rgb=np.zeros((6, 8, 3), np.uint8), depth=np.full((6, 8), 2000.0), intrinsics=k)
    pts = scene.points()
    # pixel (row 0, col 0): x = (0 - 3.5) / 500 * 2000 = -14, y = (0 - 2.5) / 400 * 2000 = -12.5
    np.testing.assert_allclose(pts[0, 0], [-14.0, -12.5, 2000.0])
    half = Intrinsics(570, 570, 319.5, 239.5).scaled(0.5, 0.5)
    assert (half.fx, half.cx, half.cy) == (285.0, 159.5, 119.5)
    with pytest.raises(ValueError, match="fx"):
        Intrinsics(0.0, 1.0, 0.0, 0.0)


@pytest.mark.parametrize("kwargs, match", [
    (dict(rgb=np.zeros((4, 4, 3), np.float32)), "uint8"),
    (dict(depth=np.zeros((4, 5), np.float32)), "RGB image size"),
    (dict(depth=np.zeros((4, 4), np.uint8)), "16-bit"),
    (dict(depth=-np.ones((4, 4), np.float32)), ">= 0"),
    (dict(depth=np.zeros((4, 4, 3), np.float32)), "single-channel"),
    (dict(labels=-np.ones((4, 4), np.int32)), "labels"),
    (dict(labels=np.zeros((3, 4), np.int32)), "labels"),
])
def test_scene_rejects_bad_arrays(kwargs, match):
    args = dict(rgb=np.zeros((4, 4, 3), np.uint8), depth=np.zeros((4, 4), np.float32))
    args.update(kwargs)
    with pytest.raises(ValueError, match=match):
        Scene(**args)


def test_scene_nan_depth_is_a_hole():
    depth = np.full((4, 4), 800.0)
    depth[1, 1] = np.nan
    scene = Scene(rgb=np.zeros((4, 4, 3), np.uint8), depth=depth)
    assert scene.depth[1, 1] == 0 and scene.depth[0, 0] == 800


def test_relabel_consecutive_keeps_zero():
    out = relabel_consecutive(np.array([[0, 7, 7], [3, 0, 12]]))
    np.testing.assert_array_equal(out, [[0, 2, 2], [1, 0, 3]])
    np.testing.assert_array_equal(relabel_consecutive(np.array([[4, 4], [9, 9]])), [[1, 1], [2, 2]])


# ------------------------------------------------------------------------------------------
# Files: save / load round trip and loud errors
# ------------------------------------------------------------------------------------------

def test_save_load_round_trip_keeps_rgb_order(tmp_path):
    scene = _tiny_scene()
    paths = save_scene(scene, tmp_path, "t")
    assert Image.open(paths["rgb"]).getpixel((0, 0)) == (200, 0, 10)  # on disk it is RGB, not BGR
    back = load_scene(paths["rgb"], paths["depth"], paths["label"])
    assert back.name == "t" and back.source.dataset == "file"
    np.testing.assert_array_equal(back.rgb, scene.rgb)
    np.testing.assert_array_equal(back.depth, scene.depth)
    np.testing.assert_array_equal(back.labels, scene.labels)
    assert cv2.imread(str(paths["depth"]), cv2.IMREAD_UNCHANGED).dtype == np.uint16
    unlabelled = load_scene(paths["rgb"], paths["depth"])
    assert unlabelled.labels is None and unlabelled.num_objects == 0


def test_load_scene_depth_scale_and_float_depth(tmp_path):
    scene = _tiny_scene()
    paths = save_scene(scene, tmp_path, "t")
    assert load_scene(paths["rgb"], paths["depth"], depth_scale=0.25).depth[1, 1] == 250.0
    np.save(tmp_path / "d.npy", np.full((6, 8), 1.5e3, np.float32))
    assert load_scene(paths["rgb"], tmp_path / "d.npy").depth[3, 3] == 1500.0


def test_load_scene_errors_name_the_file(tmp_path):
    scene = _tiny_scene()
    paths = save_scene(scene, tmp_path, "t")
    with pytest.raises(FileNotFoundError, match="missing_rgb.png"):
        load_scene(tmp_path / "missing_rgb.png", paths["depth"])
    # RGB / depth size mismatch
    cv2.imwrite(str(tmp_path / "small_depth.png"), np.full((5, 8), 900, np.uint16))
    with pytest.raises(ValueError, match=r"small_depth.png.*8x6.*8x5"):
        load_scene(paths["rgb"], tmp_path / "small_depth.png")
    # 8-bit depth
    cv2.imwrite(str(tmp_path / "d8.png"), np.full((6, 8), 90, np.uint8))
    with pytest.raises(ValueError, match=r"d8.png.*16-bit"):
        load_scene(paths["rgb"], tmp_path / "d8.png")
    # colourised depth (3 channels)
    cv2.imwrite(str(tmp_path / "dc.png"), np.full((6, 8, 3), 90, np.uint8))
    with pytest.raises(ValueError, match="channels"):
        load_scene(paths["rgb"], tmp_path / "dc.png")
    # colour label picture instead of indices
    colours = np.zeros((6, 8, 3), np.uint8)
    colours[2:4, 2:4] = (255, 0, 0)
    Image.fromarray(colours).save(tmp_path / "lc.png")
    with pytest.raises(ValueError, match=r"lc.png.*colour"):
        load_scene(paths["rgb"], paths["depth"], tmp_path / "lc.png")
    # label of the wrong size
    Image.fromarray(np.zeros((6, 9), np.uint8)).save(tmp_path / "lw.png")
    with pytest.raises(ValueError, match="lw.png"):
        load_scene(paths["rgb"], paths["depth"], tmp_path / "lw.png")
    # grayscale image given as RGB
    Image.fromarray(np.zeros((6, 8), np.uint8)).save(tmp_path / "g.png")
    with pytest.raises(ValueError, match="3-channel"):
        load_scene(tmp_path / "g.png", paths["depth"])


def test_read_label_palette_16bit_and_gray_rgb(tmp_path):
    idx = np.array([[0, 3, 3], [0, 5, 0]], np.uint8)
    pal = Image.fromarray(idx, mode="P")
    pal.putpalette([0, 0, 0, 255, 0, 0, 0, 255, 0, 0, 0, 255, 9, 9, 9, 200, 100, 0] + [0] * 750)
    pal.save(tmp_path / "p.png")
    np.testing.assert_array_equal(read_label(tmp_path / "p.png"), idx)  # indices, not palette colours
    cv2.imwrite(str(tmp_path / "l16.png"), np.array([[0, 300], [1000, 0]], np.uint16))
    np.testing.assert_array_equal(read_label(tmp_path / "l16.png"), [[0, 300], [1000, 0]])
    Image.fromarray(np.repeat(idx[..., None], 3, axis=2)).save(tmp_path / "g3.png")
    np.testing.assert_array_equal(read_label(tmp_path / "g3.png"), idx)


# ------------------------------------------------------------------------------------------
# Synthetic renderer against analytic oracles
# ------------------------------------------------------------------------------------------

def _world_points(spec, depth):
    """Back-project a depth image with the spec's camera into world coordinates (independent
    of the renderer: plain pinhole maths)."""
    k = spec.intrinsics
    h, w = depth.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    right, down, forward = (np.array(a) for a in camera_frame(spec.camera_position, spec.camera_target))
    xn, yn = (u - k.cx) / k.fx, (v - k.cy) / k.fy
    rays = xn[..., None] * right + yn[..., None] * down + forward
    return np.asarray(spec.camera_position) + depth[..., None] * rays


@pytest.fixture(scope="module")
def stacked():
    spec = make_spec("tabletop_stacked", 1, size=(320, 240))
    return spec, render(spec)


def test_table_pixels_lie_on_the_table_plane(stacked):
    spec, out = stacked
    pts = _world_points(spec, out["depth"].astype(np.float64))
    table = (out["labels"] == 0) & (np.abs(pts[..., 0]) < 640) & (pts[..., 1] > -340) & (pts[..., 1] < 540) \
        & (np.abs(pts[..., 2]) < 30)
    assert table.sum() > 20000
    # depth is rounded to 1 mm; the plane z = 0 is hit at ~40-60 degrees, so |z| stays below 0.5 mm
    assert np.abs(pts[..., 2][table]).max() <= 0.5


def test_object_pixels_lie_on_their_primitive(stacked):
    spec, out = stacked
    pts = _world_points(spec, out["depth"].astype(np.float64))
    by_label = {o.label: o.primitives[0] for o in spec.objects if o.label > 0}
    ball = by_label[4]
    sel = out["labels"] == 4
    dist = np.linalg.norm(pts[sel] - np.asarray(ball.center), axis=1)
    assert sel.sum() > 500 and np.abs(dist - ball.radius).max() < 0.6
    top_box = by_label[2]  # stacked on box 1; the top face is what the camera sees most
    local = np.stack(top_box.local(tuple(pts[out["labels"] == 2].T)), axis=1)
    ratio = np.max(np.abs(local) / np.asarray(top_box.half), axis=1)
    assert np.abs(ratio - 1.0).max() < 0.03
    # the stack and the touching can are separate labels although they touch in 3-D
    assert {1, 2, 3} <= set(np.unique(out["labels"]))


def test_labels_exact_and_consecutive(stacked):
    spec, out = stacked
    ids = np.unique(out["labels"])
    assert list(ids) == list(range(spec.designed_objects + 1))
    assert out["depth"].min() > 0  # the room encloses the scene: every ray hits something


def test_generation_is_deterministic_and_seeded():
    a = generate_scene("floor_clutter", 9, size=(96, 72))
    b = generate_scene("floor_clutter", 9, size=(96, 72))
    c = generate_scene("floor_clutter", 10, size=(96, 72))
    for key in ("rgb", "depth", "labels"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))
    assert not np.array_equal(a.rgb, c.rgb)
    assert not a.intrinsics.defaulted and a.intrinsics.fx == pytest.approx(570 * 96 / 640)
    assert a.source.dataset == "synthetic" and "seed=9" in a.source.path


def test_generate_scene_rejects_bad_arguments():
    with pytest.raises(ValueError, match="recipe"):
        generate_scene("teapot", 1)
    with pytest.raises(ValueError, match="seed"):
        generate_scene("floor_clutter", -1)
    with pytest.raises(ValueError, match="size"):
        generate_scene("floor_clutter", 1, size=(4, 4))


def test_cos_sin_series_matches_math():
    import math

    for deg in (-179.0, -33.3, 0.0, 12.5, 45.0, 90.0, 137.0, 400.0):
        c, s = synthetic._cos_sin_deg(deg)
        assert c == pytest.approx(math.cos(math.radians(deg)), abs=1e-14)
        assert s == pytest.approx(math.sin(math.radians(deg)), abs=1e-14)


def test_structured_light_holes_sit_at_edges_and_noise_grows_with_depth():
    spec = make_spec("tabletop_structured_light", 3, size=(320, 240))
    out = render(spec)
    depth, clean, labels = out["depth"].astype(np.float64), out["depth_clean"], out["labels"]
    holes = depth == 0
    edges = np.zeros_like(holes)
    jump = np.abs(np.diff(clean, axis=1)) > 20
    edges[:, 1:] |= jump
    edges[:, :-1] |= jump
    edges = cv2.dilate(edges.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    interior = ~edges & (labels != 1)  # label 1 is the reflective bag, which has holes of its own
    interior[:, :8] = interior[:, -4:] = False
    interior[-4:, :] = False
    assert holes[edges].mean() > 10 * holes[interior].mean()
    bag = labels == 1
    assert holes[bag].mean() > 0.05  # the shiny bag loses depth on highlights / patches
    valid = ~holes & ~edges
    error = depth - clean
    near = valid & (clean < 900)
    far = valid & (clean > 1500)
    assert np.abs(error[near]).max() < 0.02 * clean[near].max()
    assert error[far].std() > 1.5 * error[near].std()  # noise ~ z^2


def test_flat_scene_card_is_almost_invisible_in_depth():
    spec = make_spec("flat_and_thin", 4, size=(320, 240))
    out = render(spec)
    pts = _world_points(spec, out["depth"].astype(np.float64))
    card = out["labels"] == 3
    pen = out["labels"] == 1
    assert card.sum() > 100 and pen.sum() > 30
    assert np.abs(pts[..., 2][card]).max() <= 2.6  # 2 mm above the table, 1 mm depth rounding
    assert np.abs(pts[..., 2][pen]).max() <= 10.6  # pen of radius 5 mm lying on the table
    # stacked cereal boxes: one flat top in depth, two labels in RGB
    top, bottom = out["labels"] == 5, out["labels"] == 4
    assert top.sum() > 1000 and bottom.sum() > 300
    assert np.abs(pts[..., 2][top].max() - 120.0) < 1.0


# ------------------------------------------------------------------------------------------
# Bundled scenes
# ------------------------------------------------------------------------------------------

def _manifest():
    path = BUNDLED_DIR / "scenes.json"
    if not path.is_file():
        pytest.fail(f"{path} missing: run python -m zisvfm_lite scenes --regenerate")
    return json.loads(path.read_text())


def test_bundled_manifest_matches_generator():
    manifest = _manifest()
    assert manifest["generator_version"] == GENERATOR_VERSION
    names = [s["name"] for s in manifest["scenes"]]
    assert names == list(BUNDLED) and 4 <= len(names) <= 6
    for entry in manifest["scenes"]:
        assert (entry["recipe"], entry["seed"]) == BUNDLED[entry["name"]]
        assert entry["num_objects"] == entry["designed_objects"] >= 5
    total = sum(p.stat().st_size for p in BUNDLED_DIR.iterdir())
    assert total < 10 * 1024 * 1024


def test_bundled_scenes_regenerate_bit_for_bit():
    manifest = {s["name"]: s for s in _manifest()["scenes"]}
    scenes = {s.name: s for s in bundled_scenes()}
    assert set(scenes) == set(BUNDLED)
    for name in BUNDLED:
        arrays = bundled_arrays(name)
        stored = scenes[name]
        np.testing.assert_array_equal(stored.rgb, arrays["rgb"])
        np.testing.assert_array_equal(stored.depth.astype(np.uint16), arrays["depth"])
        np.testing.assert_array_equal(stored.labels, arrays["label"])
        for key in ("rgb", "depth", "label"):
            assert array_digest(arrays[key]) == manifest[name]["sha256"][key], (name, key)
        assert not stored.intrinsics.defaulted and stored.intrinsics.fx == 570.0


def test_regenerate_bundled_into_tmp(tmp_path):
    manifest = regenerate_bundled(tmp_path, names=["floor_clutter"])
    entry = manifest["scenes"][0]
    assert entry["name"] == "floor_clutter" and (tmp_path / "scenes.json").is_file()
    fresh = load_scene(tmp_path / "floor_clutter_rgb.png", tmp_path / "floor_clutter_depth.png",
                       tmp_path / "floor_clutter_label.png")
    committed = load_scene(BUNDLED_DIR / "floor_clutter_rgb.png", BUNDLED_DIR / "floor_clutter_depth.png",
                           BUNDLED_DIR / "floor_clutter_label.png")
    for key in ("rgb", "depth", "labels"):
        np.testing.assert_array_equal(getattr(fresh, key), getattr(committed, key))


def test_synthetic_cli_renders_a_recipe(tmp_path):
    assert scenes_main(["--recipe", "floor_clutter", "--seed", "2", "--size", "80", "60",
                        "--out", str(tmp_path)]) == 0
    scene = load_scene(tmp_path / "floor_clutter_2_rgb.png", tmp_path / "floor_clutter_2_depth.png",
                       tmp_path / "floor_clutter_2_label.png")
    assert scene.shape == (60, 80) and scene.num_objects > 3


# ------------------------------------------------------------------------------------------
# Gallery and report
# ------------------------------------------------------------------------------------------

def test_stress_recipe_is_seeded_and_has_the_cases_real_frames_show():
    """The stand-ins' tuning set: the same seed renders the same arrays, another seed other
    arrays; the cases of real frames are there (far wall at ~9 m with depth, touching
    balls, a ball on a box, thin / dark / reflective objects, missing depth)."""
    from zisvfm_lite.scenes.synthetic import STRESS

    assert {recipe for recipe, _ in STRESS.values()} == {"household_clutter", "fruit_on_dark_table"}
    assert len(STRESS) >= 6
    spec = make_spec("household_clutter", 1, (160, 120))
    a, b = render(spec), render(make_spec("household_clutter", 1, (160, 120)))
    assert all(np.array_equal(a[k], b[k]) for k in ("rgb", "depth", "labels"))
    assert not np.array_equal(a["depth"], render(make_spec("household_clutter", 2, (160, 120)))["depth"])
    kinds = " | ".join(o.kind for o in spec.objects)
    for case in ("wall at ~9 m", "touching", "ball on the box", "pen", "card", "dark box", "shiny bag"):
        assert case in kinds, case
    assert a["depth"].max() > 8000 and spec.max_range_mm == 10000.0     # far depth is measured
    assert 0.01 < np.mean(a["depth"] == 0) < 0.2                        # holes, not an empty frame
    assert int(a["labels"].max()) == spec.designed_objects


def test_fruit_on_dark_table_has_piles_stacks_dark_objects_and_a_table_edge():
    """The second stress recipe: seeded, every case named, the balls of the pile touch (the
    gap between two neighbours is closed to rounding), and its sensor blurs the disparity."""
    from zisvfm_lite.scenes.synthetic import Sphere

    spec = make_spec("fruit_on_dark_table", 1, (160, 120))
    a, b = render(spec), render(make_spec("fruit_on_dark_table", 1, (160, 120)))
    assert all(np.array_equal(a[k], b[k]) for k in ("rgb", "depth", "labels"))
    kinds = " | ".join(o.kind for o in spec.objects)
    for case in ("touching pile", "ball resting on the low box", "low box against the tall box",
                 "dark box on dark table", "dark binder", "marker", "sheet (3 mm)", "front edge"):
        assert case in kinds, case
    assert spec.disparity_window == 7 and spec.sensor == "structured_light"
    balls = [o.primitives[0] for o in spec.objects if "pile" in o.kind]
    assert len(balls) >= 5 and all(isinstance(p, Sphere) for p in balls)
    def touches(p, q):
        gap = sum((p.center[i] - q.center[i]) ** 2 for i in range(3)) ** 0.5 - p.radius - q.radius
        return abs(gap) <= 1e-6                                # in contact
    assert all(any(touches(p, q) for q in balls if q is not p) for p in balls)
    assert int(a["labels"].max()) == spec.designed_objects


def test_disparity_window_mean_is_exact_and_only_over_valid_pixels():
    """The block-matching blur: the mean over the valid pixels of the window, invalid pixels
    stay 0; a constant stays constant; a step is smeared over the window width only."""
    from zisvfm_lite.scenes.synthetic.raycast import _window_mean

    values = np.full((9, 12), 4.0)
    valid = np.ones((9, 12), bool)
    valid[4, 5] = False
    values[4, 5] = 1000.0                                  # ignored: not valid
    out = _window_mean(values, valid, 5)
    assert out[4, 5] == 0.0 and np.all(out[valid] == 4.0)
    step = np.where(np.arange(12)[None, :] < 6, 10.0, 20.0) * np.ones((9, 1))
    out = _window_mean(step, np.ones((9, 12), bool), 3)
    assert np.all(out[:, :5] == 10.0) and np.all(out[:, 7:] == 20.0)
    assert np.allclose(out[:, 5], 40.0 / 3.0) and np.allclose(out[:, 6], 50.0 / 3.0)


def test_calibrated_sensor_has_correlated_noise_and_fine_steps():
    """The tuning set's sensor (noise shared over a 9 px window, 1/32 px disparity), at
    640x480: on smooth surfaces neighbouring depths differ by 1 mm (median) and rarely by
    8 mm or more, where the white 1/8 px sensor the bundled structured-light scene keeps
    differs by 2 mm and jumps three times as often; its runs of equal depth are short
    (dithered, like the real frames). The defaults leave the bundled sensor as it was."""
    import dataclasses

    from zisvfm_lite.scenes.synthetic import SceneSpec
    from zisvfm_lite.standins.geometry import equal_neighbour_run

    spec = make_spec("fruit_on_dark_table", 0)
    assert (spec.noise_window, spec.subpixel) == (9, 32)
    white = dataclasses.replace(spec, noise_window=0, subpixel=8)

    def steps(depth):
        d = depth.astype(np.int64)
        a, b = d[:, :-1], d[:, 1:]
        same = (a > 0) & (b > 0) & (np.abs(a - b) < 0.01 * np.maximum(a, b))
        return np.abs(a - b)[same]

    calibrated = render(spec)["depth"]
    fine, coarse = steps(calibrated), steps(render(white)["depth"])
    assert np.median(fine) <= 1 < 2 <= np.median(coarse)
    assert np.mean(fine >= 8) < 0.5 * np.mean(coarse >= 8)
    assert equal_neighbour_run(calibrated) < 4.0
    assert SceneSpec.__dataclass_fields__["noise_window"].default == 0
    assert SceneSpec.__dataclass_fields__["subpixel"].default == 8


def test_calibrated_colour_sensor_adds_4_2_0_chroma_noise_and_keeps_luma():
    """The tuning set's colour camera: Cb / Cr noise drawn per 2 x 2 block (YCbCr 4:2:0), so the
    offset it adds is the same on the 4 pixels of a block (where nothing clips), leaves the
    BT.601 luma unchanged up to the rounding to 8 bits, has the deviation asked for in R
    (1.402 sigma), and comes from its own random stream (the depth does not change)."""
    import dataclasses

    from zisvfm_lite.scenes.synthetic import SceneSpec
    from zisvfm_lite.scenes.synthetic.stress import CALIBRATED_CHROMA_NOISE

    spec = make_spec("fruit_on_dark_table", 0, (160, 120))
    assert spec.chroma_noise == CALIBRATED_CHROMA_NOISE == 1.5
    noisy, clean = render(spec), render(dataclasses.replace(spec, chroma_noise=0.0))
    assert np.array_equal(noisy["depth"], clean["depth"])
    offset = noisy["rgb"].astype(np.int64) - clean["rgb"].astype(np.int64)
    unclipped = np.all((clean["rgb"] > 8) & (clean["rgb"] < 247), axis=2)
    blocks = offset.reshape(60, 2, 80, 2, 3).transpose(0, 2, 1, 3, 4).reshape(60, 80, 4, 3)
    whole = unclipped.reshape(60, 2, 80, 2).transpose(0, 2, 1, 3).reshape(60, 80, 4).all(axis=2)
    assert whole.mean() > 0.9
    assert np.all(blocks[whole] == blocks[whole][:, :1])               # one offset per 2 x 2 block
    luma = offset[unclipped] @ np.array([0.299, 0.587, 0.114])
    assert np.abs(luma).max() <= 0.5 + 1e-9
    assert 1.7 < offset[unclipped][:, 0].std() < 2.5                   # 1.402 x 1.5 = 2.1
    assert SceneSpec.__dataclass_fields__["chroma_noise"].default == 0.0


def test_the_scenes_command_runs_without_warnings_and_offers_the_synthetic_options():
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-W", "error", "-m", "zisvfm_lite", "scenes", "--help"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "RuntimeWarning" not in out.stderr
    assert all(option in out.stdout for option in ("--regenerate", "--check-bundled", "--recipe", "--check ROOT"))


def test_list_scenes_report(tmp_path):
    save_scene(_tiny_scene(), tmp_path / "mine", "probe")
    text = list_scenes_report([str(tmp_path / "mine"), str(tmp_path / "absent")])
    for name in BUNDLED:
        assert name in text
    assert "floor_clutter" in text and "12 objects" in text
    assert "probe" in text and "2 objects" in text
    assert "absent" in text and "does not exist" in text
