"""What the lessons run (zisvfm_lite.lessons): the in-memory ablations, the runner from a notebook, their tables."""
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402
from collections.abc import Mapping  # noqa: E402

from zisvfm_lite import METRIC_KEYS, evaluate_frame, lessons, viz  # noqa: E402
from zisvfm_lite.lessons import experiments  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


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
    from zisvfm_lite.evaluation import summarize

    model, scenes, _ = small_runs
    variant = ZISVFM(model.config, backends=model.backends, verbose=False, **model_config_changes)
    return summarize([evaluate_frame(variant.segment(s.rgb, s.depth).labels, s.labels) for s in scenes])


def test_tau_sweep_and_weighting_rows_equal_full_pipeline_runs(small_runs):
    model, _, evaluations = small_runs
    sweep = experiments.scene_tau_sweep(model, evaluations, taus=(0.2, 0.47))
    assert isinstance(sweep, lessons.TauSweepResult) and list(sweep) == [0.2, 0.47]
    assert sweep[0.47] == pytest.approx(_summary_of({"point_prompts": False}, small_runs))
    assert sweep[0.2] == pytest.approx(_summary_of({"point_prompts": False, "tau": 0.2}, small_runs))
    weighting = experiments.entropy_weighting_ablation(model, evaluations)
    assert list(weighting) == ["w/o", "w"] and isinstance(weighting, Mapping)
    with pytest.raises(TypeError):
        weighting["w"] = {}                                        # read-only
    assert weighting["w"] == pytest.approx(sweep[0.47])
    assert weighting["w/o"] == pytest.approx(_summary_of({"point_prompts": False, "entropy_weighting": False},
                                                         small_runs))


def test_one_tau_grid_and_one_best_tau_rule_in_lessons_05_and_06(small_runs):
    model, _, evaluations = small_runs
    sweep = experiments.scene_tau_sweep(model, evaluations)   # lesson 05: the kit's one grid by default
    assert tuple(sweep) == lessons.TAUS == tuple(round(0.01 * i, 2) for i in range(101))
    assert lessons.best_tau({0.1: {"overlap_f": 0.5}, 0.3: {"overlap_f": 0.7}, 0.5: {"overlap_f": 0.7}}) == 0.3
    import inspect

    assert inspect.signature(lessons.run_methods).parameters["taus"].default == lessons.TAUS   # lesson 06
    table = lessons.tau_table(sweep)
    best = lessons.best_tau(sweep)
    taus = [row["tau"] for row in table.rows]
    assert {f"{best:.2f}", "0.47", "0.05", "0.50"} <= set(taus) and len(taus) <= 23   # 0.05 steps + 0.47 + best
    assert [row[""] for row in table.rows if row["tau"] == f"{best:.2f}"] == ["best O-F"]
    assert all(len(line) <= 100 for line in repr(table).splitlines())


def test_prompt_variants_reproduce_the_pipelines_prompts(small_runs):
    from zisvfm_lite.evaluation import summarize
    import numpy as np

    model, _, evaluations = small_runs
    e = evaluations[0]
    variants = experiments.prompt_variants(model, e.scene.rgb, e.result.kept_proposals, ("kmedoids", "box"))
    np.testing.assert_array_equal(variants["kmedoids"].masks, e.result.final_masks)
    assert variants["box"].points == [] and variants["box"].boxes.shape == (len(e.result.kept_proposals), 4)
    table = experiments.prompt_ablation(model, evaluations, ("kmedoids",))
    assert table["kmedoids"] == pytest.approx(summarize([x.metrics for x in evaluations]))


def test_tau_sweep_results_in_memory_and_stored_have_one_form():
    stored = {"taus": [0.2, 0.5], "metrics": {k: [0.25, 0.75] for k in METRIC_KEYS}, "n_frames": 3}
    sweep = lessons.TauSweepResult.from_stored(stored)
    assert list(sweep) == [0.2, 0.5] and sweep[0.5] == {k: 0.75 for k in METRIC_KEYS}
    assert sweep == {0.2: {k: 0.25 for k in METRIC_KEYS}, 0.5: {k: 0.75 for k in METRIC_KEYS}}
    assert lessons.best_tau(sweep) == 0.5
    text = repr(lessons.tau_table(sweep, step=0.1))
    assert "25.0" in text and "75.0" in text   # in percent
    with pytest.raises(ValueError, match="summaries"):
        lessons.TauSweepResult((0.1, 0.2), ({},))
    # One tau_sweep in the package: the stored one; viz draws, it runs no sweep of its own, nor picks a tau.
    assert not any(hasattr(viz, name) for name in ("tau_sweep", "best_tau", "scene_tau_sweep", "run_methods"))
    assert not hasattr(viz.ablations, "tau_sweep")


def test_comparison_table_marks_sources_and_missing_values():
    ours = {"w": {"overlap_precision": 0.5, "overlap_recall": 0.25, "overlap_f": 1 / 3}}
    paper = {"w": lessons.published_table("IV", "ocid", "w"), "x": {}}
    table = viz.comparison_table(ours, paper, viz.ablations.OVERLAP_KEYS, paper_label="paper, OCID")
    lines = repr(table).splitlines()
    assert lines[2].split() == ["this", "run", "w", "50.0", "25.0", "33.3"]
    assert lines[3].split() == ["paper,", "OCID", "w", "90.8", "85.7", "88.2"]   # Table IV, OCID, "w"
    assert len(lines) == 4                                                   # the empty row is left out
    assert lessons.published_table("IV", "nowhere", "w") == {}


def test_run_methods_writes_resumable_runs_and_their_tau_sweep(small_runs, tmp_path):
    from zisvfm_lite.scenes import open_dataset, save_scene

    model, scenes, evaluations = small_runs
    for s in scenes:
        save_scene(s, tmp_path / "data")
    runs = lessons.run_methods("folder", tmp_path / "data", ["zisvfm-"], tmp_path / "runs", model.config,
                               taus="0.2,0.47", backends=model.backends)
    sweep = lessons.stored_tau_sweep(runs["zisvfm-"])
    assert sorted(sweep) == [0.2, 0.47]
    # The runner re-read the scenes from PNG (depth rounded to whole mm), so compare with the same files.
    reread = experiments.evaluate_scenes(model, list(open_dataset("folder", tmp_path / "data")))
    in_memory = experiments.scene_tau_sweep(model, reread, (0.47,))[0.47]
    assert sweep[0.47] == pytest.approx({k: v for k, v in in_memory.items() if k in sweep[0.47]})
    table = lessons.results_table(runs)
    html, text = table._repr_html_(), repr(table)
    assert ">ZISVFM-</td>" in html and ">stand-in</td>" in html and "<th" in html
    assert "ZISVFM-" in text and text.count("stand-in models, not the paper's") == 1
    assert text.count("reports no numbers") == 1 and "data: folder, 2 frames (all rows)" in text
    assert all(len(line) <= 100 for line in text.splitlines())
    assert "reports no numbers for 'folder'" in repr(lessons.published_reference("folder"))
    assert "published, Table I (OCID" in repr(lessons.published_reference("ocid"))
    summary = lessons.sweep_summary(runs)
    assert "best O-F: the largest overlap F, on a tie the smallest tau" in repr(summary) and "0.47" in repr(summary)
    assert lessons.sweep_summary({}) == experiments.NO_SWEEP
    assert viz.show_runs(lessons.run_rows(runs)).axes and lessons.show_run_sweep(runs).axes
    with pytest.raises(ValueError, match="methods"):
        lessons.run_methods("folder", tmp_path / "data", ["zisvfm+"], tmp_path / "runs", model.config)
