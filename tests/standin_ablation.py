"""What each part of the stand-ins earns: ``python -m tests.standin_ablation [NAME=JSON ...]``.

Runs the stand-in pipeline on the bundled scenes, the synthetic tuning set and (when present) the
real samples, once with the default options and once per ``NAME={"proposals_...": value}`` (keyword
arguments of ``PipelineConfig(standin_options=...)``), and prints the mean overlap F per group and
over the synthetic frames. Parts whose removal costs less than 1 point there were removed (issue 26);
with no arguments it ablates the parts that stayed. Every figure is stand-in output.

Measured for issue 26 (moved here from the README), overlap F in %, "synthetic" = the 5 bundled
and the 7 tuning frames together. The parts removed then: RANSAC support planes (removing them
gained 0.7), contact walls (-0.1), the internal-wall penalty of unions (-0.4), the filling of
dropouts (-0.8). Last measured after issue 29's bounded descriptor keys (``KEY_BOUND``)
(``python -m tests.standin_ablation``, one thread)::

    switched off                               bundled  tuning  real  synthetic
    nothing (default)                             90.6    87.2  81.3       88.6
    descriptor_detrend=False                      89.1    80.7  81.3       84.2
    proposals_min_thickness_px=0 (no sliver)      89.5    86.5  81.0       87.7
    proposals_smoothing_sigma=2.0 (no terrace)    87.6    87.2  81.3       87.4
    descriptor_common_share=None                  60.9    88.5  55.2       77.0
    descriptor_rarity_radius=None                 91.7    81.6  81.3       85.8

The real frames are only checked, never tuned on.
"""
import json
import sys

import numpy as np

from tests.benchmarks import one_thread
from tests.benchmarks.standins import scene_groups, evaluate_scene
from zisvfm_lite.pipeline import ZISVFM, PipelineConfig

#: The parts that stayed, each switched off (what issue 26 measured them to earn).
KEPT_PARTS = {"no descriptor detrend": {"descriptor_detrend": False},
              "no sliver rule": {"proposals_min_thickness_px": 0},
              "fixed 2 px smoothing (no terrace rule)": {"proposals_smoothing_sigma": 2.0},
              "no common-appearance gain": {"descriptor_common_share": None},
              "no rarity radius": {"descriptor_rarity_radius": None}}


def main(argv=None) -> int:
    args = sys.argv[1:] if argv is None else argv
    variants = {"default": {}}
    variants.update({name: json.loads(text) for name, _, text in (a.partition("=") for a in args)} if args
                    else KEPT_PARTS)
    groups = scene_groups()
    for name, options in variants.items():
        model = ZISVFM(PipelineConfig(backend="standin", standin_options=options), verbose=False)
        row, synthetic = [], []
        for title, scenes in groups:
            with one_thread():
                f = [evaluate_scene(model, s)[0]["+ prompts"]["overlap_f"] for s in scenes]
            row.append(f"{title.split()[0]} {100 * np.mean(f):.1f}")
            if not title.startswith("real"):
                synthetic += f
        print(f"{name:40s} " + "  ".join(row) + f"  synthetic {100 * np.mean(synthetic):.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
