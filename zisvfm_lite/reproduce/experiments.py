"""The experiments of the lessons (Tables IV and V, Fig. 9, the methods of Tables I / II), run
in memory on a handful of scenes and returned as named result types; :mod:`zisvfm_lite.viz`
only draws them.

Each ablation re-uses one full run per scene (:func:`evaluate_scenes`): the settings it varies
only change the cheap steps after the models (stage 2's scoring, the threshold, the prompts),
so those steps are re-run with the pipeline's own methods instead of running every model
again. The rows equal what ``ZISVFM(config with that setting).segment`` gives (the tests
check this).

The result types are read-only mappings ``{setting: summary}`` (a summary is the dict of
:func:`~zisvfm_lite.evaluation.metrics.summarize`), the form the drawing functions take; the
tau sweeps, in memory (:func:`scene_tau_sweep`) or from a stored run (:func:`stored_tau_sweep`,
of :func:`zisvfm_lite.reproduce.sweep.tau_sweep`), are both a :class:`TauSweepResult`.
"""
from __future__ import annotations

import dataclasses
import tempfile
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..algorithms.background import remove_background_masks
from ..algorithms.label_maps import masks_to_labels
from ..constants import PAPER_TAU
from ..evaluation.metrics import METRIC_KEYS, evaluate_frame, summarize
from ..validation import as_mask_stack

#: The tau values of the in-memory sweep: 0 to 1 in steps of 0.05 (the range of Fig. 9) and the paper's tau.
SCENE_TAUS = tuple(sorted(set(np.round(np.arange(0.0, 1.0001, 0.05), 2).tolist()) | {PAPER_TAU}))
#: The methods of Tables I and II, in the paper's row order.
PAPER_METHODS = ("sam-rgb", "sam-depth", "zisvfm-", "zisvfm")
#: Table V's prompt types, in the lesson's order.
PROMPT_TYPES = ("box", "random", "kmedoids")


# ----------------------------------------------------------------------------------------------
# Result types
# ----------------------------------------------------------------------------------------------

class _Rows(Mapping):
    """A read-only ``{setting: summary}`` view of a result's ``rows``."""

    def __getitem__(self, key):
        return self.rows[key]

    def __iter__(self):
        return iter(self.rows)

    def __len__(self):
        return len(self.rows)


@dataclass(frozen=True, eq=False)
class EntropyWeightingResult(_Rows):
    """Table IV: ZISVFM- with every head weighted 1 (``"w/o"``) and with Eq. (2)'s weights (``"w"``)."""

    without: dict
    weighted: dict

    @property
    def rows(self) -> dict:
        """``{"w/o": summary, "w": summary}`` (the paper's row labels)."""
        return {"w/o": self.without, "w": self.weighted}


@dataclass(frozen=True, eq=False)
class TauSweepResult(_Rows):
    """Fig. 9: the data-set means of every metric at each tau, as ``{tau: summary}``."""

    taus: tuple
    summaries: tuple

    def __post_init__(self):
        if len(self.taus) != len(self.summaries):
            raise ValueError(f"summaries: expected one per tau ({len(self.taus)}), got {len(self.summaries)}")

    @property
    def rows(self) -> dict:
        """``{tau: summary}`` in the order of ``taus``."""
        return dict(zip(self.taus, self.summaries))

    @classmethod
    def from_stored(cls, data: dict) -> "TauSweepResult":
        """The sweep :func:`zisvfm_lite.reproduce.sweep.tau_sweep` returns (or ``tau_sweep.json`` holds).

        Parameters
        ----------
        data : dict
            With ``"taus"`` (list of float) and ``"metrics"`` ({metric: [mean per tau]}).

        Returns
        -------
        TauSweepResult
            The same numbers, one summary per tau.
        """
        taus = tuple(float(t) for t in data["taus"])
        summaries = tuple({k: float(data["metrics"][k][i]) for k in METRIC_KEYS} for i in range(len(taus)))
        return cls(taus, summaries)


@dataclass(frozen=True, eq=False)
class PromptAblationResult(_Rows):
    """Table V: full ZISVFM with each prompt type on the same object proposals, ``{prompt_type: summary}``."""

    summaries: dict = field(default_factory=dict)

    @property
    def rows(self) -> dict:
        """``{prompt_type: summary}`` in the order the types were run."""
        return self.summaries


@dataclass
class PromptVariant:
    """The prompts of one kind for every proposal and the masks they produced."""

    prompt_type: str
    points: list
    boxes: np.ndarray | None
    masks: np.ndarray


# ----------------------------------------------------------------------------------------------
# One run per scene, and the cheap steps after the models
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class SceneEvaluation:
    """One full run of the pipeline on one labelled scene (:func:`evaluate_scenes`).

    Attributes
    ----------
    scene : Scene
        The frame.
    result : SegmentationResult
        What ``ZISVFM.segment`` returned on it.
    metrics : dict
        :func:`~zisvfm_lite.evaluation.metrics.evaluate_frame` of ``result.labels`` against the
        scene's labels.
    """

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
    out = []
    for s in scenes:
        if s.labels is None:
            continue
        result = model.segment(s.rgb, s.depth, s.intrinsics)
        out.append(SceneEvaluation(s, result, evaluate_frame(result.labels, s.labels)))
    return out


def _variant(model, **changes):
    from ..pipeline import ZISVFM

    return ZISVFM(dataclasses.replace(model.config, **changes), backends=model.backends, verbose=False)


def _stage2_scores(model, evaluation) -> np.ndarray:
    """Stage 2's per-mask background scores of one evaluation's independent proposals under ``model``."""
    r = evaluation.result
    return model.background_scores(r.features, r.independent_proposals).scores


def _no_prompt_labels(evaluation, scores, tau) -> np.ndarray:
    """ZISVFM-'s label map: the independent proposals whose score does not exceed ``tau``."""
    kept, _ = remove_background_masks(evaluation.result.independent_proposals, scores, tau)
    return masks_to_labels(kept)


def _no_prompt_summary(evaluations, scores, tau) -> dict:
    return summarize([evaluate_frame(_no_prompt_labels(e, s, tau), e.scene.labels)
                      for e, s in zip(evaluations, scores)])


# ----------------------------------------------------------------------------------------------
# Table IV, Fig. 9, Table V
# ----------------------------------------------------------------------------------------------

def entropy_weighting_ablation(model, evaluations) -> EntropyWeightingResult:
    """Table IV: ZISVFM- (no point prompts) with and without the entropy weights of Eq. (2).

    Parameters
    ----------
    model : ZISVFM
        The pipeline whose runs ``evaluations`` hold; its other settings are kept.
    evaluations : list of SceneEvaluation
        As :func:`evaluate_scenes` returns.

    Returns
    -------
    EntropyWeightingResult
        Data-set means, ``{"w/o": summary, "w": summary}``.
    """
    summaries = {}
    for weighting in (False, True):
        variant = _variant(model, entropy_weighting=weighting)
        scores = [_stage2_scores(variant, e) for e in evaluations]
        summaries[weighting] = _no_prompt_summary(evaluations, scores, variant.config.tau)
    return EntropyWeightingResult(without=summaries[False], weighted=summaries[True])


def scene_tau_sweep(model, evaluations, taus=SCENE_TAUS) -> TauSweepResult:
    """Fig. 9 in memory: ZISVFM- (no point prompts) at every tau.

    The background scores do not depend on tau, so each scene's scores are computed once
    (with the model's weighting) and only the threshold moves. For a stored run, see
    :func:`zisvfm_lite.reproduce.sweep.tau_sweep` and :func:`stored_tau_sweep`.

    Parameters
    ----------
    model : ZISVFM
        The pipeline whose runs ``evaluations`` hold.
    evaluations : list of SceneEvaluation
        As :func:`evaluate_scenes` returns.
    taus : sequence of float
        The thresholds (default :data:`SCENE_TAUS`).

    Returns
    -------
    TauSweepResult
        ``{tau: summary}``.
    """
    variant = _variant(model)
    scores = [_stage2_scores(variant, e) for e in evaluations]
    taus = tuple(float(t) for t in taus)
    return TauSweepResult(taus, tuple(_no_prompt_summary(evaluations, scores, t) for t in taus))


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
        masks = segmenter.segment(points=points or None, boxes=boxes, proposals=props) if len(props) \
            else np.zeros_like(props)
        out[kind] = PromptVariant(kind, points, boxes, np.asarray(masks, bool))
    return out


def prompt_ablation(model, evaluations, prompt_types=PROMPT_TYPES) -> PromptAblationResult:
    """Table V: full ZISVFM with box, random-point and K-Medoids-centre prompts on the same proposals M_o.

    Parameters
    ----------
    model : ZISVFM
        The pipeline whose runs ``evaluations`` hold.
    evaluations : list of SceneEvaluation
        As :func:`evaluate_scenes` returns.
    prompt_types : sequence of str
        The prompt types to compare.

    Returns
    -------
    PromptAblationResult
        ``{prompt_type: summary}``.
    """
    frames = {kind: [] for kind in prompt_types}
    for e in evaluations:
        variants = prompt_variants(model, e.scene.rgb, e.result.kept_proposals, prompt_types)
        for kind, v in variants.items():
            frames[kind].append(evaluate_frame(masks_to_labels(v.masks), e.scene.labels))
    return PromptAblationResult({kind: summarize(f) for kind, f in frames.items()})


def prompting_gain(scene, result) -> dict:
    """One scene's metrics without stage 3 and with it (what point prompting adds, Sec. III-E).

    Without stage 3 is ZISVFM- (the object proposals M_o as the result), with it ZISVFM (the
    prompted masks).

    Parameters
    ----------
    scene : Scene
        The frame, with ground-truth ``labels``.
    result : SegmentationResult
        ``ZISVFM.segment``'s result on ``scene`` (``kept_proposals`` and ``labels`` are read).

    Returns
    -------
    dict
        ``{"ZISVFM- (proposals M_o)": metrics, "ZISVFM (point prompts)": metrics}``, each
        :func:`~zisvfm_lite.evaluation.metrics.evaluate_frame`'s.

    Raises
    ------
    ValueError
        If ``scene`` has no labels.
    """
    if scene.labels is None:
        raise ValueError(f"scene: {scene.name!r} has no labels to evaluate against")
    return {"ZISVFM- (proposals M_o)": evaluate_frame(masks_to_labels(result.kept_proposals), scene.labels),
            "ZISVFM (point prompts)": evaluate_frame(result.labels, scene.labels)}


# ----------------------------------------------------------------------------------------------
# The reproduction runner from a notebook (Tables I / II, Fig. 9 from stored scores)
# ----------------------------------------------------------------------------------------------

def reproduction_folder(output_dir=None) -> Path:
    """Where a notebook's runs go.

    Parameters
    ----------
    output_dir : str or Path or None
        The notebook's output folder; None or "" for an interactive session that should
        leave nothing behind.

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


def run_methods(dataset: str, root, methods, folder, config, limit=None, taus=None, backends=None) -> dict:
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
        With taus, the ZISVFM- run also stores the Fig. 9 sweep.
    backends : Backends or None
        The model roles (default: those ``config.backend`` names).

    Returns
    -------
    dict
        ``{method: run folder}``.
    """
    from ..pipeline import resolve_backends
    from ..scenes.datasets import open_dataset
    from .runner import run_reproduction

    _quiet_tqdm_import()
    methods = list(methods)
    unknown = [m for m in methods if m not in PAPER_METHODS]
    if unknown:
        raise ValueError(f"methods: expected some of {PAPER_METHODS}, got {unknown}")
    reader = open_dataset(dataset, root)
    backends = backends if backends is not None else resolve_backends(config, verbose=False)
    runs = {}
    for method in methods:
        out = Path(folder) / method
        run_reproduction(dataset, root, method, out, config=config, limit=limit, backends=backends,
                         progress=False, plots=True, reader=reader, verbose=False,
                         taus=taus if method == "zisvfm-" else None)
        runs[method] = out
    return runs


def _quiet_tqdm_import() -> None:
    """Import ``tqdm.auto`` (the runner's progress bar) without its "IProgress not found"
    warning, which it prints in a kernel without ipywidgets even when the bar is disabled."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import tqdm.auto  # noqa: F401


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
    from .records import read_json

    path = Path(run_dir) / "tau_sweep.json"
    if not path.is_file():
        raise FileNotFoundError(f"{run_dir}: no tau_sweep.json; run zisvfm- with taus=... first")
    return TauSweepResult.from_stored(read_json(path))
