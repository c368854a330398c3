"""The registry facts behind lesson 05's "swap the models" table."""
import pytest

from zisvfm_lite.constants import PAPER_PAIR
from zisvfm_lite.models.checkpoints import LESSON_PAIRS, model_pair_facts


def test_patch_grid_follows_the_descriptor():
    assert model_pair_facts("vit_h", "vitb14_reg").patch_size == 14
    assert model_pair_facts("vit_h", "dinov3_vitb16").patch_size == 16
    paper = model_pair_facts(*PAPER_PAIR)
    assert paper.is_paper_pair and paper.patch_grid == (35, 46)          # ceil(480 / 14), ceil(640 / 14)
    newer = model_pair_facts("sam2.1_hiera_large", "dinov3_vitb16", image_shape=(481, 640))
    assert not newer.is_paper_pair and newer.patch_grid == (31, 40)       # padded up to a multiple of 16
    assert "DINOv3 License" in newer.licences and newer.weights.startswith("gated")


def test_in_cache_reads_the_given_folder(tmp_path):
    from zisvfm_lite.models.checkpoints import checkpoint_spec

    assert not model_pair_facts(*PAPER_PAIR, cache_dir=tmp_path).in_cache
    for family, key in zip(("sam", "vit"), PAPER_PAIR):
        (tmp_path / checkpoint_spec(family, key).filename).write_bytes(b"x")
    assert model_pair_facts(*PAPER_PAIR, cache_dir=tmp_path).in_cache


def test_unknown_models_are_refused():
    with pytest.raises(ValueError):
        model_pair_facts("vit_x", "vitb14_reg")
    assert len(LESSON_PAIRS) == 3 and LESSON_PAIRS[0] == PAPER_PAIR
