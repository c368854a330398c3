"""Input checks shared by every public function.

Each helper raises ``ValueError`` (or ``TypeError``) naming the argument and what was expected,
so a user who passes the wrong thing learns which argument and why, not a numpy broadcast error
three calls deeper.

  arrays   masks, label maps, RGB and depth images (shapes, dtypes, finite values)
  scalars  the settings of PipelineConfig and of the SAM generator (numbers, choices, flags)
  frames   depth units (millimetres) and the image size the pipeline accepts
"""
from .arrays import (to_numpy, check_ndim, check_finite, as_mask_stack, as_label_map, as_rgb_image, as_depth_image)
from .scalars import (check_probability, check_positive_int, check_number, check_int, check_bool, check_choice,
                      check_amg_settings)
from .frames import (check_depth_units, as_metric_depth, check_image_size, DEPTH_MEDIAN_RANGE_MM, MIN_IMAGE_SIDE,
                     MAX_TESTED_SIDE)

__all__ = ["to_numpy", "check_ndim", "check_finite", "as_mask_stack", "as_label_map", "as_rgb_image",
           "as_depth_image", "check_probability", "check_positive_int", "check_number", "check_int", "check_bool",
           "check_choice", "check_amg_settings", "check_depth_units", "as_metric_depth", "check_image_size",
           "DEPTH_MEDIAN_RANGE_MM", "MIN_IMAGE_SIDE", "MAX_TESTED_SIDE"]
