"""Weight-free classical STAND-INS for the paper's models (teaching and testing only).

* :class:`DepthProposalGenerator` - for SAM's automatic mask generator on colorized depth
  (stage 1): multi-granularity region merging over depth jumps and (concave) creases of the
  back-projected depth, on SAM's point grid, with SAM's stability score and box NMS.
* :class:`HandcraftedPatchDescriptor` - for DINOv2's last-layer attention and keys
  (stage 2): six interpretable colour / texture cues as "heads".
* :class:`GrabCutPromptedSegmenter` - for SAM's prompted predictor on RGB (stage 3).
* :func:`build_standin_backends` - all three as one ``Backends``.

They share the interfaces of ``zisvfm_lite.models.interfaces`` with the real models, so
the pipeline cannot tell them apart; every one says "stand-in" in its ``name`` and has
``is_standin = True``. Their results are NOT the paper's.
"""
from .backends import build_standin_backends
from .descriptor import HandcraftedPatchDescriptor
from .proposals import DepthProposalGenerator, StandinWarning
from .segmenter import GrabCutPromptedSegmenter

__all__ = ["DepthProposalGenerator", "HandcraftedPatchDescriptor", "GrabCutPromptedSegmenter",
           "build_standin_backends", "StandinWarning"]
