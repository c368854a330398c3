"""Tests of the notebooks' figure and table functions (zisvfm_lite.viz)."""
import math
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from zisvfm_lite import evaluate_frame, find_union_masks  # noqa: E402
from zisvfm_lite.models.interfaces import PatchFeatures  # noqa: E402
from zisvfm_lite.lessons import experiments  # noqa: E402
from zisvfm_lite.viz import common, evaluation, interactive, stage1, stage2  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


# ----------------------------------------------------------------------------- common

def test_format_table_rounds_aligns_and_never_prints_negative_zero():
    text = common.format_table([{"name": "a", "x": -0.0004, "ok": True, "n": 3},
                                {"name": "long name", "x": 1.23456, "ok": False, "n": 12}],
                               ["x", "ok", "n"], index="name")
    lines = text.splitlines()
    assert lines[0].split() == ["name", "x", "ok", "n"]
    assert lines[2].split() == ["a", "0.000", "yes", "3"]
    assert lines[3].split()[-3:] == ["1.235", "no", "12"]
    assert lines[3].startswith("long name  ")                # text left-aligned
    assert lines[2].index("0.000") == lines[3].index("1.235")  # numbers right-aligned
    assert lines[2].rindex("3") == lines[3].rindex("2")
    assert "nan" in common.format_table([{"v": float("nan")}], ["v"])


def test_figure_saver_writes_only_with_an_output_dir(tmp_path):
    fig, _ = plt.subplots()
    interactive.FigureSaver(None).save(fig, "nothing")          # no folder: nothing written, no error
    saver = interactive.FigureSaver(tmp_path / "figs")
    saver.save(fig, "stage_1.gallery")
    assert (tmp_path / "figs" / "stage_1.gallery.png").stat().st_size > 0
    assert saver.saved == [tmp_path / "figs" / "stage_1.gallery.png"]
    with pytest.raises(ValueError, match="name"):
        saver.save(fig, "../escape")


def test_setup_notebook_fixes_seeds_and_threads():
    import cv2

    interactive.setup_notebook(seed=5)
    a = np.random.random(3)
    interactive.setup_notebook(seed=5)
    np.testing.assert_array_equal(a, np.random.random(3))
    assert cv2.getNumThreads() == 1


def test_backend_tag_follows_is_standin():
    class Fake:
        is_standin = True

    assert common.backend_tag(Fake()) == common.STANDIN_TAG
    assert common.backend_tag(False) == common.FOUNDATION_TAG
    assert common.titled("x", True).endswith(common.STANDIN_TAG)
    assert common.titled("x") == "x"
    with pytest.raises(TypeError, match="source"):
        common.backend_tag("standin")


def test_overlay_masks_tints_only_mask_pixels():
    image = np.full((6, 8, 3), 100, np.uint8)
    mask = np.zeros((1, 6, 8), bool)
    mask[0, 1:5, 2:6] = True
    out = common.overlay_masks(image, mask, alpha=0.5, colors=[[1.0, 0.0, 0.0]], outline=False)
    np.testing.assert_array_equal(out[~mask[0]], image[~mask[0]])
    # inside: 0.5 * 100/255 + 0.5 * (1, 0, 0), back to 8 bits
    np.testing.assert_array_equal(out[2, 3], [178, 50, 50])
    with pytest.raises(ValueError, match="masks"):
        common.overlay_masks(image, np.zeros((1, 5, 8), bool))


def test_instance_colors_are_distinct_for_twenty():
    colors = common.instance_colors(20)
    assert len({tuple(c) for c in np.round(colors, 6)}) == 20
    assert common.instance_colors(45).shape == (45, 3)


# ----------------------------------------------------------------------------- evaluation

def test_toy_example_matches_the_hand_computation():
    gt, pred = evaluation.toy_example()
    result = evaluate_frame(pred, gt)
    # Hand: pairs (gt1, pred1) 12 px, (gt2, pred2) 9 px, gt3 unmatched (F = 0);
    # predicted pixels 16 + 9 + 3 + 8 = 36, ground-truth pixels 12 + 12 + 10 = 34.
    p, r = 21 / 36, 21 / 34
    assert result["overlap_precision"] == pytest.approx(p)
    assert result["overlap_recall"] == pytest.approx(r)
    assert result["overlap_f"] == pytest.approx(2 * p * r / (p + r))
    assert result["f_at_075"] == pytest.approx(2 / 3)
    text = evaluation.toy_hand_computation(gt, pred)
    assert "21/36 = 0.583" in text and "21/34 = 0.618" in text and "2/3 = 0.667" in text
    m = evaluation.match(pred, gt)
    assert (0, 0) in m.pairs and (1, 1) in m.pairs
    assert m.f[0, 0] == pytest.approx(2 * 0.75 * 1.0 / 1.75)


def test_failure_cases_on_the_toy_example_and_a_merge():
    gt, pred = evaluation.toy_example()
    f = evaluation.failure_cases(pred, gt)
    assert f == {"over": [2], "under": [], "missed": [3], "false_positive": [4]}
    merged = np.where(np.isin(gt, [1, 2]), 7, 0)            # one prediction over objects 1 and 2
    f = evaluation.failure_cases(merged, gt)
    assert f["under"] == [(7, [1, 2])] and f["missed"] == [3] and f["over"] == []


def test_show_matching_outlines_one_cell_per_matched_pair():
    gt, pred = evaluation.toy_example()
    fig = evaluation.show_matching(gt, pred)
    rects = [p for p in fig.axes[2].patches]
    assert len(rects) == 3                                   # min(n_gt, n_pred) pairs
    # gt 3 is only assigned to pred 3 (F = 0): drawn grey and dashed, not as a red match
    assert [r.get_linestyle() for r in rects] == ["-", "-", "--"]
    assert "as good as unmatched" in evaluation.toy_hand_computation(gt, pred)


# ----------------------------------------------------------------------------- stage 1

def test_union_table_names_the_parts_of_a_union_mask():
    masks = np.zeros((3, 10, 10), bool)
    masks[0, :, :5] = True
    masks[1, :, 5:] = True
    masks[2] = masks[0] | masks[1]                           # exactly the union of 0 and 1
    report = find_union_masks(masks)
    assert stage1.union_table(report) == "mask   2 = 0 + 1   IoU 1.000"
    fig = stage1.show_union_masks(np.zeros((10, 10, 3), np.uint8), masks, report, source=True)
    assert common.STANDIN_TAG in fig._suptitle.get_text()
    assert [ax.get_title() for ax in fig.axes[1:3]] == ["= #0", "+ #1"]
    counts = stage1.algorithm1_counts(masks, report, masks[:2])
    assert counts.splitlines() == ["raw proposals:                3", "union masks removed (Part 1): 1",
                                   "after Part 1:                 2", "emptied by Part 2:            0",
                                   "independent masks M':         2"]


def test_point_grid_falls_back_to_sams_grid():
    class NoGrid:
        points_per_side = 4

    grid = stage1.generator_point_grid(NoGrid(), (40, 80))
    assert grid.shape == (16, 2)
    np.testing.assert_allclose(np.unique(grid[:, 0]), [10, 30, 50, 70])   # (i + 0.5) / 4 * 80
    assert "does not report" in stage1.point_status_table(NoGrid())


# ----------------------------------------------------------------------------- stage 2

def _features(grid=(2, 3), k=4, heads=2):
    n_p = grid[0] * grid[1]
    att = np.arange(heads * n_p, dtype=float).reshape(heads, n_p) + 1
    att /= att.sum(axis=1, keepdims=True)
    return PatchFeatures(att, np.ones((heads, n_p, 2)), grid, k, (grid[0] * k, grid[1] * k))


def test_patch_map_to_image_repeats_each_patch_and_crops_the_padding():
    f = _features()
    image = stage2.patch_map_to_image(np.arange(6), f, (7, 10))
    assert image.shape == (7, 10)
    assert image[0, 0] == 0 and image[3, 3] == 0 and image[0, 4] == 1 and image[0, 9] == 2
    assert image[4, 0] == 3 and image[6, 9] == 5


def test_stage2_figures_mark_the_background_patch_and_count_kept_masks():
    f = _features()
    rgb = np.zeros((7, 10, 3), np.uint8)
    fig = stage2.show_background_patch(rgb, f, np.ones(2), index=4, source=False)
    rect = fig.axes[0].patches[0]
    assert rect.get_xy() == (4 - 0.5, 4 - 0.5)               # patch 4 = row 1, col 1 of a 3-wide grid
    scores = np.array([0.2, 0.6, np.nan])
    fig = stage2.show_scores_vs_tau(scores, 0.47)
    assert "kept (green) 1 / removed (grey) 2" in fig.axes[0].get_title()
    text = str(stage2.weights_table([1.0, 2.0], [0.5, 0.25]))
    assert text.splitlines()[2].split() == ["head", "0", "1.00", "0.50"]        # two decimals: float32 values


# ----------------------------------------------------------------------------- stage 3

def test_edge_changes_counts_added_and_removed_pixels():
    prop = np.zeros((1, 5, 5), bool)
    prop[0, 1:4, 1:4] = True                                   # 9 px
    final = np.zeros((1, 5, 5), bool)
    final[0, 1:4, 2:5] = True                                  # shifted right by one
    (row,) = stage2.edge_change_table(prop, final).rows
    assert row == {"object": 0, "proposal px": 9, "prompted px": 9, "added": 3, "removed": 3, "IoU": 6 / 12}
    with pytest.raises(ValueError, match="final"):
        stage2.edge_change_table(prop, np.zeros((2, 5, 5), bool))


# ----------------------------------------------------------------------------- style: readable figures

def test_the_style_sets_a_resolution_and_fonts_readable_at_100_percent():
    rc = interactive.FIGURE_STYLE
    sizes = [v for k, v in rc.items() if k.endswith("size") and not k.startswith("figure.figsize")]
    assert min(sizes) * rc["figure.dpi"] / 72 >= common.MIN_TEXT_PX + 3        # 10 pt at 100 dpi = 13.9 px
    interactive.setup_notebook(0)
    assert {k: matplotlib.rcParams[k] for k in rc} == rc


def test_the_scene_gallery_draws_one_row_per_scene_and_refuses_none():
    from zisvfm_lite.scenes import generate_scene
    from zisvfm_lite.viz import data

    fig = data.show_scenes([generate_scene("tabletop_stacked", 1, size=(160, 120))] * 2)
    assert len([ax for ax in fig.axes if ax.images]) == 6
    assert [ax.get_ylabel() for ax in fig.axes if ax.get_label() == "<colorbar>"] == ["depth (mm)"] * 2
    with pytest.raises(ValueError, match="scenes"):
        data.show_scenes([])


def test_depth_panel_uses_viridis_with_holes_outside_the_colormap_and_a_mm_colour_bar():
    from zisvfm_lite.viz import data

    depth = np.full((10, 10), 1000.0)
    depth[:, 5:] = 2000.0
    depth[0, 0] = 0.0
    title, image, options = data.depth_panel(depth)
    assert options["cmap"].name.startswith("viridis") and "1.0 % holes (black)" in title
    assert image.mask[0, 0] and not image.mask[0, 1] and (options["vmin"], options["vmax"]) == data.depth_range(depth)
    fig = common.panels([(title, image, options)])[0]
    assert fig.axes[0].images[0].get_cmap().name.startswith("viridis") and fig.axes[1].get_ylabel() == "depth (mm)"


# ----------------------------------------------------------------------------- one palette, matched colours

def test_label_pictures_use_the_one_palette_with_a_black_background():
    labels = np.arange(25).reshape(5, 5)
    picture = common.label_image(labels)
    np.testing.assert_array_equal(picture[0, 0], [0, 0, 0])
    np.testing.assert_array_equal(picture.reshape(-1, 3)[1:21], common.LABEL_PALETTE)
    assert not (picture.reshape(-1, 3)[21:] == common.LABEL_PALETTE[:4]).all()     # repeats are jittered
    np.testing.assert_array_equal(common.overlay_labels(np.zeros((5, 5, 3), np.uint8), labels, alpha=1.0,
                                                        outline=False), picture)
    assert len({tuple(c) for c in np.round(common.instance_colors(20), 6)}) == 20


def test_predictions_take_the_colour_of_the_object_they_are_matched_to():
    gt, pred = evaluation.toy_example()
    colors = evaluation.matched_colors(pred, gt)
    gt_colors = common.label_colors(gt)
    np.testing.assert_array_equal(colors[1], gt_colors[1])
    np.testing.assert_array_equal(colors[2], gt_colors[2])
    # pred 3 is only assigned to gt 3 with F = 0, pred 4 is unmatched: neither looks like a ground-truth object
    for label in (3, 4):
        assert not any(np.allclose(colors[label], c) for c in gt_colors.values())
    assert not np.allclose(colors[3], colors[4])
    picture = common.label_image(pred, colors)
    np.testing.assert_array_equal(picture[0, 0], common.label_image(gt)[0, 0])   # both objects 1 drawn alike


# ----------------------------------------------------------------------------- printed numbers (issue 10)

def rounding_margin(value, digits: int = 1, scale: float = 1.0) -> float:
    """How far ``value * scale`` lies from the nearest rounding boundary of ``stable_format``, in units
    of its last printed digit (0 = on a boundary, 0.5 = as far as possible)."""
    number = float(value) * float(scale) * 10 ** int(digits)
    return abs(abs(number - math.floor(number)) - 0.5)


def test_stable_format_rounds_and_reports_its_margin():
    assert common.stable_format(0.1234, 1, 100) == "12.3"
    assert common.stable_format(-0.0004, 2) == "0.00"
    assert common.stable_format(float("nan")) == "nan" and common.stable_format(7, 0) == "7"
    assert rounding_margin(0.125, 2) == pytest.approx(0.0)
    assert rounding_margin(0.1234, 2) == pytest.approx(0.16)
    with pytest.raises(ValueError, match="digits"):
        common.stable_format(1.0, -1)


def test_rich_table_renders_html_and_prints_the_same_numbers_as_text():
    table = common.RichTable([{"method": "a<b", "P": 0.25, "n": 3}, {"method": "b", "P": "-", "n": 4}],
                             ["method", "P", "n"], digits=2, notes=["note x", "note x", "note y"])
    html = table._repr_html_()
    assert html.startswith("<table><tr><th style=\"text-align:left\">method</th>")
    assert '<td style="text-align:left">a&lt;b</td><td style="text-align:right">0.25</td>' in html
    assert html.count("note x") == 1 and not hasattr(table, "_repr_markdown_")
    text = repr(table)
    assert str(table) == text
    assert text.splitlines()[2].split() == ["a<b", "0.25", "3"] and text.endswith("note x\nnote y")


def test_stage2_printed_values_sit_away_from_rounding_boundaries():
    """Notebook 02 prints the stand-in's head entropies and weights and the background scores to two
    decimals. The exact values move by about 1e-6 with the CPU's SIMD kernels; a printed digit is stable
    when the value lies at least 0.01 of a last-digit unit (1e-4) from a rounding boundary."""
    from zisvfm_lite import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes.datasets import load_scenes, pick_scene

    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    result = ZISVFM(PipelineConfig(backend="standin"), verbose=False).segment(scene.rgb, scene.depth)
    similarity = np.asarray(result.similarity, float)
    values = (list(result.entropies) + list(result.weights) + [v for v in result.scores if np.isfinite(v)]
              + [similarity.min(), similarity.max()])
    fragile = [float(v) for v in values if rounding_margin(v, 2) < 0.01]
    assert not fragile, f"values printed to 2 decimals within 1e-4 of a rounding boundary: {fragile}"
    # The background patch l (printed as an index) is an argmin: its runner-up must not be a near tie.
    combined = np.sort(np.asarray(result.weights, float) @ np.asarray(result.features.attention, float))
    assert combined[1] - combined[0] > 1e-6 * max(abs(combined[0]), 1e-12)
    assert int(np.argmin(np.asarray(result.weights) @ result.features.attention)) == result.background_patch


# ----------------------------------------------------------------------------- exercises and scene choice

def test_real_model_exercises_say_why_they_did_not_run_and_the_tables_draw_what_they_get():
    from zisvfm_lite.viz import data

    scene = SimpleNamespace(rgb=None, depth=None, intrinsics=None)  # never read when the switch is off
    comparison = experiments.compare_backends(scene, use_real_models=False)
    assert comparison.counts == {} and comparison.skipped.startswith("real models not run: set use_real_models")
    assert data.backend_table(comparison).notes == [comparison.skipped]
    heads = experiments.foundation_head_weights(scene, use_real_models=False)
    assert heads.entropies is None and stage2.head_weights_table(heads).notes == [heads.skipped]
    counts = {"standin": {"raw": 9, "independent": 7, "kept": 5, "final": 4},
              "foundation": {"raw": 30, "independent": 12, "kept": 6, "final": 6}}
    lines = str(data.backend_table(experiments.BackendComparison(counts=counts))).splitlines()
    assert lines[2].split() == ["standin", "9", "7", "5", "4"]
    assert lines[3].split() == ["foundation", "30", "12", "6", "6"]
    table = stage2.head_weights_table(experiments.HeadWeights(np.array([1.0, 2.0]), np.array([0.75, 0.25])))
    assert str(table) == str(stage2.weights_table(np.array([1.0, 2.0]), np.array([0.75, 0.25])))


def test_union_demo_masks_are_eroded_unions_of_touching_objects_then_the_objects():
    from zisvfm_lite.scenes.datasets import load_scenes, pick_scene

    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    objects = scene.object_masks()
    demo = experiments.union_demo_masks(scene, max_unions=2, erode_px=0)
    n_unions = len(demo) - len(objects)
    assert 1 <= n_unions <= 2
    np.testing.assert_array_equal(demo[n_unions:], objects)
    for union in demo[:n_unions]:  # with no erosion, each is exactly the union of two objects
        parts = [k for k in range(len(objects)) if (union & objects[k]).any()]
        assert len(parts) == 2 and np.array_equal(union, objects[parts[0]] | objects[parts[1]])
    eroded = experiments.union_demo_masks(scene, max_unions=2, erode_px=1)
    assert all(e.sum() < u.sum() and not (e & ~u).any() for e, u in zip(eroded[:n_unions], demo[:n_unions]))
    single = SimpleNamespace(name="one", object_masks=lambda: objects[:1])
    with pytest.raises(ValueError, match="needs at least two labelled objects"):
        experiments.union_demo_masks(single)


def test_prompting_gain_evaluates_both_label_maps_and_the_table_prints_percent():
    from zisvfm_lite.scenes.datasets import load_scenes, pick_scene

    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    objects = scene.object_masks()
    result = SimpleNamespace(kept_proposals=objects[:-1], labels=scene.labels)  # M_o misses the last object
    gain = experiments.prompting_gain(scene, result)
    without, with_prompts = gain.values()
    assert with_prompts == evaluate_frame(scene.labels, scene.labels) and with_prompts["overlap_f"] == 1.0
    assert without["f_at_075"] == pytest.approx((len(objects) - 1) / len(objects))
    rows = str(stage2.prompting_gain_table(gain)).splitlines()
    assert rows[2].startswith("ZISVFM- (proposals M_o)") and rows[3].split()[-1] == "100.0"
    unlabelled = SimpleNamespace(name="x", labels=None)
    with pytest.raises(ValueError, match="has no labels"):
        experiments.prompting_gain(unlabelled, result)


def test_scene_choice_names_what_it_expected(tmp_path):
    from zisvfm_lite.scenes.datasets import load_scenes, pick_scene

    with pytest.raises(ValueError, match="scenes: expected 'bundled'"):
        load_scenes(str(tmp_path / "absent"))
    scenes = load_scenes("bundled")
    assert pick_scene(scenes) is scenes[0]
    with pytest.raises(ValueError, match=r"scene_name: expected one of \['"):
        pick_scene(scenes, "no such scene")
    with pytest.raises(ValueError, match="at least one scene"):
        pick_scene([])


# ----------------------------------------------------------------------------- sliders

def test_sliders_redraw_only_when_moved_and_print_a_fixed_sentence():
    pytest.importorskip("ipywidgets")

    masks = np.zeros((3, 6, 6), bool)
    masks[0, :2] = True
    masks[1, 2:4] = True
    masks[2, 4:] = True
    widget = interactive.tau_slider(np.zeros((6, 6, 3), np.uint8), masks, np.array([0.1, 0.5, 0.9]), 0.47)
    assert repr(widget) == "[tau slider over 3 stored scores: move it in JupyterLab]"
    slider, status, out = widget.children[0].children[0], widget.children[1], widget.children[2]
    assert status.value == "move a slider to redraw" and out.outputs == ()
    slider.value = 0.6
    assert status.value == "tau = 0.60: kept 2, removed 1"
    with pytest.raises(ValueError, match="scores"):
        interactive.tau_slider(np.zeros((6, 6, 3), np.uint8), masks, np.zeros(2))
    union = np.concatenate([masks[:2], (masks[0] | masks[1])[None]])
    widget = interactive.algorithm1_slider(np.zeros((6, 6, 3), np.uint8), union)
    theta, k_max = widget.children[0].children
    theta.value = 0.9
    assert widget.children[1].value == "theta = 0.90, k_max = 3: 1 of 3 masks are unions"
