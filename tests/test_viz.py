"""Tests of the notebooks' figure and table functions (zisvfm_lite.viz)."""
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from zisvfm_lite import METRIC_KEYS, evaluate_frame  # noqa: E402
from zisvfm_lite.models.interfaces import PatchFeatures  # noqa: E402
from zisvfm_lite.reproduce import exercises, experiments  # noqa: E402
from zisvfm_lite.viz import common, evaluation, stage1, stage2, stage3  # noqa: E402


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
    common.FigureSaver(None).save(fig, "nothing")          # no folder: nothing written, no error
    saver = common.FigureSaver(tmp_path / "figs")
    saver.save(fig, "stage_1.gallery")
    assert (tmp_path / "figs" / "stage_1.gallery.png").stat().st_size > 0
    assert saver.saved == [tmp_path / "figs" / "stage_1.gallery.png"]
    with pytest.raises(ValueError, match="name"):
        saver.save(fig, "../escape")


def test_setup_notebook_fixes_seeds_and_threads():
    import cv2

    common.setup_notebook(seed=5)
    a = np.random.random(3)
    common.setup_notebook(seed=5)
    np.testing.assert_array_equal(a, np.random.random(3))
    assert cv2.getNumThreads() == 1


def test_backend_tag_follows_is_standin():
    class Fake:
        is_standin = True

    assert common.backend_tag(Fake()) == common.STANDIN_TAG
    assert common.backend_tag(False) == common.FOUNDATION_TAG
    assert common.titled("x", True).endswith(common.STANDIN_TAG)
    assert common.titled("x") == "x"
    with pytest.raises(ValueError, match="source"):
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
    report = stage1.union_report(masks)
    assert stage1.union_table(report) == "mask   2 = 0 + 1   IoU 1.000"
    fig = stage1.show_union_masks(np.zeros((10, 10, 3), np.uint8), masks, report, source=True)
    assert common.STANDIN_TAG in fig._suptitle.get_text()
    assert [ax.get_title() for ax in fig.axes[1:3]] == ["= #0", "+ #1"]
    counts = stage1.algorithm1_counts(masks, report, masks[:2])
    assert "union masks removed (Part 1): 1" in counts and "independent masks M':        2" in counts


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
    text = stage2.weights_table([1.0, 2.0], [0.5, 0.25])
    assert text.splitlines()[2].split() == ["head", "0", "1.00", "0.50"]        # two decimals: float32 values


# ----------------------------------------------------------------------------- stage 3

def test_edge_changes_counts_added_and_removed_pixels():
    prop = np.zeros((1, 5, 5), bool)
    prop[0, 1:4, 1:4] = True                                   # 9 px
    final = np.zeros((1, 5, 5), bool)
    final[0, 1:4, 2:5] = True                                  # shifted right by one
    (row,) = stage3.edge_changes(prop, final)
    assert row == {"object": 0, "proposal px": 9, "prompted px": 9, "added": 3, "removed": 3, "IoU": 6 / 12}
    with pytest.raises(ValueError, match="final"):
        stage3.edge_changes(prop, np.zeros((2, 5, 5), bool))


# ----------------------------------------------------------------------------- ablations / reproduce
# One stand-in run on two small synthetic scenes, shared by the tests below.

@pytest.fixture(scope="module")
def small_runs():
    import cv2

    from zisvfm_lite import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes import generate_scene

    cv2.setNumThreads(1)
    scenes = [generate_scene("tabletop_stacked", 1, size=(160, 120)),
              generate_scene("floor_clutter", 5, size=(160, 120))]
    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    return model, scenes, experiments.evaluate_scenes(model, scenes)


def _summary_of(model_config_changes, small_runs):
    from zisvfm_lite import ZISVFM
    from zisvfm_lite.evaluation.metrics import summarize

    model, scenes, _ = small_runs
    variant = ZISVFM(model.config, backends=model.backends, verbose=False, **model_config_changes)
    return summarize([evaluate_frame(variant.segment(s.rgb, s.depth).labels, s.labels) for s in scenes])


def test_tau_sweep_and_weighting_rows_equal_full_pipeline_runs(small_runs):
    from zisvfm_lite.viz import ablations

    model, _, evaluations = small_runs
    sweep = experiments.scene_tau_sweep(model, evaluations, taus=(0.2, 0.47))
    assert isinstance(sweep, experiments.TauSweepResult) and list(sweep) == [0.2, 0.47]
    assert sweep[0.47] == pytest.approx(_summary_of({"point_prompts": False}, small_runs))
    assert sweep[0.2] == pytest.approx(_summary_of({"point_prompts": False, "tau": 0.2}, small_runs))
    weighting = experiments.entropy_weighting_ablation(model, evaluations)
    assert list(weighting) == ["w/o", "w"] and weighting["w"] is weighting.weighted
    assert weighting["w"] == pytest.approx(sweep[0.47])
    assert weighting["w/o"] == pytest.approx(_summary_of({"point_prompts": False, "entropy_weighting": False},
                                                         small_runs))
    assert ablations.best_tau({0.1: {"overlap_f": 0.5}, 0.3: {"overlap_f": 0.7}, 0.5: {"overlap_f": 0.7}}) == 0.3


def test_prompt_variants_reproduce_the_pipelines_prompts(small_runs):
    from zisvfm_lite.evaluation.metrics import summarize

    model, _, evaluations = small_runs
    e = evaluations[0]
    variants = experiments.prompt_variants(model, e.scene.rgb, e.result.kept_proposals, ("kmedoids", "box"))
    np.testing.assert_array_equal(variants["kmedoids"].masks, e.result.final_masks)
    assert variants["box"].points == [] and variants["box"].boxes.shape == (len(e.result.kept_proposals), 4)
    table = experiments.prompt_ablation(model, evaluations, ("kmedoids",))
    assert table["kmedoids"] == pytest.approx(summarize([x.metrics for x in evaluations]))


def test_tau_sweep_results_in_memory_and_stored_have_one_form():
    from zisvfm_lite import viz

    stored = {"taus": [0.2, 0.5], "metrics": {k: [0.25, 0.75] for k in METRIC_KEYS}, "n_frames": 3}
    sweep = experiments.TauSweepResult.from_stored(stored)
    assert list(sweep) == [0.2, 0.5] and sweep[0.5] == {k: 0.75 for k in METRIC_KEYS}
    assert sweep == {0.2: {k: 0.25 for k in METRIC_KEYS}, 0.5: {k: 0.75 for k in METRIC_KEYS}}
    assert viz.best_tau(sweep) == 0.5 and "25.0" in viz.tau_table(sweep, every=1)   # in percent
    assert "75.0" in viz.tau_table(sweep, every=1)
    with pytest.raises(ValueError, match="summaries"):
        experiments.TauSweepResult((0.1, 0.2), ({},))
    # One tau_sweep in the package: the stored one; viz draws, it runs no sweep of its own.
    assert not hasattr(viz, "tau_sweep") and not hasattr(viz.ablations, "tau_sweep")


def test_comparison_table_marks_sources_and_missing_values():
    from zisvfm_lite.viz import ablations

    ours = {"w": {"overlap_precision": 0.5, "overlap_recall": 0.25, "overlap_f": 1 / 3}}
    paper = {"w": ablations.published_table("IV", "ocid", "w"), "x": {}}
    text = ablations.comparison_table(ours, paper, ablations.OVERLAP_KEYS, paper_label="paper, OCID")
    lines = text.splitlines()
    assert lines[2].split() == ["this", "run", "w", "50.0", "25.0", "33.3"]
    assert lines[3].split() == ["paper,", "OCID", "w", "90.8", "85.7", "88.2"]   # Table IV, OCID, "w"
    assert len(lines) == 4                                                   # the empty row is left out
    assert ablations.published_table("IV", "nowhere", "w") == {}


def test_run_methods_writes_resumable_runs_and_their_tau_sweep(small_runs, tmp_path):
    from zisvfm_lite.scenes import save_scene
    from zisvfm_lite.viz import reproduce

    model, scenes, evaluations = small_runs
    for s in scenes:
        save_scene(s, tmp_path / "data")
    runs = reproduce.run_methods("folder", tmp_path / "data", ["zisvfm-"], tmp_path / "runs", model.config,
                                 taus="0.2,0.47", backends=model.backends)
    sweep = reproduce.sweep_from_run(runs["zisvfm-"])
    assert sorted(sweep) == [0.2, 0.47]
    # The runner re-read the scenes from PNG (depth rounded to whole mm), so compare with the same files.
    from zisvfm_lite.scenes import open_dataset

    reread = experiments.evaluate_scenes(model, list(open_dataset("folder", tmp_path / "data")))
    in_memory = experiments.scene_tau_sweep(model, reread, (0.47,))[0.47]
    assert sweep[0.47] == pytest.approx({k: v for k, v in in_memory.items()
                                         if k in sweep[0.47]})
    table = reproduce.results_table(runs)
    markdown, text = table._repr_markdown_(), repr(table)
    assert "| ZISVFM- | folder | 2 | stand-in |" in markdown and "|---|" in markdown
    assert "ZISVFM-" in text and "|" not in text and text.count("stand-in models, not the paper's") == 1
    assert text.count("reports no numbers") == 1 and "(all rows)" in text
    assert "reports no numbers for 'folder'" in repr(reproduce.published_reference("folder"))
    assert "published, Table I (OCID" in repr(reproduce.published_reference("ocid"))
    assert "overlap F peaks at tau = " in reproduce.sweep_summary(runs)
    with pytest.raises(ValueError, match="methods"):
        reproduce.run_methods("folder", tmp_path / "data", ["zisvfm+"], tmp_path / "runs", model.config)


# ----------------------------------------------------------------------------- style: readable figures

def _scene(name="tabletop_stacked", seed=1):
    from zisvfm_lite.scenes import generate_scene

    return generate_scene(name, seed, size=(160, 120))


def _figures():
    """One figure of each kind the lessons draw (those that need no model run)."""
    from zisvfm_lite.scenes import scene_gallery
    from zisvfm_lite.viz import ablations, data

    common.setup_notebook(0)
    gt, pred = evaluation.toy_example()
    masks = np.zeros((3, 10, 10), bool)
    masks[0, :, :5] = True
    masks[1, :, 5:] = True
    masks[2] = masks[0] | masks[1]
    image = np.zeros((10, 10, 3), np.uint8)
    sweep = {t: {k: 0.5 for k in ablations.OVERLAP_KEYS + ablations.BOUNDARY_KEYS} for t in (0.1, 0.47, 0.9)}
    scene = _scene()
    return {
        "matching": evaluation.show_matching(gt, pred),
        "boundaries": evaluation.show_boundaries(gt, pred),
        "union_masks": stage1.show_union_masks(image, masks, stage1.union_report(masks), source=True),
        "proposal_gallery": stage1.show_proposal_gallery(image, masks, source=True),
        "overlap_removal": stage1.show_overlap_removal(image, masks[:2], masks[:2], source=True),
        "attention_heads": stage2.show_attention_heads(np.zeros((8, 12, 3), np.uint8), _features(), [1.0, 2.0],
                                                       [0.5, 0.25], source=True),
        "entropy_weights": stage2.show_entropy_weights([1.0, 2.0], [0.5, 0.25], _features(), source=True),
        "scores_vs_tau": stage2.show_scores_vs_tau(np.array([0.2, 0.6, 0.3]), 0.47, source=True),
        "tau_sweep": ablations.show_tau_sweep(sweep, note="a footnote that is long enough to wrap " * 4, source=True),
        "comparison": ablations.show_comparison({"w": sweep[0.47]}, {}, ablations.OVERLAP_KEYS, "Table IV",
                                                "this run", "paper", source=True),
        "scene": data.show_scene(scene),
        "label_convention": data.show_label_convention(scene),
        "gallery": scene_gallery([scene], colorbars=True),
        "failure_cases": evaluation.show_failure_cases(
            experiments.SceneEvaluation(scene, SimpleNamespace(labels=np.where(scene.labels == 1, 0, scene.labels),
                                                               is_standin=True), metrics={})),
    }


@pytest.fixture(scope="module")
def lesson_figures():
    figures = _figures()
    yield figures
    plt.close("all")


def test_the_style_sets_a_resolution_and_fonts_readable_at_100_percent():
    from zisvfm_lite.viz import style

    rc = style.figure_style()
    sizes = [v for k, v in rc.items() if k.endswith("size") and not k.startswith("figure.figsize")]
    assert min(sizes) * rc["figure.dpi"] / 72 >= style.MIN_TEXT_PX + 3        # 10 pt at 100 dpi = 13.9 px
    with pytest.raises(ValueError, match="dpi"):
        style.figure_style(30)


@pytest.mark.parametrize("name", ["matching", "boundaries", "union_masks", "proposal_gallery", "overlap_removal",
                                  "attention_heads", "entropy_weights", "scores_vs_tau", "tau_sweep", "comparison",
                                  "scene", "label_convention", "gallery", "failure_cases"])
def test_every_text_of_a_lesson_figure_is_at_least_10_px_and_fits_the_output_area(lesson_figures, name):
    from zisvfm_lite.viz import style

    fig = lesson_figures[name]
    small = [(t, round(px, 1)) for t, px in style.text_sizes_px(fig) if px < style.MIN_TEXT_PX * 1.35]
    assert not small, f"{name}: texts under 13.5 px (10 pt at 100 dpi): {small}"
    assert fig.get_figwidth() <= style.MAX_FIGURE_WIDTH_IN + 1e-9, f"{name}: {fig.get_figwidth()} in wide"


@pytest.mark.parametrize("name", ["attention_heads", "proposal_gallery", "union_masks", "gallery", "matching",
                                  "failure_cases"])
def test_titles_do_not_overlap_other_axes_or_titles(lesson_figures, name):
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    fig = lesson_figures[name]
    canvas = FigureCanvasAgg(fig)          # the figure may have been closed by pyplot already
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = []
    for ax in fig.axes:
        if ax.get_title():
            boxes.append((ax, ax.title.get_window_extent(renderer)))
    images = [ax for ax in fig.axes if ax.images]
    for ax, box in boxes:
        for other in images:
            if other is not ax:
                assert not box.overlaps(other.get_window_extent(renderer)), \
                    f"{name}: the title {ax.get_title()!r} runs into another panel"
        for other, other_box in boxes:
            if other is not ax:
                assert not box.overlaps(other_box), f"{name}: titles {ax.get_title()!r} / {other.get_title()!r} overlap"


def test_scene_gallery_has_colour_bars_with_units():
    from zisvfm_lite.scenes import scene_gallery

    fig = scene_gallery([_scene()], colorbars=True)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "depth (mm)" in labels and "object id" in labels


def test_depth_panel_uses_viridis_with_holes_outside_the_colormap_and_a_mm_colour_bar():
    from zisvfm_lite.viz import data

    depth = np.full((10, 10), 1000.0)
    depth[:, 5:] = 2000.0
    depth[0, 0] = 0.0
    fig, ax = plt.subplots()
    image = data.show_depth(ax, depth)
    assert image.get_cmap().name.startswith("viridis") and "holes (black)" in ax.get_title()
    assert fig.axes[1].get_ylabel() == "depth (mm)"


# ----------------------------------------------------------------------------- one palette, matched colours

def test_viz_and_scenes_draw_labels_with_the_same_palette():
    from zisvfm_lite.scenes import colorize_labels

    labels = np.arange(25).reshape(5, 5)
    np.testing.assert_array_equal(common.label_image(labels), colorize_labels(labels))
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

def test_stable_format_rounds_and_reports_its_margin():
    from zisvfm_lite.viz import style

    assert style.stable_format(0.1234, 1, 100) == "12.3"
    assert style.stable_format(-0.0004, 2) == "0.00"
    assert style.stable_format(float("nan")) == "nan" and style.stable_format(7, 0) == "7"
    assert style.rounding_margin(0.125, 2) == pytest.approx(0.0)
    assert style.rounding_margin(0.1234, 2) == pytest.approx(0.16)
    with pytest.raises(ValueError, match="digits"):
        style.stable_format(1.0, -1)


def test_rich_table_renders_markdown_and_prints_the_same_numbers_as_text():
    table = common.RichTable([{"method": "a", "P": 0.25, "n": 3}, {"method": "b", "P": "-", "n": 4}],
                             ["method", "P", "n"], digits=2, notes=["note x", "note x", "note y"])
    markdown = table._repr_markdown_()
    assert markdown.splitlines()[:3] == ["| method | P | n |", "|---|---:|---:|", "| a | 0.25 | 3 |"]
    assert markdown.count("note x") == 1
    text = repr(table)
    assert text.splitlines()[2].split() == ["a", "0.25", "3"] and text.endswith("note x\nnote y")


def test_stage2_printed_values_sit_away_from_rounding_boundaries():
    """Notebook 02 prints the stand-in's head entropies and weights and the background scores to two
    decimals. The exact values move by about 1e-6 with the CPU's SIMD kernels; a printed digit is stable
    when the value lies at least 0.01 of a last-digit unit (1e-4) from a rounding boundary."""
    from zisvfm_lite import PipelineConfig, ZISVFM
    from zisvfm_lite.scenes.selection import load_scenes, pick_scene
    from zisvfm_lite.viz import style

    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    result = ZISVFM(PipelineConfig(backend="standin"), verbose=False).segment(scene.rgb, scene.depth)
    similarity = np.asarray(result.similarity, float)
    values = (list(result.entropies) + list(result.weights) + [v for v in result.scores if np.isfinite(v)]
              + [similarity.min(), similarity.max()])
    fragile = [float(v) for v in values if style.rounding_margin(v, 2) < 0.01]
    assert not fragile, f"values printed to 2 decimals within 1e-4 of a rounding boundary: {fragile}"
    # The background patch l (printed as an index) is an argmin: its runner-up must not be a near tie.
    combined = np.sort(np.asarray(result.weights, float) @ np.asarray(result.features.attention, float))
    assert combined[1] - combined[0] > 1e-6 * max(abs(combined[0]), 1e-12)
    assert int(np.argmin(np.asarray(result.weights) @ result.features.attention)) == result.background_patch


# ----------------------------------------------------------------------------- exercises and scene choice

def test_real_model_exercises_say_why_they_did_not_run_and_the_tables_draw_what_they_get():
    from zisvfm_lite.viz import data

    scene = SimpleNamespace(rgb=None, depth=None, intrinsics=None)  # never read when the switch is off
    comparison = exercises.compare_backends(scene, use_real_models=False)
    assert comparison.counts == {} and comparison.skipped.startswith("real models not run: set use_real_models")
    assert data.backend_table(comparison) == comparison.skipped
    heads = exercises.foundation_head_weights(scene, use_real_models=False)
    assert heads.entropies is None and stage2.head_weights_table(heads) == heads.skipped
    counts = {"standin": {"raw": 9, "independent": 7, "kept": 5, "final": 4},
              "foundation": {"raw": 30, "independent": 12, "kept": 6, "final": 6}}
    lines = data.backend_table(exercises.BackendComparison(counts=counts)).splitlines()
    assert lines[2].split() == ["standin", "9", "7", "5", "4"]
    assert lines[3].split() == ["foundation", "30", "12", "6", "6"]
    table = stage2.head_weights_table(exercises.HeadWeights(np.array([1.0, 2.0]), np.array([0.75, 0.25])))
    assert table == stage2.weights_table(np.array([1.0, 2.0]), np.array([0.75, 0.25]))


def test_union_demo_masks_are_eroded_unions_of_touching_objects_then_the_objects():
    from zisvfm_lite.scenes.selection import load_scenes, pick_scene

    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    objects = scene.object_masks()
    demo = exercises.union_demo_masks(scene, max_unions=2, erode_px=0)
    n_unions = len(demo) - len(objects)
    assert 1 <= n_unions <= 2
    np.testing.assert_array_equal(demo[n_unions:], objects)
    for union in demo[:n_unions]:  # with no erosion, each is exactly the union of two objects
        parts = [k for k in range(len(objects)) if (union & objects[k]).any()]
        assert len(parts) == 2 and np.array_equal(union, objects[parts[0]] | objects[parts[1]])
    eroded = exercises.union_demo_masks(scene, max_unions=2, erode_px=1)
    assert all(e.sum() < u.sum() and not (e & ~u).any() for e, u in zip(eroded[:n_unions], demo[:n_unions]))
    single = SimpleNamespace(name="one", object_masks=lambda: objects[:1])
    with pytest.raises(ValueError, match="needs at least two labelled objects"):
        exercises.union_demo_masks(single)


def test_prompting_gain_evaluates_both_label_maps_and_the_table_prints_percent():
    from zisvfm_lite.scenes.selection import load_scenes, pick_scene

    scene = pick_scene(load_scenes("bundled"), "tabletop_stacked")
    objects = scene.object_masks()
    result = SimpleNamespace(kept_proposals=objects[:-1], labels=scene.labels)  # M_o misses the last object
    gain = experiments.prompting_gain(scene, result)
    without, with_prompts = gain.values()
    assert with_prompts == evaluate_frame(scene.labels, scene.labels) and with_prompts["overlap_f"] == 1.0
    assert without["f_at_075"] == pytest.approx((len(objects) - 1) / len(objects))
    rows = stage3.prompting_gain_table(gain).splitlines()
    assert rows[2].startswith("ZISVFM- (proposals M_o)") and rows[3].split()[-1] == "100.0"
    unlabelled = SimpleNamespace(name="x", labels=None)
    with pytest.raises(ValueError, match="has no labels"):
        experiments.prompting_gain(unlabelled, result)


def test_scene_choice_names_what_it_expected(tmp_path):
    from zisvfm_lite.scenes.selection import load_scenes, pick_scene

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
    from zisvfm_lite.viz import interactive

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
