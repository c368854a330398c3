"""From masks to grasps (Sec. IV-G): the kit's output in the form a robot's grasp planner reads.

  camera      checked intrinsics (missing or default ones are refused), --K parsing
  pointcloud  one point cloud per object in metres, camera frame; centroid, extent, principal axes
  support     the support plane under the objects (RANSAC on the background): which way is up
  ply         point clouds as PLY files
  graspnet    Contact-GraspNet's ``inference.py --np_path`` input file (rgb, depth in m, K, segmap)
  grasps      a top-down grasp candidate per object: a TEACHING HEURISTIC, not Contact-GraspNet
  cli         ``python -m zisvfm_lite export-grasp-input``
"""
from .camera import intrinsics_from_matrix, intrinsics_problem, parse_intrinsics, require_intrinsics
from .graspnet import (GRASPNET_KEYS, check_graspnet_dict, consecutive_segmap, contact_graspnet_input, depth_mm_to_m,
                       load_contact_graspnet_input, save_contact_graspnet_input)
from .grasps import (PANDA_MAX_WIDTH_M, TEACHING_HEURISTIC, GraspCandidate, grasps_table, judge_grasp,
                     top_down_grasp, top_down_grasps)
from .ply import write_ply
from .support import SupportPlane, support_plane
from .pointcloud import (ObjectCloud, backproject, cloud_statistics, clouds_table, object_clouds, orient,
                         principal_axes)

__all__ = [
    "intrinsics_problem", "require_intrinsics", "intrinsics_from_matrix", "parse_intrinsics", "backproject",
    "principal_axes", "orient", "cloud_statistics", "ObjectCloud", "object_clouds", "clouds_table", "write_ply",
    "SupportPlane", "support_plane",
    "GRASPNET_KEYS", "contact_graspnet_input", "save_contact_graspnet_input", "load_contact_graspnet_input",
    "check_graspnet_dict", "consecutive_segmap", "depth_mm_to_m", "GraspCandidate", "judge_grasp", "top_down_grasp",
    "top_down_grasps", "grasps_table", "TEACHING_HEURISTIC", "PANDA_MAX_WIDTH_M",
]
