// colmap_lidar_mapper: the command line of colmap-lidar. Thin: each
// subcommand parses its flags and calls a Run... function (mapper_commands.h).
#include <iostream>
#include <string>

#include "tools/cli.h"
#include "sfm/lidar_mapper.h"
#include "sfm/mapper_commands.h"

int main(int argc, char** argv) {
  CLI::App app{
      "colmap_lidar_mapper: LiDAR-enhanced Structure-from-Motion on COLMAP "
      "databases (stereo stations + LiDAR scans -> metric COLMAP model)"};
  // Without subcommand: the whole pipeline (sfm/lidar_mapper.h).
  app.require_subcommand(0, 1);
  colmap_lidar::LidarMapperPaths mapper_paths;
  colmap_lidar::LidarMapperOptions mapper;
  std::string output_type = "BIN";
  bool no_cycle_check = false;
  bool no_image_check = false;
  app.add_option("--database_path", mapper_paths.database_path,
                 "COLMAP database after feature extraction and matching");
  app.add_option("--image_path", mapper_paths.image_path,
                 "image folder (for the points' colours)");
  app.add_option("--lidar_path", mapper_paths.lidar_path,
                 "folder of the scans, <station>.pcd|.ply|.bin");
  app.add_option("--rig_config", mapper_paths.rig_config_path,
                 "rig.json: stereo rig and the \"lidar\" extrinsic");
  app.add_option("--output_path", mapper_paths.output_path,
                 "folder for the models OUT/0, OUT/1, ... and report.json");
  app.add_option("--num_threads", mapper.num_threads, "threads, 0 = all cores")
      ->capture_default_str();
  app.add_option("--RelativeMotion.min_num_matches", mapper.motions.min_num_matches,
                 "verified matches between two stations to solve their motion")
      ->capture_default_str();
  app.add_option("--RelativeMotion.max_reprojection_error_px",
                 mapper.motions.motion.max_reprojection_error_px, "inlier threshold, pixels")
      ->capture_default_str();
  app.add_option("--RelativeMotion.min_num_inliers", mapper.motions.motion.min_num_inliers,
                 "fewest inliers for a motion")->capture_default_str();
  app.add_option("--Validation.min_consistency_ratio", mapper.validation.min_consistency_ratio,
                 "grid check: r_c both ways must exceed it")->capture_default_str();
  app.add_option("--Validation.grid_resolution", mapper.validation.grid.resolution,
                 "grid cell side, m")->capture_default_str();
  app.add_option("--Validation.max_range", mapper.validation.grid.max_range,
                 "scan range used by the grid, m; 0 = resolution / tan(angular_resolution_deg), "
                 "where one range-image bin spans one cell (11.5 m at 0.1 m cells)")->capture_default_str();
  app.add_flag("--Validation.no_cycle_check", no_cycle_check, "skip the triplet cycle check");
  app.add_flag("--Validation.no_image_check", no_image_check,
               "skip the image check (keypoints carried through the scans' depth must find "
               "their match all over the co-visible region)");
  app.add_option("--Validation.revalidate", mapper.revalidate,
                 "1: validate again with the extrinsic the bundle adjustment refined, and redo "
                 "the stages after it, when it moved by the amounts below")
      ->capture_default_str();
  app.add_option("--Validation.revalidate_min_rotation_deg", mapper.revalidate_min_rotation_deg,
                 "extrinsic change that triggers the second pass, degrees")->capture_default_str();
  app.add_option("--Validation.revalidate_min_translation_m",
                 mapper.revalidate_min_translation_m,
                 "or this change, m")->capture_default_str();
  app.add_option("--Validation.max_rotation_deg", mapper.validation.cycle.max_rotation_deg,
                 "triplet rotation threshold, degrees")->capture_default_str();
  app.add_option("--Validation.max_translation_m", mapper.validation.cycle.max_translation_m,
                 "triplet translation threshold, m")->capture_default_str();
  app.add_option("--Validation.relative_translation_tolerance",
                 mapper.validation.cycle.relative_translation_tolerance,
                 "or this fraction of the triplet's summed translations, where larger; 0 = the "
                 "fixed threshold alone (the paper's)")->capture_default_str();
  app.add_option("--Validation.prune", mapper.validation.cycle.prune,
                 "cycle check: the pruned vote (1; the worst motion out, the rest recounted) or "
                 "the paper's vote over all triplets (0)")->capture_default_str();
  app.add_option("--Validation.grazing_margin", mapper.validation.grid.grazing_margin,
                 "grid check: free space ends resolution / tan(grazing angle) short of each "
                 "return (1) or one cell short (0, the paper's rule)")->capture_default_str();
  app.add_option("--Validation.min_success_rate", mapper.validation.cycle.min_success_rate,
                 "r_s threshold")->capture_default_str();
  app.add_option("--PoseGraph.huber_scale", mapper.pose_graph.huber_scale,
                 "Huber loss scale of the SE(3) log residual")->capture_default_str();
  app.add_option("--PoseGraph.max_num_iterations", mapper.pose_graph.max_num_iterations,
                 "Ceres iterations")->capture_default_str();
  app.add_option("--PoseGraph.max_tree_disagreement_deg",
                 mapper.pose_graph.max_tree_disagreement_deg,
                 "motions farther than this from the spanning tree's poses are left out, degrees")
      ->capture_default_str();
  app.add_option("--PoseGraph.max_tree_disagreement_m", mapper.pose_graph.max_tree_disagreement_m,
                 "or farther than this, m")->capture_default_str();
  app.add_option("--Triangulation.max_reprojection_error_px",
                 mapper.triangulation.max_reprojection_error_px, "inlier threshold, pixels")
      ->capture_default_str();
  app.add_option("--Triangulation.min_num_views", mapper.triangulation.min_num_views,
                 "fewest images of a point")->capture_default_str();
  app.add_option("--Triangulation.min_angle_deg", mapper.triangulation.min_triangulation_angle_deg,
                 "smallest angle between the rays of a sample, degrees")->capture_default_str();
  bool skip_bundle_adjustment = false, no_lidar_residuals = false, no_joint_residuals = false,
       fix_lidar_from_rig = false, fix_right_from_left = false;
  colmap_lidar::JointBundleOptions& ba = mapper.refinement.bundle;
  app.add_flag("--BundleAdjustment.skip", skip_bundle_adjustment,
               "no joint bundle adjustment: poses of the pose graph, points of the triangulation");
  app.add_flag("--BundleAdjustment.no_lidar", no_lidar_residuals,
               "leave out the LiDAR point-to-plane residuals between scans");
  app.add_flag("--BundleAdjustment.no_joint", no_joint_residuals,
               "leave out the joint residuals (visual points to LiDAR planes)");
  app.add_flag("--BundleAdjustment.fix_lidar_from_rig", fix_lidar_from_rig,
               "keep rig.json's lidar_from_rig instead of refining it");
  app.add_flag("--BundleAdjustment.fix_right_from_left", fix_right_from_left,
               "keep rig.json's rotation of the right camera instead of refining it against "
               "the LiDAR (its baseline is always kept)");
  app.add_option("--BundleAdjustment.max_reprojection_error_px", ba.max_reprojection_error_px,
                 "outlier threshold of the camera residuals, pixels")->capture_default_str();
  app.add_option("--BundleAdjustment.max_lidar_error_m", ba.max_lidar_error_m,
                 "outlier threshold of the LiDAR residuals, m")->capture_default_str();
  app.add_option("--BundleAdjustment.max_joint_error_m", ba.max_joint_error_m,
                 "outlier threshold of the joint residuals, m")->capture_default_str();
  app.add_option("--BundleAdjustment.camera_sigma_px", ba.camera_sigma_px,
                 "weight: camera residuals are divided by it, pixels")->capture_default_str();
  app.add_option("--BundleAdjustment.lidar_sigma_m", ba.lidar_sigma_m,
                 "weight: LiDAR residuals are divided by it, m")->capture_default_str();
  app.add_option("--BundleAdjustment.joint_sigma_m", ba.joint_sigma_m,
                 "weight: joint residuals are divided by it, m")->capture_default_str();
  app.add_option("--BundleAdjustment.camera_huber_px", ba.camera_huber_px,
                 "Huber loss scale of the camera residuals, pixels")->capture_default_str();
  app.add_option("--BundleAdjustment.lidar_huber_m", ba.lidar_huber_m,
                 "Huber loss scale of the LiDAR residuals, m")->capture_default_str();
  app.add_option("--BundleAdjustment.joint_huber_m", ba.joint_huber_m,
                 "Huber loss scale of the joint residuals, m")->capture_default_str();
  app.add_option("--BundleAdjustment.max_num_iterations", ba.max_num_iterations,
                 "Ceres iterations per solve")->capture_default_str();
  app.add_option("--BundleAdjustment.min_right_turn_px", mapper.refinement.min_right_turn_px,
                 "the right camera's rotation, refined in the first round, is kept only when it "
                 "turned by this much at the image, pixels")->capture_default_str();
  app.add_option("--BundleAdjustment.max_num_rounds", mapper.refinement.max_num_rounds,
                 "outer rounds (associate, solve, remove outliers, solve)")->capture_default_str();
  app.add_option("--BundleAdjustment.min_relative_cost_change",
                 mapper.refinement.min_relative_cost_change,
                 "rounds stop when the cost changes by less than this fraction")
      ->capture_default_str();
  app.add_option("--BundleAdjustment.key_point_spacing", mapper.refinement.key_point_spacing,
                 "LiDAR key points: one per voxel of this side, m")->capture_default_str();
  app.add_option("--BundleAdjustment.max_key_points_per_scan",
                 mapper.refinement.max_key_points_per_scan, "LiDAR key points per scan")
      ->capture_default_str();
  app.add_option("--BundleAdjustment.max_station_distance",
                 mapper.refinement.max_station_distance,
                 "LiDAR residuals join scans of stations closer than this, m")
      ->capture_default_str();
  app.add_option("--BundleAdjustment.max_neighbour_stations",
                 mapper.refinement.max_neighbour_stations,
                 "LiDAR residuals join each scan to this many nearest stations")
      ->capture_default_str();
  app.add_option("--BundleAdjustment.max_association_distance",
                 mapper.refinement.max_association_distance,
                 "a point takes a scan's plane only this close to a scan point, m")
      ->capture_default_str();
  app.add_option("--BundleAdjustment.plane_neighbours", mapper.planes.num_neighbours,
                 "scan points of a local plane")->capture_default_str();
  app.add_option("--BundleAdjustment.max_plane_rms", mapper.planes.max_plane_rms,
                 "flatness a local plane needs, m")->capture_default_str();
  app.add_option("--Output.type", output_type, "BIN or TXT")
      ->check(CLI::IsMember({"BIN", "TXT"}))->capture_default_str();
  app.add_option("--Output.cloud_voxel_size", mapper.cloud_voxel_size,
                 "voxel of the merged LiDAR cloud, m (0 = every point)")->capture_default_str();

  std::string database_path, model_path, dataset_path;
  colmap_lidar::ColmapMatchingOptions matching;
  std::string rig_config_path, output_path;
  colmap_lidar::RelativeMotionsOptions motions;
  colmap_lidar::FilterPairsPaths filter_paths;
  colmap_lidar::FilterPairsOptions filter_options;
  colmap_lidar::PairValidationOptions& validation = filter_options.validation;
  bool no_grid_check = false;
  bool no_filter_image_check = false;
  std::string cycle_mode = "transform";

  CLI::App* info = app.add_subcommand(
      "database_info",
      "Print, as JSON, the numbers of cameras, images, keypoints, matched "
      "pairs, verified pairs by config and inlier matches of a COLMAP database");
  info->add_option("--database_path", database_path, "COLMAP database (SQLite)")
      ->required();

  CLI::App* model_info = app.add_subcommand(
      "model_info",
      "Print, as JSON, the numbers of cameras, images, points and observations "
      "of a COLMAP sparse model (binary or text)");
  model_info->add_option("--input_path", model_path, "folder of a COLMAP sparse model")
      ->required();

  CLI::App* extract = app.add_subcommand(
      "extract_and_match",
      "Run COLMAP's feature_extractor (one camera per folder, intrinsics from rig.json) and "
      "exhaustive_matcher on DATASET/images, then print the database's counts");
  extract->add_option("--dataset_path", dataset_path, "dataset folder (images/, rig.json)")
      ->required();
  extract->add_option("--database_path", database_path,
                      "database to create (default DATASET/database.db)");
  extract->add_option("--max_num_features", matching.max_num_features,
                      "SIFT features per image")->capture_default_str();
  extract->add_option("--num_threads", matching.num_threads, "COLMAP threads, -1 = all cores")
      ->capture_default_str();
  extract->add_option("--colmap_path", matching.colmap_path, "the COLMAP program")
      ->capture_default_str();

  CLI::App* relative = app.add_subcommand(
      "relative_motions",
      "Solve the metric relative motion (left_j_from_left_i) of every station pair with "
      "enough verified matches, from 3-view (stereo triangulation + RANSAC P3P) or 4-view "
      "(3D-3D registration) correspondences refined on reprojection error; write the CSV");
  relative->add_option("--database_path", database_path, "COLMAP database after matching")
      ->required();
  relative->add_option("--rig_config", rig_config_path, "rig.json (stereo rig)")->required();
  relative->add_option("--output_path", output_path, "CSV to write")->required();
  relative->add_option("--min_num_matches", motions.min_num_matches,
                       "verified matches between two stations to try them")
      ->capture_default_str();
  relative->add_option("--max_reprojection_error_px", motions.motion.max_reprojection_error_px,
                       "inlier threshold, pixels")->capture_default_str();
  relative->add_option("--min_num_inliers", motions.motion.min_num_inliers,
                       "fewest inliers for a motion")->capture_default_str();
  relative->add_option("--num_threads", motions.num_threads, "threads, 0 = all cores")
      ->capture_default_str();
  relative->add_option("--seed", motions.motion.random_seed, "RANSAC seed")->capture_default_str();
  relative->add_flag("--four_view_only", motions.four_view_only,
                     "use 4-view correspondences only (no 3-view relaxation)");

  CLI::App* filter = app.add_subcommand(
      "filter_pairs",
      "Validate the relative motions with the LiDAR scans (occupancy-grid consistency r_c "
      "both ways, and optionally triplet cycle checks with a success rate per pair); mark "
      "every image pair of a rejected station pair DEGENERATE in the database (originals "
      "kept) and write the validation CSV");
  filter->add_option("--database_path", filter_paths.database_path, "COLMAP database")
      ->required();
  filter->add_option("--rig_config", filter_paths.rig_config_path,
                     "rig.json with the \"lidar\" extrinsic")->required();
  filter->add_option("--lidar_path", filter_paths.lidar_path,
                     "folder of the scans, <station>.pcd|.ply|.bin");
  filter->add_option("--motions_path", filter_paths.motions_path,
                     "relative_motions CSV")->required();
  filter->add_option("--output_path", filter_paths.output_path, "validation CSV to write")
      ->required();
  filter->add_option("--min_consistency_ratio", validation.min_consistency_ratio,
                     "r_c threshold, both directions must exceed it")->capture_default_str();
  filter->add_option("--grid_resolution", validation.grid.resolution, "grid cell side, m")
      ->capture_default_str();
  filter->add_option("--max_range", validation.grid.max_range,
                     "scan points farther than this are ignored, m; 0 = resolution / tan(angular_resolution_deg), "
                 "where one range-image bin spans one cell (11.5 m at 0.1 m cells)")->capture_default_str();
  filter->add_option("--angular_resolution_deg", validation.grid.angular_resolution_deg,
                     "bin of the range image that gives free space, degrees")
      ->capture_default_str();
  filter->add_flag("--no_grid_check", no_grid_check, "skip the grid check (cycle check only)");
  filter->add_flag("--no_image_check", no_filter_image_check,
                   "skip the image check (keypoints carried through the scans' depth must find "
                   "their match all over the co-visible region)");
  filter->add_flag("--cycle_check", validation.cycle_check,
                   "also run the triplet cycle check on the pairs the grid check keeps");
  filter->add_option("--cycle_mode", cycle_mode,
                     "transform (rotation and translation, the paper's) or rotation "
                     "(OpenMVG's)")
      ->check(CLI::IsMember({"transform", "rotation"}))->capture_default_str();
  filter->add_option("--max_rotation_deg", validation.cycle.max_rotation_deg,
                     "a triplet passes below this rotation")->capture_default_str();
  filter->add_option("--max_translation_m", validation.cycle.max_translation_m,
                     "and this translation")->capture_default_str();
  filter->add_option("--relative_translation_tolerance",
                     validation.cycle.relative_translation_tolerance,
                     "or this fraction of the triplet's summed translations, where larger; 0 = "
                     "the fixed threshold alone (the paper's)")->capture_default_str();
  filter->add_option("--prune", validation.cycle.prune,
                     "cycle check: the pruned vote (1; the worst motion out, the rest "
                     "recounted) or the paper's vote over all triplets (0)")->capture_default_str();
  filter->add_option("--grazing_margin", validation.grid.grazing_margin,
                     "free space ends resolution / tan(grazing angle) short of each return (1) "
                     "or one cell short (0, the paper's rule)")->capture_default_str();
  filter->add_option("--min_success_rate", validation.cycle.min_success_rate,
                     "r_s threshold, passed / involved triplets")->capture_default_str();
  filter->add_option("--num_threads", validation.num_threads, "threads, 0 = all cores")
      ->capture_default_str();
  filter->add_flag("--reject_unvalidated", filter_options.reject_unvalidated,
                   "also mark the image pairs of station pairs that have verified matches but "
                   "no motion in the table (their motion failed or was not tried), so that "
                   "only validated station pairs reach colmap mapper");

  CLI::App* automatic = app.add_subcommand(
      "automatic",
      "COLMAP's feature extraction and matching on DATASET (skipped when "
      "DATASET/database.db exists), then the whole pipeline into OUT (default "
      "DATASET/sparse)");
  automatic->add_option("--dataset_path", dataset_path, "dataset folder (images/, lidar/, rig.json)")
      ->required();
  automatic->add_option("--output_path", output_path, "model folder; default DATASET/sparse");
  automatic->add_option("--max_num_features", matching.max_num_features,
                        "SIFT features per image")->capture_default_str();
  automatic->add_option("--num_threads", mapper.num_threads, "threads, 0 = all cores")
      ->capture_default_str();
  automatic->add_option("--colmap_path", matching.colmap_path, "the COLMAP program")
      ->capture_default_str();

  CLI::App* apply_rig = app.add_subcommand(
      "apply_rig",
      "Write the rig's intrinsics (rig.json) into the database cameras of its images where "
      "they differ, as COLMAP's rig_configurator does; the original rows are kept");
  apply_rig->add_option("--database_path", database_path, "COLMAP database (SQLite)")
      ->required();
  apply_rig->add_option("--rig_config", rig_config_path, "rig.json")->required();

  CLI::App* restore_all = app.add_subcommand(
      "restore_database",
      "Put back every row colmap-lidar changed (two_view_geometries, cameras) and drop the "
      "saved copies");
  restore_all->add_option("--database_path", database_path, "COLMAP database (SQLite)")
      ->required();

  CLI::App* restore = app.add_subcommand(
      "restore_two_view_geometries",
      "Put back the two_view_geometries rows that colmap-lidar saved before "
      "changing them, and drop the saved copy");
  restore->add_option("--database_path", database_path, "COLMAP database (SQLite)")
      ->required();

  if (const auto exit_code = colmap_lidar::ParseCommandLine(app, argc, argv)) {
    return *exit_code;
  }

  // The pipeline's flags, for the main command and `automatic`.
  mapper.validation.cycle_check = !no_cycle_check;
  mapper.validation.image_check = !no_image_check;
  mapper.format = output_type == "TXT" ? colmap_lidar::ModelFormat::kText
                                       : colmap_lidar::ModelFormat::kBinary;
  mapper.joint_bundle_adjustment = !skip_bundle_adjustment;
  mapper.refinement.bundle.use_lidar = !no_lidar_residuals;
  mapper.refinement.bundle.use_joint = !no_joint_residuals;
  mapper.refinement.bundle.refine_lidar_from_rig = !fix_lidar_from_rig;
  mapper.refinement.bundle.refine_right_from_left_rotation = !fix_right_from_left;
  if (app.get_subcommands().empty()) {
    return colmap_lidar::RunLidarMapper(mapper_paths, mapper, std::cout, std::cerr);
  }
  if (info->parsed()) {
    return colmap_lidar::RunDatabaseInfo(database_path, std::cout, std::cerr);
  }
  if (model_info->parsed()) {
    return colmap_lidar::RunModelInfo(model_path, std::cout, std::cerr);
  }
  if (extract->parsed()) {
    if (database_path.empty()) database_path = dataset_path + "/database.db";
    return colmap_lidar::RunExtractAndMatch(dataset_path, database_path, matching, std::cout,
                                            std::cerr);
  }
  if (relative->parsed()) {
    return colmap_lidar::RunRelativeMotions(database_path, rig_config_path, output_path,
                                            motions, std::cout, std::cerr);
  }
  if (filter->parsed()) {
    validation.grid_check = !no_grid_check;
    validation.image_check = !no_filter_image_check && !filter_paths.lidar_path.empty();
    validation.cycle.mode = cycle_mode == "rotation"
                                ? colmap_lidar::CycleCheckOptions::Mode::kRotation
                                : colmap_lidar::CycleCheckOptions::Mode::kTransform;
    if (validation.grid_check && filter_paths.lidar_path.empty()) {
      std::cerr << "error: --lidar_path is required for the grid check (or --no_grid_check)\n";
      return 2;
    }
    return colmap_lidar::RunFilterPairs(filter_paths, filter_options, std::cout, std::cerr);
  }
  if (automatic->parsed()) {
    return colmap_lidar::RunAutomatic(dataset_path, output_path, matching, mapper, std::cout,
                                      std::cerr);
  }
  if (apply_rig->parsed()) {
    return colmap_lidar::RunApplyRig(database_path, rig_config_path, std::cout, std::cerr);
  }
  if (restore_all->parsed()) {
    return colmap_lidar::RunRestoreDatabase(database_path, std::cout, std::cerr);
  }
  if (restore->parsed()) {
    return colmap_lidar::RunRestoreTwoViewGeometries(database_path, std::cout, std::cerr);
  }
  return 2;
}
