// colmap_lidar_mapper: the command line of colmap-lidar. Thin: each command
// registers its flag tables (tools/mapper_flags.h) and, when it is the one
// given, calls one library function (sfm/mapper_commands.h, sfm/lidar_mapper.h,
// report/report_commands.h for the commands that end in report.html).
#include <functional>
#include <iostream>
#include <memory>
#include <string>
#include <vector>

#include "base/allocator.h"
#include "report/report_commands.h"
#include "sfm/lidar_mapper.h"
#include "sfm/mapper_commands.h"
#include "tools/cli.h"
#include "tools/mapper_flags.h"

namespace cl = colmap_lidar;

namespace {

// A command: its CLI11 (sub)app and what runs it after parsing. The state
// its flags write into lives in the closure.
struct Command {
  CLI::App* app;
  std::function<int()> run;
};

// The pipeline's switches and strings, once parsed, into its options.
void ApplyMapperValues(const cl::MapperFlagValues& values, cl::LidarMapperOptions* mapper) {
  mapper->format =
      values.output_type == "TXT" ? cl::ModelFormat::kText : cl::ModelFormat::kBinary;
  mapper->validation.cycle.mode = values.cycle_mode == "rotation"
                                      ? cl::CycleCheckOptions::Mode::kRotation
                                      : cl::CycleCheckOptions::Mode::kTransform;
  mapper->joint_bundle_adjustment = !values.skip_bundle_adjustment;
  mapper->refinement.bundle.use_lidar = !values.no_lidar_residuals;
  mapper->refinement.bundle.use_joint = !values.no_joint_residuals;
  mapper->refinement.bundle.refine_lidar_from_rig = !values.fix_lidar_from_rig;
  mapper->refinement.bundle.refine_right_from_left_rotation = !values.fix_right_from_left;
  if (values.random_seed != 0) {
    mapper->motions.motion.random_seed = values.random_seed;
    mapper->triangulation.random_seed = values.random_seed;
    mapper->refinement.random_seed = values.random_seed;
  }
}

// Without subcommand: the whole pipeline. Its options also serve `automatic`.
struct MapperState {
  cl::LidarMapperPaths paths;
  std::string ground_truth_path;
  cl::LidarMapperOptions options;
  cl::MapperFlagValues values;
  std::unique_ptr<cl::DeprecatedFlags> old;
};

Command MapperCommand(CLI::App* app, std::shared_ptr<MapperState> m) {
  cl::AddFlags(app, {
      {"--database_path", &m->paths.database_path,
       "COLMAP database after feature extraction and matching"},
      {"--image_path", &m->paths.image_path, "image folder (for the points' colours)"},
      {"--lidar_path", &m->paths.lidar_path, "folder of the scans, <station>.pcd|.ply|.bin"},
      {"--rig_config", &m->paths.rig_config_path,
       "rig.json: stereo rig and the \"lidar\" extrinsic"},
      {"--output_path", &m->paths.output_path,
       "folder for the models OUT/0, OUT/1, ... and report.json"},
      {"--num_threads", &m->options.num_threads, "threads, -1 = all cores"},
      {"--ground_truth_path", &m->ground_truth_path,
       "DATASET/ground_truth (images.txt of the true poses): report.html draws each model's "
       "trajectory over the true one"},
  });
  cl::AddFlags(app, cl::RelativeMotionFlags(m->options.motions));
  cl::AddFlags(app, cl::ValidationFlags(m->options.validation, m->values));
  cl::AddFlags(app, cl::MapperStageFlags(m->options, m->values));
  m->old = std::make_unique<cl::DeprecatedFlags>(app, cl::OldMapperSpellings(m->options.validation));
  return {app, [m] {
            for (const auto& [flag, path] : {std::pair<const char*, const std::string&>{
                                                 "--database_path", m->paths.database_path},
                                             {"--rig_config", m->paths.rig_config_path},
                                             {"--output_path", m->paths.output_path}}) {
              if (path.empty()) {
                std::cerr << "error: " << flag << " is required\n";
                return 2;
              }
            }
            return cl::RunMapperWithReport(m->paths, m->options, m->ground_truth_path,
                                           std::cout, std::cerr);
          }};
}

Command DatabaseInfoCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "database_info",
      "Print, as JSON, the numbers of cameras, images, keypoints, matched "
      "pairs, verified pairs by config and inlier matches of a COLMAP database");
  auto database_path = std::make_shared<std::string>();
  cl::AddFlags(app, {cl::Required("--database_path", database_path.get(), "COLMAP database (SQLite)")});
  return {app, [database_path] { return cl::RunDatabaseInfo(*database_path, std::cout, std::cerr); }};
}

Command ModelInfoCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "model_info",
      "Print, as JSON, the numbers of cameras, images, points and observations "
      "of a COLMAP sparse model (binary or text)");
  auto model_path = std::make_shared<std::string>();
  cl::AddFlags(app, {cl::Required("--input_path", model_path.get(), "folder of a COLMAP sparse model")});
  return {app, [model_path] { return cl::RunModelInfo(*model_path, std::cout, std::cerr); }};
}

// extract_and_match's and automatic's options, the mode given by name.
struct ExtractAndMatchState {
  cl::ExtractAndMatchOptions matching;
  std::string pair_selection;
  explicit ExtractAndMatchState(cl::PairSelectionMode mode)
      : pair_selection(cl::PairSelectionModeName(mode)) {}
  // After parsing (the flag's choices were checked by CLI11).
  const cl::ExtractAndMatchOptions& Options() {
    matching.pair_selection = *cl::PairSelectionModeFromName(pair_selection);
    return matching;
  }
};

Command ExtractAndMatchCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "extract_and_match",
      "Run COLMAP's feature_extractor (one camera per folder, intrinsics from rig.json) on "
      "DATASET/images and match every image pair (exhaustive_matcher) or the pairs chosen from "
      "the scans (--pair_selection scans: select_pairs, then matches_importer); print the "
      "database's counts");
  struct State : ExtractAndMatchState {
    State() : ExtractAndMatchState(cl::PairSelectionMode::kExhaustive) {}
    std::string dataset_path, database_path;
  };
  auto s = std::make_shared<State>();
  cl::AddFlags(app, {
      cl::Required("--dataset_path", &s->dataset_path, "dataset folder (images/, rig.json)"),
      {"--database_path", &s->database_path, "database to create (default DATASET/database.db)"},
      {"--num_threads", &s->matching.colmap.num_threads, "threads, -1 = all cores"},
  });
  cl::AddFlags(app, cl::ExtractAndMatchFlags(s->matching.colmap, s->pair_selection));
  cl::AddFlags(app, cl::PairSelectionFlags(s->matching.selection));
  return {app, [s] {
            const std::string database =
                s->database_path.empty() ? s->dataset_path + "/database.db" : s->database_path;
            s->matching.selection.num_threads = s->matching.colmap.num_threads;
            return cl::RunExtractAndMatch(s->dataset_path, database, s->Options(), std::cout,
                                          std::cerr);
          }};
}

Command SelectPairsCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "select_pairs",
      "Choose the image pairs worth matching from the scans (registered in a chain, each "
      "camera's view of them, pairs whose views overlap) and write COLMAP's match list for "
      "colmap matches_importer --match_type pairs");
  struct State {
    std::string database_path, lidar_path, rig_config_path, output_path;
    cl::PairSelectionOptions options;
  };
  auto s = std::make_shared<State>();
  cl::AddFlags(app, {
      cl::Required("--database_path", &s->database_path, "COLMAP database after feature extraction"),
      cl::Required("--lidar_path", &s->lidar_path, "folder of the scans, <station>.pcd|.ply|.bin"),
      cl::Required("--rig_config", &s->rig_config_path, "rig.json with the \"lidar\" extrinsic"),
      cl::Required("--output_path", &s->output_path, "match list to write (NAME1 NAME2 per line)"),
      {"--num_threads", &s->options.num_threads, "threads, -1 = all cores"},
  });
  cl::AddFlags(app, cl::PairSelectionFlags(s->options));
  return {app, [s] {
            return cl::RunSelectPairs(s->database_path, s->lidar_path, s->rig_config_path,
                                      s->output_path, s->options, std::cout, std::cerr);
          }};
}

Command RelativeMotionsCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "relative_motions",
      "Solve the metric relative motion (left_j_from_left_i) of every station pair with "
      "enough verified matches, from 3-view (stereo triangulation + RANSAC P3P) or 4-view "
      "(3D-3D registration) correspondences refined on reprojection error; write the CSV");
  struct State {
    std::string database_path, rig_config_path, output_path;
    cl::RelativeMotionsOptions motions;
    std::unique_ptr<cl::DeprecatedFlags> old;
  };
  auto s = std::make_shared<State>();
  cl::AddFlags(app, {
      cl::Required("--database_path", &s->database_path, "COLMAP database after matching"),
      cl::Required("--rig_config", &s->rig_config_path, "rig.json (stereo rig)"),
      cl::Required("--output_path", &s->output_path, "CSV to write"),
      {"--num_threads", &s->motions.num_threads, "threads, -1 = all cores"},
  });
  cl::AddFlags(app, cl::RelativeMotionFlags(s->motions));
  cl::AddFlags(app, cl::RelativeMotionExtraFlags(s->motions));
  s->old = std::make_unique<cl::DeprecatedFlags>(app, cl::OldRelativeMotionSpellings(s->motions));
  return {app, [s] {
            s->old->Apply(std::cerr);
            return cl::RunRelativeMotions(s->database_path, s->rig_config_path, s->output_path,
                                          s->motions, std::cout, std::cerr);
          }};
}

Command FilterPairsCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "filter_pairs",
      "Validate the relative motions with the LiDAR scans (occupancy-grid consistency r_c "
      "both ways), the images through the scans' depth and, with --Validation.cycle_check 1, "
      "triplet cycle checks with a success rate per pair; mark every image pair of a rejected "
      "station pair DEGENERATE in the database (originals kept) and write the validation CSV "
      "and its HTML report (VALIDATION.html beside VALIDATION.csv)");
  struct State {
    cl::FilterPairsPaths paths;
    cl::FilterPairsOptions options;
    cl::MapperFlagValues values;
    std::unique_ptr<cl::DeprecatedFlags> old;
  };
  auto s = std::make_shared<State>();
  cl::PairValidationOptions& validation = s->options.validation;
  cl::AddFlags(app, {
      cl::Required("--database_path", &s->paths.database_path, "COLMAP database"),
      cl::Required("--rig_config", &s->paths.rig_config_path,
                   "rig.json with the \"lidar\" extrinsic"),
      cl::Required("--motions_path", &s->paths.motions_path, "relative_motions CSV"),
      cl::Required("--output_path", &s->paths.output_path, "validation CSV to write"),
      {"--lidar_path", &s->paths.lidar_path, "folder of the scans, <station>.pcd|.ply|.bin"},
      {"--num_threads", &validation.num_threads, "threads, -1 = all cores"},
      {"--reject_unvalidated", &s->options.reject_unvalidated,
       "also mark the image pairs of station pairs that have verified matches but no motion in "
       "the table (their motion failed or was not tried), so that only validated station pairs "
       "reach colmap mapper", true},
  });
  cl::AddFlags(app, cl::ValidationFlags(validation, s->values));
  s->old = std::make_unique<cl::DeprecatedFlags>(app, cl::OldFilterPairsSpellings(validation, s->values));
  return {app, [s] {
            s->old->Apply(std::cerr);
            cl::PairValidationOptions& v = s->options.validation;
            v.image_check = v.image_check && !s->paths.lidar_path.empty();
            v.cycle.mode = s->values.cycle_mode == "rotation"
                               ? cl::CycleCheckOptions::Mode::kRotation
                               : cl::CycleCheckOptions::Mode::kTransform;
            if (v.grid_check && s->paths.lidar_path.empty()) {
              std::cerr << "error: --lidar_path is required for the grid check (or "
                           "--Validation.grid_check 0)\n";
              return 2;
            }
            return cl::RunFilterPairsWithReport(s->paths, s->options, std::cout, std::cerr);
          }};
}

Command AutomaticCommand(CLI::App* parent, std::shared_ptr<MapperState> m) {
  CLI::App* app = parent->add_subcommand(
      "automatic",
      "COLMAP's feature extraction and matching on DATASET of the pairs chosen from the scans "
      "(or every pair: --pair_selection exhaustive; skipped when DATASET/database.db exists), "
      "then the whole pipeline into OUT (default DATASET/sparse)");
  struct State : ExtractAndMatchState {
    State() : ExtractAndMatchState(cl::PairSelectionMode::kScans) {}
    std::string dataset_path, output_path;
  };
  auto s = std::make_shared<State>();
  cl::AddFlags(app, {
      cl::Required("--dataset_path", &s->dataset_path, "dataset folder (images/, lidar/, rig.json)"),
      {"--output_path", &s->output_path, "model folder; default DATASET/sparse"},
      {"--num_threads", &m->options.num_threads, "threads, -1 = all cores"},
      {"--ground_truth_path", &m->ground_truth_path,
       "DATASET/ground_truth: report.html draws each model's trajectory over the true one"},
  });
  cl::AddFlags(app, cl::ExtractAndMatchFlags(s->matching.colmap, s->pair_selection));
  cl::AddFlags(app, cl::PairSelectionFlags(s->matching.selection));
  return {app, [s, m] {
            s->matching.colmap.num_threads = m->options.num_threads;
            s->matching.selection.num_threads = m->options.num_threads;
            return cl::RunAutomaticWithReport(s->dataset_path, s->output_path, s->Options(),
                                              m->options, m->ground_truth_path, std::cout,
                                              std::cerr);
          }};
}

// A command of one database path.
Command DatabaseCommand(CLI::App* parent, const char* name, const char* description,
                        std::function<int(const std::string&)> run) {
  CLI::App* app = parent->add_subcommand(name, description);
  auto database_path = std::make_shared<std::string>();
  cl::AddFlags(app, {cl::Required("--database_path", database_path.get(), "COLMAP database (SQLite)")});
  return {app, [database_path, run] { return run(*database_path); }};
}

Command ReportCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "report", "Render OUT/report.html again from OUT/report.json and the models of a run");
  auto paths = std::make_shared<std::pair<std::string, std::string>>();
  cl::AddFlags(app, {cl::Required("--output_path", &paths->first, "the run's output folder"),
                     {"--ground_truth_path", &paths->second,
                      "DATASET/ground_truth: each model's trajectory over the true one"}});
  return {app, [paths] {
            return cl::RunReport(paths->first, paths->second, std::cout, std::cerr);
          }};
}

Command ApplyRigCommand(CLI::App* parent) {
  CLI::App* app = parent->add_subcommand(
      "apply_rig",
      "Write the rig's intrinsics (rig.json) into the database cameras of its images where "
      "they differ, as COLMAP's rig_configurator does; the original rows are kept");
  auto paths = std::make_shared<std::pair<std::string, std::string>>();
  cl::AddFlags(app, {cl::Required("--database_path", &paths->first, "COLMAP database (SQLite)"),
                     cl::Required("--rig_config", &paths->second, "rig.json")});
  return {app, [paths] {
            return cl::RunApplyRig(paths->first, paths->second, std::cout, std::cerr);
          }};
}

}  // namespace

int main(int argc, char** argv) {
  colmap_lidar::UseOneMallocArena();  // before any thread
  CLI::App app{
      "colmap_lidar_mapper: LiDAR-enhanced Structure-from-Motion on COLMAP "
      "databases (stereo stations + LiDAR scans -> metric COLMAP model)"};
  app.require_subcommand(0, 1);
  auto mapper = std::make_shared<MapperState>();
  const Command pipeline = MapperCommand(&app, mapper);
  const std::vector<Command> commands = {
      DatabaseInfoCommand(&app),
      ModelInfoCommand(&app),
      ExtractAndMatchCommand(&app),
      SelectPairsCommand(&app),
      RelativeMotionsCommand(&app),
      FilterPairsCommand(&app),
      AutomaticCommand(&app, mapper),
      ApplyRigCommand(&app),
      ReportCommand(&app),
      DatabaseCommand(&app, "restore_database",
                      "Put back every row colmap-lidar changed (two_view_geometries, cameras) "
                      "and drop the saved copies",
                      [](const std::string& db) {
                        return cl::RunRestoreDatabase(db, std::cout, std::cerr);
                      }),
      DatabaseCommand(&app, "restore_two_view_geometries",
                      "Put back the two_view_geometries rows that colmap-lidar saved before "
                      "changing them, and drop the saved copy",
                      [](const std::string& db) {
                        return cl::RunRestoreTwoViewGeometries(db, std::cout, std::cerr);
                      }),
  };
  if (const auto exit_code = cl::ParseCommandLine(app, argc, argv)) return *exit_code;
  mapper->old->Apply(std::cerr);
  ApplyMapperValues(mapper->values, &mapper->options);
  for (const Command& command : commands) {
    if (command.app->parsed()) return command.run();
  }
  return pipeline.run();
}
