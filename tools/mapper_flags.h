// The flag tables of colmap_lidar_mapper, as data: one row per option
// (--Section.option, what it sets, help), shared by the subcommands that take
// the same options, and the old spellings still accepted with a warning.
#pragma once

#include <cstdint>
#include <string>

#include "sfm/lidar_mapper.h"
#include "sfm/mapper_commands.h"
#include "tools/cli.h"

namespace colmap_lidar {

// What the tables set that is not an option struct's field: switches the
// user gives as "skip" or "fix" and strings mapped onto enums after parsing.
struct MapperFlagValues {
  std::string output_type = "BIN";
  std::string cycle_mode = "transform";
  bool skip_bundle_adjustment = false, no_lidar_residuals = false, no_joint_residuals = false,
       fix_lidar_from_rig = false, fix_right_from_left = false;
  // Every stage's random sampling: the relative motions' and the
  // triangulation's RANSAC, the scans' key points. 0: each stage's own
  // default seed.
  uint64_t random_seed = 0;
};

inline FlagTable RelativeMotionFlags(RelativeMotionsOptions& o) {
  return {
      {"--RelativeMotion.min_num_matches", &o.min_num_matches,
       "verified matches between two stations to solve their motion"},
      {"--RelativeMotion.max_reprojection_error_px", &o.motion.max_reprojection_error_px,
       "inlier threshold, pixels"},
      {"--RelativeMotion.min_num_inliers", &o.motion.min_num_inliers, "fewest inliers for a motion"},
  };
}

// relative_motions only.
inline FlagTable RelativeMotionExtraFlags(RelativeMotionsOptions& o) {
  return {
      {"--RelativeMotion.seed", &o.motion.random_seed, "RANSAC seed"},
      {"--RelativeMotion.four_view_only", &o.four_view_only,
       "use 4-view correspondences only (no 3-view relaxation)", /*is_switch=*/true},
  };
}

// select_pairs.
inline FlagTable PairSelectionFlags(PairSelectionOptions& o) {
  return {
      {"--PairSelection.max_view_depth_m", &o.max_view_depth_m,
       "a camera sees its scan's surface up to this depth, m"},
      {"--PairSelection.voxel_size", &o.voxel_size, "voxel of the cameras' views, m"},
      {"--PairSelection.min_overlap", &o.min_overlap,
       "two stations are a pair when a camera of one sees this share of a view of the other"},
      {"--PairSelection.margin_deg", &o.margin_deg, "each view widened by this, degrees"},
      {"--PairSelection.drift_fraction", &o.drift_fraction,
       "and by this share of the scans' chain between the stations (its drift)"},
      {"--PairSelection.max_transition_tilt", &o.max_transition_tilt,
       "a voxel counts when the two cameras' images of its surface are stretched at most this "
       "much against each other (from the scan's normal there)"},
      {"--PairSelection.max_view_angle_deg", &o.max_view_angle_deg,
       "or, where the scan gives no normal, see it from directions at most this far apart, "
       "degrees"},
      {"--PairSelection.max_scale_ratio", &o.max_scale_ratio,
       "and from distances at most this ratio apart"},
      {"--PairSelection.fallback_neighbours", &o.fallback_neighbours,
       "a station the scans cannot place is paired with this many name-order neighbours each "
       "side"},
      {"--PairSelection.cross_side_pairs", &o.cross_side_pairs,
       "also match the left image of one station with the right of the other (twice the "
       "matching; by default left with left and right with right)"},
      {"--PairSelection.registration_voxel_size", &o.registration.voxel_size,
       "scans thinned to one point per voxel of this side for the registration, m"},
      {"--PairSelection.min_inlier_fraction", &o.registration.min_inlier_fraction,
       "a scan registers onto the previous one when this share of its points lands on it"},
  };
}

// extract_and_match and automatic: COLMAP's extraction and which pairs it
// matches (`pair_selection` is mapped onto the mode after parsing).
inline FlagTable ExtractAndMatchFlags(ColmapMatchingOptions& o, std::string& pair_selection) {
  return {
      {"--pair_selection", &pair_selection,
       "the image pairs COLMAP matches: scans (chosen from DATASET/lidar as select_pairs does, "
       "matched by colmap matches_importer), exhaustive (every pair) or none (features only)",
       false, {"scans", "exhaustive", "none"}},
      {"--max_num_features", &o.max_num_features, "SIFT features per image"},
      {"--colmap_path", &o.colmap_path, "the COLMAP program"},
  };
}

// The validation's options, for the mapper and filter_pairs alike.
inline FlagTable ValidationFlags(PairValidationOptions& v, MapperFlagValues& values) {
  return {
      {"--Validation.backbone_check", &v.backbone_check,
       "the mapper only (filter_pairs' motions carry no covariances): 1 (the mapper's "
       "default): each motion tested against the LiDAR backbone (the scans' own "
       "registrations, with their covariances); where it decides, the other checks do not "
       "judge; 0: skip it"},
      {"--Validation.backbone_false_rejection_rate", &v.backbone.false_rejection_rate,
       "backbone test: the chance that a correct motion is rejected (its chi-square bound)"},
      {"--Validation.backbone_max_sigma_m", &v.backbone.max_sigma_m,
       "backbone test: a prediction wider than this in some direction confirms nothing, m"},
      {"--Validation.backbone_max_sigma_deg", &v.backbone.max_sigma_deg,
       "backbone test: a prediction wider than this in some rotation confirms nothing, degrees"},
      {"--Validation.grid_check", &v.grid_check,
       "1: the occupancy-grid check (r_c both ways); 0: skip it"},
      {"--Validation.min_consistency_ratio", &v.min_consistency_ratio,
       "grid check: r_c both ways must exceed it"},
      {"--Validation.grid_resolution", &v.grid.resolution, "grid cell side, m"},
      {"--Validation.max_range", &v.grid.max_range,
       "scan range used by the grid, m; 0 = resolution / tan(angular_resolution_deg), where one "
       "range-image bin spans one cell (11.5 m at 0.1 m cells)"},
      {"--Validation.angular_resolution_deg", &v.grid.angular_resolution_deg,
       "bin of the range image that gives free space, degrees"},
      {"--Validation.grazing_margin", &v.grid.grazing_margin,
       "grid check: free space ends resolution / tan(grazing angle) short of each return (1) or "
       "one cell short (0, the paper's rule)"},
      {"--Validation.image_check", &v.image_check,
       "1: the image check (keypoints carried through the scans' depth must find their match "
       "all over the co-visible region); 0: skip it"},
      {"--Validation.cycle_check", &v.cycle_check,
       "1: the triplet cycle check on the pairs the other checks keep; 0: skip it"},
      {"--Validation.cycle_mode", &values.cycle_mode,
       "transform (rotation and translation, the paper's) or rotation (OpenMVG's)", false,
       {"transform", "rotation"}},
      {"--Validation.max_rotation_deg", &v.cycle.max_rotation_deg,
       "triplet rotation threshold, degrees"},
      {"--Validation.max_translation_m", &v.cycle.max_translation_m,
       "triplet translation threshold, m"},
      {"--Validation.relative_translation_tolerance", &v.cycle.relative_translation_tolerance,
       "or this fraction of the triplet's summed translations, where larger; 0 = the fixed "
       "threshold alone (the paper's)"},
      {"--Validation.prune", &v.cycle.prune,
       "cycle check: the pruned vote (1; the worst motion out, the rest recounted) or the "
       "paper's vote over all triplets (0)"},
      {"--Validation.min_success_rate", &v.cycle.min_success_rate, "r_s threshold"},
  };
}

// The mapper's stages after the validation, and its output.
inline FlagTable MapperStageFlags(LidarMapperOptions& m, MapperFlagValues& values) {
  JointBundleOptions& ba = m.refinement.bundle;
  JointRefinementOptions& r = m.refinement;
  return {
      {"--random_seed", &values.random_seed,
       "seed of every stage's random sampling (the relative motions' and the triangulation's "
       "RANSAC, the scans' key points; 0: each stage's default): another seed shows how much a "
       "result depends on it"},
      {"--Validation.revalidate", &m.revalidate,
       "1: validate again with the extrinsic the bundle adjustment refined, and redo the stages "
       "after it, when it moved by the amounts below"},
      {"--Validation.revalidate_min_rotation_deg", &m.revalidate_min_rotation_deg,
       "extrinsic change that triggers the second pass, degrees"},
      {"--Validation.revalidate_min_translation_m", &m.revalidate_min_translation_m,
       "or this change, m"},
      {"--PoseGraph.huber_scale", &m.pose_graph.huber_scale,
       "Huber loss scale of the SE(3) log residual"},
      {"--PoseGraph.max_num_iterations", &m.pose_graph.max_num_iterations, "Ceres iterations"},
      {"--PoseGraph.max_tree_disagreement_deg", &m.pose_graph.max_tree_disagreement_deg,
       "motions farther than this from the spanning tree's poses are left out, degrees"},
      {"--PoseGraph.max_tree_disagreement_m", &m.pose_graph.max_tree_disagreement_m,
       "or farther than this, m"},
      {"--Triangulation.max_reprojection_error_px", &m.triangulation.max_reprojection_error_px,
       "inlier threshold, pixels"},
      {"--Triangulation.min_num_views", &m.triangulation.min_num_views, "fewest images of a point"},
      {"--Triangulation.min_angle_deg", &m.triangulation.min_triangulation_angle_deg,
       "smallest angle between the rays of a sample, and of the refined point's inliers, degrees"},
      {"--BundleAdjustment.skip", &values.skip_bundle_adjustment,
       "no joint bundle adjustment: poses of the pose graph, points of the triangulation", true},
      {"--BundleAdjustment.no_lidar", &values.no_lidar_residuals,
       "leave out the LiDAR point-to-plane residuals between scans", true},
      {"--BundleAdjustment.no_joint", &values.no_joint_residuals,
       "leave out the joint residuals (visual points to LiDAR planes)", true},
      {"--BundleAdjustment.fix_lidar_from_rig", &values.fix_lidar_from_rig,
       "keep rig.json's lidar_from_rig instead of refining it", true},
      {"--BundleAdjustment.fix_right_from_left", &values.fix_right_from_left,
       "keep rig.json's rotation of the right camera instead of refining it against the LiDAR "
       "(its baseline is always kept)", true},
      {"--BundleAdjustment.max_reprojection_error_px", &ba.max_reprojection_error_px,
       "outlier threshold of the camera residuals, pixels"},
      {"--BundleAdjustment.max_lidar_error_m", &ba.max_lidar_error_m,
       "outlier threshold of the LiDAR residuals, m"},
      {"--BundleAdjustment.max_joint_error_m", &ba.max_joint_error_m,
       "outlier threshold of the joint residuals, m"},
      {"--BundleAdjustment.min_angle_deg", &ba.min_triangulation_angle_deg,
       "a point whose rays meet at less than this after a round goes, degrees (0: never)"},
      {"--BundleAdjustment.camera_sigma_px", &ba.camera_sigma_px,
       "weight: camera residuals are divided by it, pixels"},
      {"--BundleAdjustment.lidar_sigma_m", &ba.lidar_sigma_m,
       "weight: LiDAR residuals are divided by it, m"},
      {"--BundleAdjustment.joint_sigma_m", &ba.joint_sigma_m,
       "weight: joint residuals are divided by it, m"},
      {"--BundleAdjustment.camera_huber_px", &ba.camera_huber_px,
       "Huber loss scale of the camera residuals, pixels"},
      {"--BundleAdjustment.lidar_huber_m", &ba.lidar_huber_m,
       "Huber loss scale of the LiDAR residuals, m"},
      {"--BundleAdjustment.joint_huber_m", &ba.joint_huber_m,
       "Huber loss scale of the joint residuals, m"},
      {"--BundleAdjustment.max_num_iterations", &ba.max_num_iterations, "Ceres iterations per solve"},
      {"--BundleAdjustment.function_tolerance", &ba.function_tolerance,
       "a solve stops when an iteration lowers the cost by less than this fraction"},
      {"--BundleAdjustment.coarse_function_tolerance", &r.coarse_function_tolerance,
       "the same for the first round's first solve, which only brings the outliers out"},
      {"--BundleAdjustment.min_right_turn_px", &r.min_right_turn_px,
       "the right camera's rotation, refined in each round, is kept only while it turned by this "
       "much at the image, pixels"},
      {"--BundleAdjustment.min_extrinsic_information_ratio", &r.min_extrinsic_information_ratio,
       "lidar_from_rig is refined along a direction only where the observations' information is "
       "this multiple of rig.json's prior's; held at the given value otherwise"},
      {"--BundleAdjustment.max_extrinsic_change_sigmas", &r.max_extrinsic_change_sigmas,
       "a direction of lidar_from_rig pulled beyond this many sigmas of rig.json's calibration is "
       "held at the given value"},
      {"--BundleAdjustment.extrinsic_cross_check_sigmas",
       &r.extrinsic_cross_check_sigmas,
       "a direction of lidar_from_rig on which the LiDAR-LiDAR and the joint residuals disagree "
       "by more than this many sigmas, while one of them finds rig.json's value within this "
       "many, is held at the given value (0: no cross-check)"},
      {"--BundleAdjustment.max_hold_camera_rms_increase", &r.max_hold_camera_rms_increase,
       "the cross-check's holds are undone when the camera residuals' RMS rises by more than "
       "this fraction under them (0: never)"},
      {"--BundleAdjustment.max_solve_camera_median_increase", &r.max_solve_camera_median_increase,
       "a round whose solve raises the camera residuals' median by more than this fraction "
       "while no LiDAR residuals' median falls is undone and the rounds end (0 = never)"},
      {"--BundleAdjustment.min_extrinsic_fit_gain", &r.min_extrinsic_fit_gain,
       "after the rounds, the refined lidar_from_rig is kept only when some kind of residual's "
       "median is lower by at least this fraction than with rig.json's value held; otherwise "
       "rig.json's value is kept (0: no test)"},
      {"--BundleAdjustment.min_extrinsic_fit_gain_to_release_holds",
       &r.min_extrinsic_fit_gain_to_release_holds,
       "when that test's gain is at least this, the directions the pull test and the "
       "cross-check held at rig.json's value are released and the rounds run again (0: never)"},
      {"--BundleAdjustment.min_extrinsic_change_over_disagreement",
       &r.min_extrinsic_change_over_disagreement,
       "the cross-check holds nothing when lidar_from_rig's change (in rig.json's sigmas) is at "
       "least this multiple of the kinds' largest disagreement"},
      {"--BundleAdjustment.max_num_rounds", &r.max_num_rounds,
       "outer rounds (associate, solve, remove outliers, solve)"},
      {"--BundleAdjustment.min_relative_cost_change", &r.min_relative_cost_change,
       "rounds stop when the cost changes by less than this fraction (and lidar_from_rig by "
       "less than the two below)"},
      {"--BundleAdjustment.min_extrinsic_step_m", &r.min_extrinsic_step_m,
       "rounds go on while a round moves the LiDAR's origin in the rig by more than this (m)"},
      {"--BundleAdjustment.min_extrinsic_step_deg", &r.min_extrinsic_step_deg,
       "rounds go on while a round turns lidar_from_rig by more than this (degrees)"},
      {"--BundleAdjustment.key_point_spacing", &r.key_point_spacing,
       "LiDAR key points: one per voxel of this side, m"},
      {"--BundleAdjustment.max_key_points_per_scan", &r.max_key_points_per_scan,
       "LiDAR key points per scan"},
      {"--BundleAdjustment.max_station_distance", &r.max_station_distance,
       "LiDAR residuals join scans of stations closer than this, m"},
      {"--BundleAdjustment.max_neighbour_stations", &r.max_neighbour_stations,
       "LiDAR residuals join each scan to this many nearest stations"},
      {"--BundleAdjustment.max_association_distance", &r.max_association_distance,
       "a point takes a scan's plane only this close to a scan point, m"},
      {"--BundleAdjustment.max_joint_stations_per_point", &r.max_joint_stations_per_point,
       "a visual point meets the scans of at most this many of the stations that see it, the "
       "nearest first (0: all)"},
      {"--BundleAdjustment.plane_neighbours", &m.planes.num_neighbours,
       "scan points of a local plane"},
      {"--BundleAdjustment.max_plane_rms", &m.planes.max_plane_rms,
       "flatness a local plane needs, m"},
      {"--BundleAdjustment.max_plane_rms_quantile", &m.planes.max_plane_rms_quantile,
       "the joint residuals take only planes as flat as this quantile of the scan's own "
       "patches' rms, within [min_plane_rms_limit, max_plane_rms] (1 = max_plane_rms alone)"},
      {"--BundleAdjustment.min_plane_rms_limit", &m.planes.min_plane_rms_limit,
       "a scan's own flatness limit is never below this, m"},
      {"--BundleAdjustment.plane_voxel_size", &m.planes.index_voxel_size,
       "scans thinned to one point per voxel of this side before their planes are indexed, m "
       "(0 = every point)"},
      {"--Output.type", &values.output_type, "BIN or TXT", false, {"BIN", "TXT"}},
      {"--Output.cloud_voxel_size", &m.cloud_voxel_size,
       "voxel of the merged LiDAR cloud, m (0 = every point)"},
      {"--Output.rigs_and_frames", &m.rigs_and_frames,
       "1: each model also gets rigs.bin and frames.bin (COLMAP 3.12+; rigs.txt and frames.txt "
       "for TXT): the stereo rig and one frame per station"},
  };
}

// The mapper's old spellings of the validation switches.
inline DeprecatedFlagTable OldMapperSpellings(PairValidationOptions& v) {
  return {
      {"--Validation.no_cycle_check", "--Validation.cycle_check", &v.cycle_check, false},
      {"--Validation.no_image_check", "--Validation.image_check", &v.image_check, false},
  };
}

// filter_pairs' old spellings, before its flags took the mapper's names.
inline DeprecatedFlagTable OldFilterPairsSpellings(PairValidationOptions& v,
                                                   MapperFlagValues& values) {
  return {
      {"--min_consistency_ratio", "--Validation.min_consistency_ratio", &v.min_consistency_ratio},
      {"--grid_resolution", "--Validation.grid_resolution", &v.grid.resolution},
      {"--max_range", "--Validation.max_range", &v.grid.max_range},
      {"--angular_resolution_deg", "--Validation.angular_resolution_deg",
       &v.grid.angular_resolution_deg},
      {"--grazing_margin", "--Validation.grazing_margin", &v.grid.grazing_margin},
      {"--no_grid_check", "--Validation.grid_check", &v.grid_check, false},
      {"--no_image_check", "--Validation.image_check", &v.image_check, false},
      {"--cycle_check", "--Validation.cycle_check", &v.cycle_check, true},
      {"--cycle_mode", "--Validation.cycle_mode", &values.cycle_mode},
      {"--max_rotation_deg", "--Validation.max_rotation_deg", &v.cycle.max_rotation_deg},
      {"--max_translation_m", "--Validation.max_translation_m", &v.cycle.max_translation_m},
      {"--relative_translation_tolerance", "--Validation.relative_translation_tolerance",
       &v.cycle.relative_translation_tolerance},
      {"--prune", "--Validation.prune", &v.cycle.prune},
      {"--min_success_rate", "--Validation.min_success_rate", &v.cycle.min_success_rate},
  };
}

// relative_motions' old spellings.
inline DeprecatedFlagTable OldRelativeMotionSpellings(RelativeMotionsOptions& o) {
  return {
      {"--min_num_matches", "--RelativeMotion.min_num_matches", &o.min_num_matches},
      {"--max_reprojection_error_px", "--RelativeMotion.max_reprojection_error_px",
       &o.motion.max_reprojection_error_px},
      {"--min_num_inliers", "--RelativeMotion.min_num_inliers", &o.motion.min_num_inliers},
      {"--seed", "--RelativeMotion.seed", &o.motion.random_seed},
      {"--four_view_only", "--RelativeMotion.four_view_only", &o.four_view_only, true},
  };
}

}  // namespace colmap_lidar
