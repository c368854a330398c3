"""Every figure the lessons draw reads cleanly (issue 29): no two texts overlap, every text is at
least 10 px at 100 % zoom, figures fit a 1280 px screen, image-valued panels have a colour bar with
units, and viz's printed lines fit in 100 characters.

The figures are drawn as the lessons draw them: the stand-ins on the bundled scenes, Agg backend.
"""
import base64
from types import SimpleNamespace

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from zisvfm_lite import PipelineConfig, ZISVFM, evaluate_frame, find_union_masks, robot, viz  # noqa: E402
from zisvfm_lite.scenes.datasets import load_scenes, pick_scene  # noqa: E402
from zisvfm_lite.viz import ablations, common, interactive  # noqa: E402
from zisvfm_lite.viz import robot as robot_viz  # noqa: E402


def drawn_texts(fig):
    """``(text, window extent)`` of every text ``fig`` draws: titles, the figure title, axis
    labels, tick labels, legends, colour-bar labels and annotations."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    found = [fig._suptitle, *fig.texts, *(t for legend in fig.legends for t in legend.get_texts())]
    for ax in [ax for ax in fig.axes if ax.get_visible()]:
        found += [ax.title, ax._left_title, ax._right_title, *ax.texts]
        if ax.get_legend() is not None:
            found += [*ax.get_legend().get_texts(), ax.get_legend().get_title()]
        if ax.axison:
            for axis in ax._axis_map.values():
                found += [axis.label, axis.offsetText]
                found += [t for tick in axis._update_ticks() for t in (tick.label1, tick.label2)]
    unique = {id(t): t for t in found if t is not None and t.get_visible() and t.get_text().strip()}
    return [(t.get_text(), t.get_window_extent(renderer), t.get_fontsize() * fig.dpi / 72.0) for t in unique.values()]


def overlapping_texts(fig, tolerance_px: float = 1.0):
    """The pairs of drawn texts whose boxes share more than ``tolerance_px`` in both directions."""
    boxes = drawn_texts(fig)
    return [(a, b) for i, (a, box_a, _) in enumerate(boxes) for b, box_b, _ in boxes[i + 1:]
            if min(box_a.x1, box_b.x1) - max(box_a.x0, box_b.x0) > tolerance_px
            and min(box_a.y1, box_b.y1) - max(box_a.y0, box_b.y0) > tolerance_px]


def test_the_checker_sees_a_suptitle_running_into_a_panel_title():
    fig, ax = plt.subplots(figsize=(6, 2), layout="none")
    ax.set_title("a panel title")
    fig.suptitle("the figure title", y=ax.get_position().y1 + 0.02, va="bottom")   # where the panel title is
    assert ("the figure title", "a panel title") in overlapping_texts(fig)
    fig.suptitle("the figure title")                  # placed by the layout, as the lessons' figures are
    viz.finish(fig)
    assert overlapping_texts(fig) == []
    plt.close(fig)


@pytest.fixture(scope="module")
def lesson_inputs():
    """What the lessons compute before they draw: one stand-in run per lesson scene."""
    viz.setup_notebook(0)
    scenes = load_scenes("bundled")
    model = ZISVFM(PipelineConfig(backend="standin"), verbose=False)
    scene, floor = pick_scene(scenes, "tabletop_stacked"), pick_scene(scenes, "floor_clutter")
    result = model.segment(scene.rgb, scene.depth, scene.intrinsics)
    floor_result = model.segment(floor.rgb, floor.depth, floor.intrinsics)
    colorized, records, raw = model.propose(floor.depth)
    clouds = robot.object_clouds(result.labels, scene.depth, scene.intrinsics, rgb=scene.rgb)
    plane = robot.support_plane(scene.depth, result.labels, scene.intrinsics, seed=0)
    evaluations = [SimpleNamespace(scene=s, result=r, metrics=evaluate_frame(r.labels, s.labels))
                   for s, r in ((scene, result), (floor, floor_result))]
    return SimpleNamespace(scenes=scenes, model=model, scene=scene, floor=floor, result=result, raw=raw,
                           colorized=colorized, records=records, report=find_union_masks(raw), clouds=clouds,
                           plane=plane, grasps=robot.top_down_grasps(clouds, up=plane.normal),
                           evaluations=evaluations)


def _variants(r):
    return {"kmedoids": SimpleNamespace(points=r.point_prompts, boxes=None, masks=r.final_masks),
            "box": SimpleNamespace(points=[], boxes=np.array([[5, 5, 60, 40]] * len(r.kept_proposals)),
                                   masks=r.final_masks)}


def _sweep():
    keys = ablations.OVERLAP_KEYS + ablations.BOUNDARY_KEYS
    return {t / 100: {k: 0.5 + 0.3 * np.sin(t / 30 + i) for i, k in enumerate(keys)} for t in range(0, 101, 5)}


#: Every figure function the lessons call, as they call it (name: lesson_inputs -> Figure).
FIGURES = {
    "00 pipeline_overview": lambda x: viz.show_pipeline_overview(x.scene, x.result),
    "00 scene_gallery": lambda x: viz.show_scenes(x.scenes),
    "00 scene_with_holes": lambda x: viz.show_scene(x.scenes[-1]),
    "00 label_convention": lambda x: viz.show_label_convention(x.scene),
    "01 rgb_vs_depth_edges": lambda x: viz.show_rgb_vs_depth_edges(x.floor.rgb, x.floor.depth),
    "01 colorizations": lambda x: viz.show_colorizations(x.floor.depth),
    "01 point_grid": lambda x: viz.show_point_grid(x.colorized, x.model.backends.proposals, source=x.model),
    "01 stability": lambda x: viz.show_stability_of(x.model.backends.proposals, x.records, source=x.model),
    "01 raw_proposals": lambda x: viz.show_proposal_gallery(x.colorized, x.raw, x.records, max_masks=30,
                                                            source=x.model),
    "01 union_masks": lambda x: viz.show_union_masks(x.colorized, x.raw, x.report, max_rows=4, source=x.model),
    "01 overlap_removal": lambda x: viz.show_overlap_removal(x.scene.rgb, x.result.filtered_proposals,
                                                             x.result.independent_proposals, source=x.model),
    "02 attention_heads": lambda x: viz.show_attention_heads(x.scene.rgb, x.result.features, x.result.entropies,
                                                             x.result.weights, source=x.result),
    "02 entropy_weights": lambda x: viz.show_entropy_weights(x.result.entropies, x.result.weights,
                                                             x.result.features, source=x.result),
    "02 background_patch": lambda x: viz.show_background_patch(x.scene.rgb, x.result.features, x.result.weights,
                                                               x.result.background_patch, source=x.result),
    "02 similarity_map": lambda x: viz.show_similarity_map(x.scene.rgb, x.result.features, x.result.similarity,
                                                           x.result.background_patch, tau=0.47, source=x.result),
    "02 scores_vs_tau": lambda x: viz.show_scores_vs_tau(x.result.scores, 0.47, x.result.keep, source=x.result),
    "02 kept_and_removed": lambda x: viz.show_kept_removed(x.scene.rgb, x.result.independent_proposals,
                                                           x.result.keep, source=x.result),
    "02 kept_and_removed at tau 0.30 (slider)": lambda x: viz.show_kept_removed(
        x.scene.rgb, x.result.independent_proposals, np.nan_to_num(x.result.scores, nan=1.0) <= 0.3, source=x.result),
    "03 point_prompts": lambda x: viz.show_point_prompts(x.scene.rgb, x.result.kept_proposals, x.result.point_prompts,
                                                         source=x.result),
    "03 prompt_types": lambda x: viz.show_prompt_comparison(x.scene.rgb, x.result.kept_proposals,
                                                            _variants(x.result), source=x.result),
    "03 edge_changes": lambda x: viz.show_edge_changes(x.scene.rgb, x.result.kept_proposals, x.result.final_masks,
                                                       source=x.result),
    "04 toy_matching": lambda x: viz.show_matching(*viz.toy_example()),
    "04 toy_boundaries": lambda x: viz.show_boundaries(*viz.toy_example()),
    "04 predictions": lambda x: viz.show_predictions(x.evaluations),
    "04 failure_cases": lambda x: viz.show_failure_cases(x.evaluations[1]),
    "05 table4_entropy_weighting": lambda x: viz.show_comparison(
        {"w/o": _sweep()[0.45], "w": _sweep()[0.5]}, {"w": _sweep()[0.3]}, ablations.OVERLAP_KEYS,
        "Table IV: entropy weighting", "yours: bundled scenes", "paper: SAM + DINOv2 on OCID (Table IV)",
        source=x.model),
    "05 fig9_tau_sweep": lambda x: viz.show_tau_sweep(_sweep(), note="Fig. 9 of the paper: OCID, " * 5,
                                                      source=x.model),
    "07 object_clouds": lambda x: robot_viz.show_object_clouds(x.clouds, x.grasps, x.plane, source=x.result,
                                                               title=f"{x.scene.name}: object point clouds"),
    "07 grasp_candidates": lambda x: robot_viz.show_grasps_on_image(x.scene.rgb, x.result.labels, x.grasps,
                                                                    x.scene.intrinsics, source=x.result),
}
#: The panels that show values (not photos, masks or label maps) and so need a colour bar.
VALUE_PANELS = {"00 pipeline_overview": 1, "00 scene_gallery": 5, "00 scene_with_holes": 1, "01 colorizations": 3,
                "01 stability": 1, "01 overlap_removal": 1, "02 attention_heads": 1, "02 background_patch": 1,
                "02 similarity_map": 1, "04 toy_matching": 1}


@pytest.mark.parametrize("name", sorted(FIGURES))
def test_a_lesson_figure_reads_cleanly(lesson_inputs, name):
    fig = FIGURES[name](lesson_inputs)
    try:
        clashes = overlapping_texts(fig)
        assert not clashes, f"{name}: overlapping texts {clashes}"
        small = [(text, round(px, 1)) for text, _, px in drawn_texts(fig) if px < common.MIN_TEXT_PX * 1.35]
        assert not small, f"{name}: texts under 13.5 px (10 pt at 100 dpi): {small}"
        assert fig.get_figwidth() <= common.MAX_FIGURE_WIDTH_IN + 1e-9, f"{name}: {fig.get_figwidth()} in wide"
        bars = [ax for ax in fig.axes if ax.get_label() == "<colorbar>"]
        assert len(bars) >= VALUE_PANELS.get(name, 0), f"{name}: {len(bars)} colour bars"
        assert all(bar.get_ylabel() or bar.get_xlabel() for bar in bars), f"{name}: a colour bar without units"
    finally:
        plt.close(fig)


def test_inline_figures_are_dense_small_pngs_shown_at_their_layout_size():
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.imshow(viz.label_image(np.arange(12).reshape(3, 4)))
    data, size = interactive.hidpi_png(fig)
    png = base64.b64decode(data)
    width, height = int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")   # the IHDR chunk
    assert png[25] == 3 and abs(width - 2 * size["width"]) <= 1 and abs(height - 2 * size["height"]) <= 1
    assert 300 <= size["width"] <= 450 and 220 <= size["height"] <= 340       # about 4 x 3 in at 100 dpi
    assert interactive.FIGURE_STYLE["savefig.dpi"] == common.HIDPI_SCALE * common.FIGURE_DPI
    plt.close(fig)


def test_printed_lines_and_table_texts_fit_in_100_characters(lesson_inputs):
    x = lesson_inputs
    texts = [viz.scene_summary(x.scenes), viz.label_conventions(), viz.ocid_label_demo(),
             viz.point_status_table(x.model.backends.proposals), viz.union_table(x.report),
             viz.algorithm1_counts(x.raw, x.report, x.result.independent_proposals),
             viz.weights_table(x.result.entropies, x.result.weights, x.result.features),
             viz.score_table(x.result.scores, x.result.keep, x.result.independent_proposals),
             viz.edge_change_table(x.result.kept_proposals, x.result.final_masks),
             viz.toy_hand_computation(*viz.toy_example()), viz.metrics_table(x.evaluations),
             viz.failure_table(x.evaluations)]
    long = [line for text in texts for line in str(text).splitlines() if len(line) > 100]
    assert not long, long
    html = viz.metrics_table(x.evaluations)._repr_html_()
    assert html.startswith("<table>") and "O-F" in html and "tabletop_stacked" in html
