"""What the lessons run beyond the method: experiments on a few scenes in memory, and lesson 06's runs.

Tables IV and V and Fig. 9 (lesson 05), prompting's gain (lesson 03), masks built from labels
(lesson 01) and the real-model exercises (00, 02). Each ablation re-runs only the cheap steps
after the models (stage 2's scoring, the threshold, the prompts) on one full run per scene
(:func:`evaluate_scenes`), with the pipeline's own methods: the rows equal a full run with that
setting (the tests check this). :func:`run_methods` runs lesson 06's methods with one set of
models; the functions after it read the runs back as tables. :mod:`zisvfm_lite.viz` draws them.
"""
from __future__ import annotations

import dataclasses
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType

import cv2
import numpy as np

from ..algorithms.label_maps import masks_to_labels
from ..config import PipelineConfig
from ..constants import PAPER_TAU
from ..evaluation import METRIC_KEYS, evaluate_frame, summarize
from ..models.checkpoints import checkpoints_available
from ..pipeline import ZISVFM, resolve_backends
from ..reproduce.published import (METRIC_HEADERS, STANDIN_NOTE, figure_9_note, published_results, published_row,
                                   table_cells, table_for_runs, table_header, uses_standin)
from ..reproduce.records import read_json
from ..reproduce.runner import run_reproduction
from ..reproduce.sweep import TAUS, TauSweepResult, best_tau, prediction_at, sweep_means
from ..scenes.datasets import open_dataset
from ..validation import as_mask_stack
from ..viz.ablations import BOUNDARY_KEYS, OVERLAP_KEYS, show_tau_sweep
from ..viz.common import RichTable, note_figure
from ..viz.evaluation import METRIC_TITLES

#: Table V's prompt types, in the lesson's order.
PROMPT_TYPES = ("box", "random", "kmedoids")
#: The methods of Tables I and II, in the paper's row order.
PAPER_METHODS = ("sam-rgb", "sam-depth", "zisvfm-", "zisvfm")
NO_SWEEP = "no tau sweep: include 'zisvfm-' in methods"


@dataclass
class PromptVariant:
    """The prompts of one kind for every proposal and the masks they produced."""

    prompt_type: str
    points: list
    boxes: np.ndarray | None
    masks: np.ndarray


@dataclass(frozen=True)
class SceneEvaluation:
    """One full run on one labelled scene (:func:`evaluate_scenes`): the Scene, ``ZISVFM.segment``'s
    SegmentationResult and the ``evaluate_frame`` metrics of its labels."""

    scene: object
    result: object
    metrics: dict


def evaluate_scenes(model, scenes) -> list[SceneEvaluation]:
    """Run ``model`` on every labelled scene (unlabelled ones are skipped).

    Parameters
    ----------
    model : ZISVFM
        The pipeline.
    scenes : iterable of Scene
        The frames; each one's ``intrinsics`` is passed on.

    Returns
    -------
    list of SceneEvaluation
        One per labelled scene, in order.
    """
    return [SceneEvaluation(s, r, evaluate_frame(r.labels, s.labels)) for s in scenes if s.labels is not None
            for r in [model.segment(s.rgb, s.depth, s.intrinsics)]]


def _variant(model, **changes):
    return ZISVFM(dataclasses.replace(model.config, **changes), backends=model.backends, verbose=False)


def _stage2_frames(model, evaluations) -> list:
    """(independent proposals, stage 2's background scores under ``model``, labels) of every evaluation."""
    return [(e.result.independent_proposals, model.background_scores(e.result.features,
             e.result.independent_proposals).scores, e.scene.labels) for e in evaluations]


def entropy_weighting_ablation(model, evaluations) -> MappingProxyType:
    """Table IV: ZISVFM- (no point prompts) with and without the entropy weights of Eq. (2).

    Parameters
    ----------
    model, evaluations : ZISVFM, list of SceneEvaluation
        The pipeline (its other settings are kept) and its runs (:func:`evaluate_scenes`).

    Returns
    -------
    mapping
        Data-set means, ``{"w/o": summary, "w": summary}`` (the paper's row labels), read-only.
    """
    tau = model.config.tau
    return MappingProxyType({label: summarize([evaluate_frame(prediction_at(m, s, tau), gt) for m, s, gt in
                                               _stage2_frames(_variant(model, entropy_weighting=w), evaluations)])
                             for label, w in (("w/o", False), ("w", True))})


def scene_tau_sweep(model, evaluations, taus=TAUS) -> TauSweepResult:
    """Fig. 9 in memory: ZISVFM- (no point prompts) at every tau, as a stored run's sweep is computed.

    The background scores do not depend on tau, so each scene's scores are computed once
    and only the threshold moves (:func:`zisvfm_lite.reproduce.sweep.sweep_means`).

    Parameters
    ----------
    model, evaluations : ZISVFM, list of SceneEvaluation
        The pipeline and its runs (:func:`evaluate_scenes`).
    taus : sequence of float
        The thresholds (default: the kit's one grid, :data:`zisvfm_lite.reproduce.sweep.TAUS`).

    Returns
    -------
    TauSweepResult
        ``{tau: summary}``.
    """
    return sweep_means(_stage2_frames(_variant(model), evaluations), taus)


def prompt_variants(model, rgb, proposals, prompt_types=("kmedoids", "random", "box")) -> dict:
    """Prompt the stage-3 segmenter of ``model`` with each prompt type (Sec. III-E, Table V).

    The prompts come from the pipeline's own ``prompts_for`` with ``prompt_type`` replaced,
    so they are exactly what a run with that setting would use.

    Parameters
    ----------
    model : ZISVFM
        The pipeline (its segmenter and configuration).
    rgb : ndarray (H, W, 3) uint8
        The frame's colour image.
    proposals : ndarray (M, H, W) bool
        The object proposals M_o.
    prompt_types : sequence of str
        Some of "kmedoids", "random", "box".

    Returns
    -------
    dict
        ``{prompt_type: PromptVariant}`` in the order given.
    """
    props = as_mask_stack(proposals)
    segmenter = model.backends.segmenter
    segmenter.set_image(np.asarray(rgb))
    out = {}
    for kind in prompt_types:
        points, boxes = _variant(model, prompt_type=kind).prompts_for(props)
        masks = segmenter.segment(points=points or None, boxes=boxes, proposals=props) if len(props) else props
        out[kind] = PromptVariant(kind, points, boxes, np.asarray(masks, bool))
    return out


def prompt_ablation(model, evaluations, prompt_types=PROMPT_TYPES) -> MappingProxyType:
    """Table V: full ZISVFM with box, random-point and K-Medoids-centre prompts on the same proposals M_o.

    Parameters
    ----------
    model, evaluations : ZISVFM, list of SceneEvaluation
        The pipeline and its runs (:func:`evaluate_scenes`).
    prompt_types : sequence of str
        The prompt types to compare.

    Returns
    -------
    mapping
        ``{prompt_type: summary}``, read-only.
    """
    frames = {kind: [] for kind in prompt_types}
    for e in evaluations:
        for kind, v in prompt_variants(model, e.scene.rgb, e.result.kept_proposals, prompt_types).items():
            frames[kind].append(evaluate_frame(masks_to_labels(v.masks), e.scene.labels))
    return MappingProxyType({kind: summarize(f) for kind, f in frames.items()})


def prompting_gain(scene, result) -> dict:
    """One scene's metrics without stage 3 (ZISVFM-, the proposals M_o) and with it (ZISVFM, Sec. III-E).

    Parameters
    ----------
    scene, result : Scene, SegmentationResult
        The frame, with ground-truth ``labels``, and ``ZISVFM.segment``'s result on it.

    Returns
    -------
    dict
        ``{"ZISVFM- (proposals M_o)": metrics, "ZISVFM (point prompts)": metrics}``.

    Raises
    ------
    ValueError
        If ``scene`` has no labels.
    """
    if scene.labels is None:
        raise ValueError(f"scene: {scene.name!r} has no labels to evaluate against")
    return {"ZISVFM- (proposals M_o)": evaluate_frame(masks_to_labels(result.kept_proposals), scene.labels),
            "ZISVFM (point prompts)": evaluate_frame(result.labels, scene.labels)}


def union_demo_masks(scene, max_unions: int = 3, erode_px: int = 1) -> np.ndarray:
    """Masks built from a scene's labels that show Part 1 of Algorithm 1 at work.

    The unions of up to ``max_unions`` pairs of touching ground-truth objects (4-connected
    within 2 px, pairs in label order), eroded by ``erode_px`` so that they are close to but
    not exactly the union (as a generator's union mask would be), then every object's own mask.

    Parameters
    ----------
    scene : Scene
        A labelled frame with at least two objects.
    max_unions : int, default 3
        How many union masks at most.
    erode_px : int, default 1
        The erosion radius of each union (0: the exact union).

    Returns
    -------
    numpy.ndarray of bool, shape (n_unions + K, H, W)
        The union masks first, then the K object masks.
    """
    objects = scene.object_masks()
    if len(objects) < 2:
        raise ValueError(f"scene: {scene.name!r} needs at least two labelled objects, has {len(objects)}")
    grown = [cv2.dilate(m.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool) for m in objects]
    pairs = [(i, j) for i in range(len(objects)) for j in range(i + 1, len(objects)) if (grown[i] & objects[j]).any()]
    kernel = np.ones((2 * erode_px + 1,) * 2, np.uint8)   # 1 x 1 for erode_px = 0: the exact union
    unions = [cv2.erode((objects[i] | objects[j]).astype(np.uint8), kernel) for i, j in pairs[:int(max_unions)]]
    return np.concatenate([np.array(unions, bool).reshape((-1,) + objects.shape[1:]), objects])


def real_models_skipped(use_real_models: bool) -> str | None:
    """Why an exercise on the real models is not run.

    Parameters
    ----------
    use_real_models : bool
        The lesson's switch (off by default, so that a headless run prints the same on every machine).

    Returns
    -------
    str or None
        The reason (the switch is off, or the SAM / DINOv2 checkpoints are not in the cache);
        None when the exercise can run.
    """
    if not use_real_models:
        return ("real models not run: set use_real_models = True "
                "(needs the checkpoints: python -m zisvfm_lite fetch-models)")
    if not checkpoints_available():
        return "real models not run: the SAM / DINOv2 checkpoints are absent (python -m zisvfm_lite fetch-models)"
    return None


def _segment(scene, backend: str, device, seed: int):
    return ZISVFM(PipelineConfig(backend=backend, seed=seed, device=device), verbose=False).segment(
        scene.rgb, scene.depth, scene.intrinsics)


@dataclass(frozen=True)
class BackendComparison:
    """The mask counts per backend on one scene, ``{backend: SegmentationResult.counts()}``
    (:func:`compare_backends`), or why the real models were not run (``skipped``; then ``counts`` is empty)."""

    counts: dict = field(default_factory=dict)
    skipped: str | None = None


def compare_backends(scene, use_real_models: bool = False, device=None, seed: int = 0) -> BackendComparison:
    """The stand-ins and SAM + DINOv2 on the same scene (an exercise of notebook 00).

    Parameters
    ----------
    scene : Scene
        The frame.
    use_real_models : bool, default False
        Run at all (see :func:`real_models_skipped`).
    device, seed : str or None, int
        The torch device of the real models and the pipeline's seed.

    Returns
    -------
    BackendComparison
        The counts per backend, or why they were not computed.
    """
    skipped = real_models_skipped(use_real_models)
    if skipped:
        return BackendComparison(skipped=skipped)
    return BackendComparison({b: _segment(scene, b, device, seed).counts() for b in ("standin", "foundation")})


@dataclass(frozen=True)
class HeadWeights:
    """Stage 2's Eq. (1) entropies and Eq. (2) weights per head on one scene and the descriptor's features
    (:func:`foundation_head_weights`), or why the real models were not run (``skipped``; the rest None)."""

    entropies: np.ndarray | None = None
    weights: np.ndarray | None = None
    features: object = None
    skipped: str | None = None


def foundation_head_weights(scene, use_real_models: bool = False, device=None, seed: int = 0) -> HeadWeights:
    """The entropy and weight of every head of DINOv2 ViT-B/14 (registers) on ``scene`` (notebook 02).

    Parameters
    ----------
    scene : Scene
        The frame.
    use_real_models : bool, default False
        Run at all (see :func:`real_models_skipped`).
    device, seed : str or None, int
        The torch device and the pipeline's seed.

    Returns
    -------
    HeadWeights
        Eq. (1) / (2) per head, or why they were not computed.
    """
    skipped = real_models_skipped(use_real_models)
    if skipped:
        return HeadWeights(skipped=skipped)
    result = _segment(scene, "foundation", device, seed)
    return HeadWeights(result.entropies, result.weights, result.features)


# --------------------------------------------------------------------------- lesson 06: the runner's runs

def reproduction_folder(output_dir=None) -> Path:
    """Where a notebook's runs go.

    Parameters
    ----------
    output_dir : str or Path or None
        The notebook's output folder; None or "" for an interactive session that leaves nothing behind.

    Returns
    -------
    Path
        ``<output_dir>/reproduction`` (created), or a new temporary folder.
    """
    if output_dir in (None, ""):
        return Path(tempfile.mkdtemp(prefix="zisvfm-reproduction-"))
    folder = Path(output_dir) / "reproduction"
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def run_methods(dataset: str, root, methods, folder, config, limit=None, taus=TAUS, backends=None) -> dict:
    """Run every method of ``methods`` over the dataset into ``folder/<method>``, quietly and resumably.

    The models are built once and shared by all methods (loading SAM ViT-H once instead of
    four times); calling this again with the same arguments skips the frames already recorded.

    Parameters
    ----------
    dataset, root : str, path
        As for :func:`zisvfm_lite.scenes.datasets.open_dataset`.
    methods : sequence of str
        Some of :data:`PAPER_METHODS`.
    folder : path
        Where the run folders go.
    config : PipelineConfig
        The pipeline configuration (``point_prompts`` is set per method).
    limit : int or None
        Only the first ``limit`` frames.
    taus : str or sequence of float or None
        The Fig. 9 sweep of the ZISVFM- run (default: the kit's one grid; None: no sweep).
    backends : Backends or None
        The model roles (default: those ``config`` names, built once here).

    Returns
    -------
    dict
        ``{method: run folder}`` in the order of ``methods``.
    """
    unknown = [m for m in methods if m not in PAPER_METHODS]
    if unknown:
        raise ValueError(f"methods: expected some of {PAPER_METHODS}, got {unknown}")
    reader = open_dataset(dataset, root)
    backends = backends if backends is not None else resolve_backends(config, verbose=False)
    runs = {method: Path(folder) / method for method in methods}
    for method, run in runs.items():
        run_reproduction(dataset, root, method, run, config=config, limit=limit, backends=backends, progress=False,
                         plots=True, reader=reader, verbose=False, taus=taus if method == "zisvfm-" else None)
    return runs


def stored_tau_sweep(run_dir) -> TauSweepResult:
    """The Fig. 9 sweep a ZISVFM- run stored (``tau_sweep.json``).

    Parameters
    ----------
    run_dir : path
        A run folder made with ``taus=...``.

    Returns
    -------
    TauSweepResult
        ``{tau: summary}``.
    """
    stored = _run_sweep({"zisvfm-": run_dir})
    if stored is None:
        raise FileNotFoundError(f"{run_dir}: no tau_sweep.json; run zisvfm- with taus=... first")
    return TauSweepResult.from_stored(stored)


def published_table(table: str, dataset: str, row: str) -> dict:
    """A published row as fractions (the JSON holds percent).

    Parameters
    ----------
    table, dataset, row : str
        The paper's table ("IV", "V", ...), data set ("ocid", ...) and row label.

    Returns
    -------
    dict
        ``{metric: fraction}``; {} when the paper has no such row.
    """
    try:
        values = published_row(table, dataset, row)
    except ValueError:
        return {}
    return {k: float(v) / 100.0 for k, v in values.items() if k in METRIC_KEYS}


def tau_table(sweep, keys=OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",), step: float = 0.05) -> RichTable:
    """The tau sweep as a table: the taus on a ``step`` grid, the paper's 0.47 and the best tau (marked).

    Parameters
    ----------
    sweep : mapping
        ``{tau: summary}`` (a :class:`~zisvfm_lite.reproduce.sweep.TauSweepResult` or a dict).
    keys : sequence of str, default OVERLAP_KEYS + BOUNDARY_KEYS + ("f_at_075",)
        The metrics (columns), in percent.
    step : float, default 0.05
        Show the taus that are whole multiples of ``step`` (to 1e-6).

    Returns
    -------
    RichTable
        One row per tau shown; the best tau (:func:`~zisvfm_lite.reproduce.sweep.best_tau`) is
        always among them, marked "best O-F".
    """
    best = best_tau(sweep)
    shown = [t for t in sorted(sweep) if abs(t / step - round(t / step)) < 1e-6 or t in (best, PAPER_TAU)]
    rows = [{"tau": f"{t:.2f}", "": "best O-F" if t == best else ("paper" if t == PAPER_TAU else ""),
             **{METRIC_TITLES[k]: 100 * sweep[t][k] for k in keys}} for t in shown]
    return RichTable(rows, ["tau", ""] + [METRIC_TITLES[k] for k in keys],
                     notes=[f"best O-F: the largest overlap F, on a tie the smallest tau (tau = {best:.2f})"])


def results_table(runs: dict) -> RichTable:
    """The runs as the paper's table in percent: each run's row, then the paper's and the difference.

    The paper's row and the difference (ours minus the paper's,
    :func:`~zisvfm_lite.reproduce.published.table_cells`) follow a run where the paper has that
    row; each note is shown once under the table.

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`run_methods`); each folder holds a finished run's ``summary.json``.

    Returns
    -------
    RichTable
        Up to three rows per run.
    """
    rows = run_rows(runs)
    header, body = table_header(rows), []
    sources = (("this run", ""), ("paper", " (paper)"), ("difference", " (diff)"))
    for row, cells in zip(rows, table_cells(rows)):
        named = dict(zip(header, cells))
        for source, suffix in sources[:3 if row.published else 1]:  # the paper's rows only where it has one
            body.append({"method": "" if suffix else row.label, "models": "" if suffix else row.models,
                         "row": source, **{METRIC_TITLES[k]: named[METRIC_HEADERS[k] + suffix] or "-"
                                           for k in METRIC_KEYS}})
    row_notes = [[f"data: {r.dataset}, {r.n_frames} frames"] + [n for n in r.notes if n] for r in rows]
    notes = []
    for note in dict.fromkeys(n for ns in row_notes for n in ns):
        labels = [r.label for r, ns in zip(rows, row_notes) if note in ns]
        notes.append(f"{note} (all rows)" if len(labels) == len(rows) else f"{', '.join(labels)}: {note}")
    notes += [f"Note: {STANDIN_NOTE}."] if uses_standin(rows) else []
    return RichTable(body, ["method", "models", "row"] + [METRIC_TITLES[k] for k in METRIC_KEYS], notes=notes)


def run_rows(runs: dict) -> list:
    """The :class:`~zisvfm_lite.reproduce.published.TableRow` of every run, in ``runs`` order (``viz.show_runs``).

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`run_methods`).

    Returns
    -------
    list of TableRow
        One per run.
    """
    return table_for_runs(list(runs.values()))


def published_reference(dataset: str) -> RichTable:
    """The paper's own table for ``dataset``, in percent.

    Table I for OCID / OSD, II for HIOD; for a dataset the paper did not use, Table I on OCID,
    labelled as such.

    Parameters
    ----------
    dataset : str
        ``"ocid"``, ``"osd"``, ``"hiod"`` or any other name.

    Returns
    -------
    RichTable
        One row per published method; the note under it says which table it is.
    """
    table, shown = {"ocid": ("I", "ocid"), "osd": ("I", "osd"), "hiod": ("II", "hiod")}.get(dataset, ("I", "ocid"))
    entries = published_results()["tables"][table]["entries"][shown]
    rows = [{"method": name, **{METRIC_TITLES[k]: float(v[k]) if k in v else "-" for k in METRIC_KEYS}}
            for name, v in entries.items()]
    head = (f"published, Table {table} ({shown.upper()}, SAM ViT-H + DINOv2 ViT-B/14)" if shown == dataset else
            f"the paper reports no numbers for {dataset!r}; for reference, Table {table} on {shown.upper()} "
            "(other models, other data)")
    return RichTable(rows, ["method"] + [METRIC_TITLES[k] for k in METRIC_KEYS], notes=[head])


def _run_sweep(runs: dict) -> dict | None:
    """What ``tau_sweep.json`` of the ZISVFM- run in ``runs`` holds; None when there is none."""
    path = Path(runs.get("zisvfm-", "")) / "tau_sweep.json"
    return read_json(path) if "zisvfm-" in runs and path.is_file() else None


def show_run_sweep(runs: dict):
    """The Fig. 9 sweep of the ZISVFM- run in ``runs`` (``viz.show_tau_sweep``).

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}`` (:func:`run_methods`).

    Returns
    -------
    matplotlib.figure.Figure
        The sweep, or a note figure when there is no stored sweep.
    """
    stored = _run_sweep(runs)
    return note_figure(NO_SWEEP) if stored is None else show_tau_sweep(
        TauSweepResult.from_stored(stored), note=figure_9_note(), source=bool(stored.get("is_standin")))


def sweep_summary(runs: dict):
    """The stored sweep's table (:func:`tau_table`, the best tau's row included).

    Parameters
    ----------
    runs : dict of str to path
        ``{method: run folder}``.

    Returns
    -------
    RichTable or str
        The table, whose notes name the best tau and the paper's; a note when there is no stored sweep.
    """
    stored = _run_sweep(runs)
    if stored is None:
        return NO_SWEEP
    table = tau_table(TauSweepResult.from_stored(stored))
    table.notes.append("paper: overlap F peaks near tau = 0.47 on OCID (Fig. 9's text)")
    return table
