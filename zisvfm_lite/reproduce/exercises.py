"""The lessons' exercises: masks built from labels, and the real models when their checkpoints exist.

Each exercise on the real models is off unless the lesson's ``use_real_models`` switch is on and
the checkpoints are in the cache (:func:`real_models_skipped`), so a headless run prints the same
sentence on every machine; the results are named types that :mod:`zisvfm_lite.viz` draws.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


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
    import cv2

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
    from ..models.checkpoints import checkpoints_available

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
    from ..config import PipelineConfig
    from ..pipeline import ZISVFM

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
    from ..config import PipelineConfig
    from ..pipeline import ZISVFM

    skipped = real_models_skipped(use_real_models)
    if skipped:
        return HeadWeights(skipped=skipped)
    model = ZISVFM(PipelineConfig(backend="foundation", seed=seed, device=device), verbose=False)
    result = model.segment(scene.rgb, scene.depth, scene.intrinsics)
    return HeadWeights(result.entropies, result.weights, result.features)
