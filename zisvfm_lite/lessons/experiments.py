"""The experiments the lessons run in memory on a few scenes, and their exercises on the real models.

Tables IV and V and Fig. 9 (lesson 05), prompting's gain (lesson 03), masks built from labels
(lesson 01) and the real-model exercises (lessons 00 and 02). Each ablation re-uses one full
run per scene (:func:`evaluate_scenes`): the settings it varies only change the cheap steps
after the models (stage 2's scoring, the threshold, the prompts), so those steps are re-run
with the pipeline's own methods instead of running every model again; the rows equal what
``ZISVFM(config with that setting).segment`` gives (the tests check this). The results are
read-only ``{setting: summary}`` mappings that :mod:`zisvfm_lite.viz` draws.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field

import cv2
import numpy as np

from ..algorithms.label_maps import masks_to_labels
from ..config import PipelineConfig
from ..evaluation import evaluate_frame, summarize
from ..models.checkpoints import checkpoints_available
from ..pipeline import ZISVFM
from ..reproduce.sweep import TAUS, TauSweepResult, prediction_at, sweep_means
from ..validation import as_mask_stack

#: Table V's prompt types, in the lesson's order.
PROMPT_TYPES = ("box", "random", "kmedoids")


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
        :func:`~zisvfm_lite.evaluation.evaluate_frame` of ``result.labels`` against the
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
    return ZISVFM(dataclasses.replace(model.config, **changes), backends=model.backends, verbose=False)


def _stage2_scores(model, evaluation) -> np.ndarray:
    """Stage 2's per-mask background scores of one evaluation's independent proposals under ``model``."""
    r = evaluation.result
    return model.background_scores(r.features, r.independent_proposals).scores


def _no_prompt_summary(evaluations, scores, tau) -> dict:
    return summarize([evaluate_frame(prediction_at(e.result.independent_proposals, s, tau), e.scene.labels)
                      for e, s in zip(evaluations, scores)])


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


def scene_tau_sweep(model, evaluations, taus=TAUS) -> TauSweepResult:
    """Fig. 9 in memory: ZISVFM- (no point prompts) at every tau, as a stored run's sweep is computed.

    The background scores do not depend on tau, so each scene's scores are computed once
    (with the model's weighting) and only the threshold moves
    (:func:`zisvfm_lite.reproduce.sweep.sweep_means`, also behind a stored run's sweep).

    Parameters
    ----------
    model : ZISVFM
        The pipeline whose runs ``evaluations`` hold.
    evaluations : list of SceneEvaluation
        As :func:`evaluate_scenes` returns.
    taus : sequence of float
        The thresholds (default: the kit's one grid, :data:`zisvfm_lite.reproduce.sweep.TAUS`).

    Returns
    -------
    TauSweepResult
        ``{tau: summary}``.
    """
    variant = _variant(model)
    return sweep_means([(e.result.independent_proposals, _stage2_scores(variant, e), e.scene.labels)
                        for e in evaluations], taus)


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
        :func:`~zisvfm_lite.evaluation.evaluate_frame`'s.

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
    not exactly the union (as a generator's union mask would be), followed by every object's
    own mask.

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
    kernel = np.ones((5, 5), np.uint8)
    grown = [cv2.dilate(m.astype(np.uint8), kernel).astype(bool) for m in objects]
    pairs = [(i, j) for i in range(len(objects)) for j in range(i + 1, len(objects)) if (grown[i] & objects[j]).any()]
    unions = []
    for i, j in pairs[:int(max_unions)]:
        union = (objects[i] | objects[j]).astype(np.uint8)
        if erode_px:
            union = cv2.erode(union, np.ones((2 * erode_px + 1,) * 2, np.uint8))
        unions.append(union.astype(bool))
    if not unions:
        return objects
    return np.concatenate([np.stack(unions), objects])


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


@dataclass(frozen=True)
class BackendComparison:
    """The mask counts after each step, per backend, on one scene (:func:`compare_backends`).

    Attributes
    ----------
    counts : dict
        ``{backend: SegmentationResult.counts()}`` (``raw``, ``independent``, ``kept``, ``final``).
    skipped : str or None
        Why the real models were not run (then ``counts`` is empty).
    """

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
    device : str or None, optional
        The torch device of the real models.
    seed : int, default 0
        The pipeline's seed.

    Returns
    -------
    BackendComparison
        The counts per backend, or why they were not computed.
    """
    skipped = real_models_skipped(use_real_models)
    if skipped:
        return BackendComparison(skipped=skipped)
    counts = {}
    for backend in ("standin", "foundation"):
        model = ZISVFM(PipelineConfig(backend=backend, seed=seed, device=device), verbose=False)
        counts[backend] = model.segment(scene.rgb, scene.depth, scene.intrinsics).counts()
    return BackendComparison(counts=counts)


@dataclass(frozen=True)
class HeadWeights:
    """Stage 2's per-head entropies and weights on one scene (:func:`foundation_head_weights`).

    Attributes
    ----------
    entropies, weights : numpy.ndarray or None
        Eq. (1) and Eq. (2), one per head.
    features : object or None
        The descriptor's features (for the heads' names).
    skipped : str or None
        Why the real models were not run (then the other fields are None).
    """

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
    device : str or None, optional
        The torch device.
    seed : int, default 0
        The pipeline's seed.

    Returns
    -------
    HeadWeights
        Eq. (1) / (2) per head, or why they were not computed.
    """
    skipped = real_models_skipped(use_real_models)
    if skipped:
        return HeadWeights(skipped=skipped)
    model = ZISVFM(PipelineConfig(backend="foundation", seed=seed, device=device), verbose=False)
    result = model.segment(scene.rgb, scene.depth, scene.intrinsics)
    return HeadWeights(result.entropies, result.weights, result.features)
