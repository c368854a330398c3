"""Input checks shared by every public function.

The one path every check takes: a wrong Python type is a ``TypeError``, a wrong value (out of
range, not a choice, an array of the wrong shape or dtype) a ``ValueError``, each naming the
argument and what was expected, so a user learns which argument and why, not a numpy broadcast
error three calls deeper. ``PipelineConfig`` runs them all when it is made.

  arrays   masks, label maps, RGB and depth images (shapes, dtypes, finite values, depth in
           millimetres) and the image size the pipeline accepts
  scalars  the settings of PipelineConfig and of the SAM generator (numbers, choices, flags)
"""
from .arrays import (to_numpy, check_ndim, check_finite, as_mask_stack, as_label_map, as_rgb_image, as_depth_image,
                     check_depth_units, as_metric_depth, check_image_size, DEPTH_MEDIAN_RANGE_MM, MIN_IMAGE_SIDE,
                     MAX_TESTED_SIDE)
from .scalars import (check_probability, check_positive_int, check_number, check_int, check_bool, check_choice,
                      check_amg_settings)

__all__ = ["to_numpy", "check_ndim", "check_finite", "as_mask_stack", "as_label_map", "as_rgb_image",
           "as_depth_image", "check_probability", "check_positive_int", "check_number", "check_int", "check_bool",
           "check_choice", "check_amg_settings", "check_depth_units", "as_metric_depth", "check_image_size",
           "DEPTH_MEDIAN_RANGE_MM", "MIN_IMAGE_SIDE", "MAX_TESTED_SIDE"]
