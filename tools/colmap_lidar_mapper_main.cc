// colmap_lidar_mapper: the command line of colmap-lidar. Thin: each
// subcommand registers its flag tables (tools/mapper_flags.h) and calls a
// Run... function (sfm/mapper_commands.h, sfm/lidar_mapper.h).
#include <iostream>
#include <string>

#include "sfm/lidar_mapper.h"
#include "sfm/mapper_commands.h"
#include "tools/cli.h"
#include "tools/mapper_flags.h"

namespace cl = colmap_lidar;

int main(int argc, char** argv) {
  CLI::App app{
      "colmap_lidar_mapper: LiDAR-enhanced Structure-from-Motion on COLMAP "
      "databases (stereo stations + LiDAR scans -> metric COLMAP model)"};
  // Without subcommand: the whole pipeline (sfm/lidar_mapper.h).
  app.require_subcommand(0, 1);
  cl::LidarMapperPaths mapper_paths;
  cl::LidarMapperOptions mapper;
  cl::MapperFlagValues mapper_values;
  cl::AddFlags(&app, {
      {"--database_path", &mapper_paths.database_path,
       "COLMAP database after feature extraction and matching"},
      {"--image_path", &mapper_paths.image_path, "image folder (for the points' colours)"},
      {"--lidar_path", &mapper_paths.lidar_path, "folder of the scans, <station>.pcd|.ply|.bin"},
      {"--rig_config", &mapper_paths.rig_config_path,
       "rig.json: stereo rig and the \"lidar\" extrinsic"},
      {"--output_path", &mapper_paths.output_path,
       "folder for the models OUT/0, OUT/1, ... and report.json"},
      {"--num_threads", &mapper.num_threads, "threads, -1 = all cores"},
  });
  cl::AddFlags(&app, cl::RelativeMotionFlags(mapper.motions));
  cl::AddFlags(&app, cl::ValidationFlags(mapper.validation, mapper_values));
  cl::AddFlags(&app, cl::MapperStageFlags(mapper, mapper_values));
  const cl::DeprecatedFlags mapper_old(&app, cl::OldMapperSpellings(mapper.validation));

  std::string database_path, model_path, dataset_path, rig_config_path, output_path;
  cl::ColmapMatchingOptions matching;

  CLI::App* info = app.add_subcommand(
      "database_info",
      "Print, as JSON, the numbers of cameras, images, keypoints, matched "
      "pairs, verified pairs by config and inlier matches of a COLMAP database");
  info->add_option("--database_path", database_path, "COLMAP database (SQLite)")->required();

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
  cl::AddFlags(extract, {
      {"--database_path", &database_path, "database to create (default DATASET/database.db)"},
      {"--max_num_features", &matching.max_num_features, "SIFT features per image"},
      {"--num_threads", &matching.num_threads, "COLMAP threads, -1 = all cores"},
      {"--colmap_path", &matching.colmap_path, "the COLMAP program"},
  });

  CLI::App* relative = app.add_subcommand(
      "relative_motions",
      "Solve the metric relative motion (left_j_from_left_i) of every station pair with "
      "enough verified matches, from 3-view (stereo triangulation + RANSAC P3P) or 4-view "
      "(3D-3D registration) correspondences refined on reprojection error; write the CSV");
  cl::RelativeMotionsOptions motions;
  relative->add_option("--database_path", database_path, "COLMAP database after matching")
      ->required();
  relative->add_option("--rig_config", rig_config_path, "rig.json (stereo rig)")->required();
  relative->add_option("--output_path", output_path, "CSV to write")->required();
  cl::AddFlags(relative, cl::RelativeMotionFlags(motions));
  cl::AddFlags(relative, cl::RelativeMotionExtraFlags(motions));
  cl::AddFlags(relative, {{"--num_threads", &motions.num_threads, "threads, -1 = all cores"}});
  const cl::DeprecatedFlags relative_old(relative, cl::OldRelativeMotionSpellings(motions));

  CLI::App* filter = app.add_subcommand(
      "filter_pairs",
      "Validate the relative motions with the LiDAR scans (occupancy-grid consistency r_c "
      "both ways), the images through the scans' depth and, with --Validation.cycle_check 1, "
      "triplet cycle checks with a success rate per pair; mark every image pair of a rejected "
      "station pair DEGENERATE in the database (originals kept) and write the validation CSV");
  cl::FilterPairsPaths filter_paths;
  cl::FilterPairsOptions filter_options;
  cl::PairValidationOptions& validation = filter_options.validation;
  cl::MapperFlagValues filter_values;
  filter->add_option("--database_path", filter_paths.database_path, "COLMAP database")
      ->required();
  filter->add_option("--rig_config", filter_paths.rig_config_path,
                     "rig.json with the \"lidar\" extrinsic")->required();
  filter->add_option("--motions_path", filter_paths.motions_path, "relative_motions CSV")
      ->required();
  filter->add_option("--output_path", filter_paths.output_path, "validation CSV to write")
      ->required();
  cl::AddFlags(filter, {
      {"--lidar_path", &filter_paths.lidar_path, "folder of the scans, <station>.pcd|.ply|.bin"},
      {"--num_threads", &validation.num_threads, "threads, -1 = all cores"},
      {"--reject_unvalidated", &filter_options.reject_unvalidated,
       "also mark the image pairs of station pairs that have verified matches but no motion in "
       "the table (their motion failed or was not tried), so that only validated station pairs "
       "reach colmap mapper", true},
  });
  cl::AddFlags(filter, cl::ValidationFlags(validation, filter_values));
  const cl::DeprecatedFlags filter_old(filter, cl::OldFilterPairsSpellings(validation, filter_values));

  CLI::App* automatic = app.add_subcommand(
      "automatic",
      "COLMAP's feature extraction and matching on DATASET (skipped when "
      "DATASET/database.db exists), then the whole pipeline into OUT (default "
      "DATASET/sparse)");
  automatic->add_option("--dataset_path", dataset_path, "dataset folder (images/, lidar/, rig.json)")
      ->required();
  cl::AddFlags(automatic, {
      {"--output_path", &output_path, "model folder; default DATASET/sparse"},
      {"--max_num_features", &matching.max_num_features, "SIFT features per image"},
      {"--num_threads", &mapper.num_threads, "threads, -1 = all cores"},
      {"--colmap_path", &matching.colmap_path, "the COLMAP program"},
  });

  CLI::App* apply_rig = app.add_subcommand(
      "apply_rig",
      "Write the rig's intrinsics (rig.json) into the database cameras of its images where "
      "they differ, as COLMAP's rig_configurator does; the original rows are kept");
  apply_rig->add_option("--database_path", database_path, "COLMAP database (SQLite)")->required();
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
  restore->add_option("--database_path", database_path, "COLMAP database (SQLite)")->required();

  if (const auto exit_code = cl::ParseCommandLine(app, argc, argv)) return *exit_code;
  mapper_old.Apply(std::cerr);

  // The pipeline's switches and strings, for the main command and `automatic`.
  mapper.format = mapper_values.output_type == "TXT" ? cl::ModelFormat::kText
                                                     : cl::ModelFormat::kBinary;
  mapper.validation.cycle.mode = mapper_values.cycle_mode == "rotation"
                                     ? cl::CycleCheckOptions::Mode::kRotation
                                     : cl::CycleCheckOptions::Mode::kTransform;
  mapper.joint_bundle_adjustment = !mapper_values.skip_bundle_adjustment;
  mapper.refinement.bundle.use_lidar = !mapper_values.no_lidar_residuals;
  mapper.refinement.bundle.use_joint = !mapper_values.no_joint_residuals;
  mapper.refinement.bundle.refine_lidar_from_rig = !mapper_values.fix_lidar_from_rig;
  mapper.refinement.bundle.refine_right_from_left_rotation = !mapper_values.fix_right_from_left;
  if (app.get_subcommands().empty()) {
    for (const auto& [flag, path] :
         {std::pair<const char*, const std::string&>{"--database_path", mapper_paths.database_path},
          {"--rig_config", mapper_paths.rig_config_path},
          {"--output_path", mapper_paths.output_path}}) {
      if (path.empty()) {
        std::cerr << "error: " << flag << " is required\n";
        return 2;
      }
    }
    return cl::RunLidarMapper(mapper_paths, mapper, std::cout, std::cerr);
  }
  if (info->parsed()) return cl::RunDatabaseInfo(database_path, std::cout, std::cerr);
  if (model_info->parsed()) return cl::RunModelInfo(model_path, std::cout, std::cerr);
  if (extract->parsed()) {
    if (database_path.empty()) database_path = dataset_path + "/database.db";
    return cl::RunExtractAndMatch(dataset_path, database_path, matching, std::cout, std::cerr);
  }
  if (relative->parsed()) {
    relative_old.Apply(std::cerr);
    return cl::RunRelativeMotions(database_path, rig_config_path, output_path, motions, std::cout,
                                  std::cerr);
  }
  if (filter->parsed()) {
    filter_old.Apply(std::cerr);
    validation.image_check = validation.image_check && !filter_paths.lidar_path.empty();
    validation.cycle.mode = filter_values.cycle_mode == "rotation"
                                ? cl::CycleCheckOptions::Mode::kRotation
                                : cl::CycleCheckOptions::Mode::kTransform;
    if (validation.grid_check && filter_paths.lidar_path.empty()) {
      std::cerr << "error: --lidar_path is required for the grid check (or "
                   "--Validation.grid_check 0)\n";
      return 2;
    }
    return cl::RunFilterPairs(filter_paths, filter_options, std::cout, std::cerr);
  }
  if (automatic->parsed()) {
    return cl::RunAutomatic(dataset_path, output_path, matching, mapper, std::cout, std::cerr);
  }
  if (apply_rig->parsed()) {
    return cl::RunApplyRig(database_path, rig_config_path, std::cout, std::cerr);
  }
  if (restore_all->parsed()) return cl::RunRestoreDatabase(database_path, std::cout, std::cerr);
  if (restore->parsed()) {
    return cl::RunRestoreTwoViewGeometries(database_path, std::cout, std::cerr);
  }
  return 2;
}
