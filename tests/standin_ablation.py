"""What each part of the stand-ins earns: ``python tests/standin_ablation.py [NAME=JSON ...]``.

Runs the stand-in pipeline on the bundled scenes, the synthetic tuning set and (when present) the
real samples, once with the default options and once per ``NAME={"proposals_...": value}`` (keyword
arguments of ``PipelineConfig(standin_options=...)``), and prints the mean overlap F per group and
over the synthetic frames. Parts whose removal costs less than 1 point there were removed (issue 26);
with no arguments it ablates the parts that stayed. Every figure is stand-in output.
"""
import json
import sys

import numpy as np

from zisvfm_lite.benchmarks.standins import _one_thread, _scene_groups, evaluate_scene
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
    _one_thread()
    groups = _scene_groups()
    for name, options in variants.items():
        model = ZISVFM(PipelineConfig(backend="standin", standin_options=options), verbose=False)
        row, synthetic = [], []
        for title, scenes in groups:
            f = [evaluate_scene(model, s)[0]["+ prompts"]["overlap_f"] for s in scenes]
            row.append(f"{title.split()[0]} {100 * np.mean(f):.1f}")
            if not title.startswith("real"):
                synthetic += f
        print(f"{name:40s} " + "  ".join(row) + f"  synthetic {100 * np.mean(synthetic):.1f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
