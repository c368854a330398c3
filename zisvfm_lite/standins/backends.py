"""``build_standin_backends``: the three weight-free stand-ins as one :class:`Backends`."""
from __future__ import annotations

from ..models.interfaces import Backends
from .descriptor import HandcraftedPatchDescriptor
from .proposals import DepthProposalGenerator
from .segmenter import GrabCutPromptedSegmenter

_PREFIXES = {"proposals_": DepthProposalGenerator, "descriptor_": HandcraftedPatchDescriptor,
             "segmenter_": GrabCutPromptedSegmenter}


def build_standin_backends(seed: int = 0, **options) -> Backends:
    """Stand-ins for SAM (stage 1 and 3) and DINOv2 (stage 2), deterministic for ``seed``.

    options are passed to the constructors, prefixed by role: ``proposals_points_per_side=16``,
    ``descriptor_layout_gain=0.0``, ``segmenter_iterations=2``. An unprefixed or unknown
    option raises ``ValueError``.

    Parameters
    ----------
    seed : int
        Seed of the stage-3 stand-in (GrabCut's GMM initialisation).
    **options
        Constructor options, prefixed by role (see above).

    Returns
    -------
    Backends
        The three stand-ins.
    """
    kwargs = {prefix: {} for prefix in _PREFIXES}
    for key, value in options.items():
        prefix = key.split("_", 1)[0] + "_"
        if prefix not in kwargs:
            raise ValueError(f"{key}: expected an option prefixed by one of {sorted(_PREFIXES)}, "
                             "e.g. proposals_points_per_side=16")
        kwargs[prefix][key[len(prefix):]] = value
    try:
        proposals, descriptor = (_PREFIXES[p](**kwargs[p]) for p in ("proposals_", "descriptor_"))
        segmenter = GrabCutPromptedSegmenter(seed=seed, **kwargs["segmenter_"])
    except TypeError as exc:
        raise ValueError(f"options: {exc}") from exc
    return Backends(proposals=proposals, descriptor=descriptor, segmenter=segmenter,
                    notes=["STAND-IN backends: classical, weight-free teaching models with the interfaces of SAM and "
                           "DINOv2; their numbers are not the paper's."])
