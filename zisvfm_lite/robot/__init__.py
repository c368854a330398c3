"""From masks to grasps (Sec. IV-G): the kit's output in the form a robot's grasp planner reads.

  pointcloud  one point cloud per object in metres, camera frame; centroid, extent, principal axes;
              PLY files; the support plane under the objects (RANSAC on the background): which way is up;
              a top-down grasp candidate per object: a TEACHING HEURISTIC, not Contact-GraspNet
  cli         Contact-GraspNet's ``inference.py --np_path`` input file (rgb, depth in m, K, segmap), and
              ``python -m zisvfm_lite export-grasp-input``, which writes it for a frame
"""
from ..camera import backproject, intrinsics_from_matrix, intrinsics_problem, parse_intrinsics, require_intrinsics
from .cli import (GRASPNET_KEYS, check_graspnet_dict, contact_graspnet_input, load_contact_graspnet_input,
                  save_contact_graspnet_input)
from .pointcloud import (PANDA_MAX_WIDTH_M, TEACHING_HEURISTIC, GraspCandidate, ObjectCloud, SupportPlane,
                         cloud_statistics, clouds_table, grasps_table, judge_grasp, object_clouds, orient,
                         principal_axes, support_plane, top_down_grasp, top_down_grasps, write_ply)
