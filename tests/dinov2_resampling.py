"""How far the DINOv2 resampling rules are from the released code (issue 25): ``python -m tests.dinov2_resampling``.

On random official-format weights of the register variants at 480 x 640, prints the largest relative
gap of the last block's keys from the released forward (``official_dinov2_reference.py``) and in how
many of 8 frames Eq. (3)'s background patch agrees with the released code, for the kit's default
(``"released"``) and for the hub's rule (``"official"``).
"""
import sys

from tests.models import test_models_dinov2 as t
from zisvfm_lite import background_patch_index, cls_softmax_attention, entropy_weights


def main() -> int:
    for variant in ("vits14_reg", "vitb14_reg"):
        state = t.official_state_dict(variant, seed=11)
        model = t._official_model(variant, state)
        row = []
        for rule in t.POS_EMBED_INTERPOLATIONS:
            desc = t.DinoV2Descriptor(model, pos_embed_interpolation=rule)
            gaps, same = [], 0
            for seed in range(8):
                rgb = t._photo(480, 640, seed=100 + seed)
                raw, keys = t._reference(state, desc, rgb, variant, t.RELEASED_INTERPOLATION)
                f = desc.describe(rgb)
                gaps.append(t._relative_gap(f.keys, keys))
                a = cls_softmax_attention(f.attention, f.attention_mass)
                same += background_patch_index(a, entropy_weights(f.attention)) == t._released_background_patch(raw)
            row.append(f"{rule}: max key gap {max(gaps):.1e}, patch {same}/8")
        print(f"{variant:12s} " + " | ".join(row))
    return 0


if __name__ == "__main__":
    sys.exit(main())
