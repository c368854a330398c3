"""From masks to grasps (Sec. IV-G): the kit's output in the form a robot's grasp planner reads.

  pointcloud  one point cloud per object in metres, camera frame; centroid, extent, principal axes;
              PLY files; the support plane under the objects (RANSAC on the background): which way is up
  graspnet    Contact-GraspNet's ``inference.py --np_path`` input file (rgb, depth in m, K, segmap)
  grasps      a top-down grasp candidate per object: a TEACHING HEURISTIC, not Contact-GraspNet
  cli         ``python -m zisvfm_lite export-grasp-input``
"""
from ..camera import backproject, intrinsics_from_matrix, intrinsics_problem, parse_intrinsics, require_intrinsics
from .graspnet import (GRASPNET_KEYS, check_graspnet_dict, contact_graspnet_input, depth_mm_to_m,
                       load_contact_graspnet_input, save_contact_graspnet_input)
from .grasps import (PANDA_MAX_WIDTH_M, TEACHING_HEURISTIC, GraspCandidate, grasps_table, judge_grasp,
                     top_down_grasp, top_down_grasps)
from .pointcloud import (ObjectCloud, SupportPlane, cloud_statistics, clouds_table, object_clouds, orient,
                         principal_axes, support_plane, write_ply)

__all__ = [
    "intrinsics_problem", "require_intrinsics", "intrinsics_from_matrix", "parse_intrinsics", "backproject",
    "principal_axes", "orient", "cloud_statistics", "ObjectCloud", "object_clouds", "clouds_table", "write_ply",
    "SupportPlane", "support_plane",
    "GRASPNET_KEYS", "contact_graspnet_input", "save_contact_graspnet_input", "load_contact_graspnet_input",
    "check_graspnet_dict", "depth_mm_to_m", "GraspCandidate", "judge_grasp", "top_down_grasp",
    "top_down_grasps", "grasps_table", "TEACHING_HEURISTIC", "PANDA_MAX_WIDTH_M",
]
