#include "sfm/mapper_commands.h"

#include <exception>
#include <filesystem>
#include <map>
#include <optional>
#include <ostream>
#include <stdexcept>

#include "base/atomic_file.h"

namespace colmap_lidar {

namespace {

// The stations of the database's images, warnings to `err`.
StationSet ReadStations(const Database& db, const RigConfig& rig, const std::string& rig_path,
                        const std::string& lidar_path, std::ostream& err) {
  StationSet stations = GroupImagesIntoStations(db.ReadAllImages(), rig, lidar_path);
  LogStationWarnings(stations, rig_path, err);
  return stations;
}

// Every command's first check: its options pass Check(), else the message on
// `err` (the command then exits with 2).
template <typename Options>
bool OptionsPass(const Options& options, std::ostream& err) {
  std::string error;
  if (options.Check(&error)) return true;
  err << "error: " << error << "\n";
  return false;
}

// The rig's lidar_from_rig; without it std::runtime_error naming the rig
// file and what needs it (`needed_by`: "the grid check needs it", ...).
const Rigid3d& RequireLidarFromRig(const RigConfig& rig, const std::string& rig_config_path,
                                   const std::string& needed_by) {
  if (!rig.lidar_from_rig) {
    throw std::runtime_error(rig_config_path +
                             ": the rig has no \"lidar\" object (lidar_from_rig); " + needed_by);
  }
  return *rig.lidar_from_rig;
}

}  // namespace

nlohmann::ordered_json DatabaseSummaryToJson(const DatabaseSummary& s) {
  nlohmann::ordered_json by_config = nlohmann::ordered_json::object();
  for (const auto& [name, count] : s.verified_pairs_by_config) {
    by_config[name] = count;
  }
  return {
      {"database_user_version", s.user_version},
      {"num_cameras", s.num_cameras},
      {"num_images", s.num_images},
      {"num_keypoints", s.num_keypoints},
      {"num_matched_pairs", s.num_matched_pairs},
      {"num_matches", s.num_matches},
      {"num_verified_pairs", s.num_verified_pairs},
      {"verified_pairs_by_config", by_config},
      {"num_inlier_matches", s.num_inlier_matches},
  };
}

nlohmann::ordered_json SparseModelSummaryToJson(const SparseModel& model) {
  size_t num_points2D = 0;
  for (const auto& [id, image] : model.images) num_points2D += image.points2D.size();
  const size_t num_observations = model.NumObservations();
  double error_sum = 0;
  size_t num_with_error = 0;
  for (const auto& [id, point] : model.points3D) {
    if (point.error >= 0) {
      error_sum += point.error;
      ++num_with_error;
    }
  }
  auto mean = [](double sum, size_t n) { return n == 0 ? 0.0 : sum / static_cast<double>(n); };
  return {
      {"num_cameras", model.cameras.size()},
      {"num_images", model.images.size()},
      {"num_points2D", num_points2D},
      {"num_points3D", model.points3D.size()},
      {"num_observations", num_observations},
      {"mean_track_length", mean(static_cast<double>(num_observations), model.points3D.size())},
      {"mean_observations_per_image",
       mean(static_cast<double>(num_observations), model.images.size())},
      {"mean_reprojection_error_px", mean(error_sum, num_with_error)},
      {"num_rigs", model.rigs.size()},
      {"num_frames", model.frames.size()},
  };
}

int RunModelInfo(const std::string& model_path, std::ostream& out, std::ostream& err) {
  try {
    const SparseModel model = ReadSparseModel(model_path);
    model.CheckConsistency();
    out << SparseModelSummaryToJson(model).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunDatabaseInfo(const std::string& database_path, std::ostream& out,
                    std::ostream& err) {
  try {
    const Database database = Database::Open(database_path, Database::Mode::kReadOnly);
    database.ReadAllCameras();  // validates models and parameter blobs
    out << DatabaseSummaryToJson(database.Summary()).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

const char* PairSelectionModeName(PairSelectionMode mode) {
  switch (mode) {
    case PairSelectionMode::kScans: return "scans";
    case PairSelectionMode::kExhaustive: return "exhaustive";
    case PairSelectionMode::kNone: return "none";
  }
  return "?";
}

std::optional<PairSelectionMode> PairSelectionModeFromName(const std::string& name) {
  for (PairSelectionMode mode :
       {PairSelectionMode::kScans, PairSelectionMode::kExhaustive, PairSelectionMode::kNone}) {
    if (name == PairSelectionModeName(mode)) return mode;
  }
  return std::nullopt;
}

bool ExtractAndMatchOptions::Check(std::string* error) const {
  if (!colmap.Check(error)) return false;
  return pair_selection != PairSelectionMode::kScans || selection.Check(error);
}

namespace {

// select_pairs' work, throwing: the match list of the pairs the scans choose
// written to `output_path`; its number of image pairs.
size_t SelectPairsIntoFile(const std::string& database_path, const std::string& lidar_path,
                           const std::string& rig_config_path, const std::string& output_path,
                           const PairSelectionOptions& options, std::ostream& out,
                           std::ostream& err) {
  // Before any work: the list must not replace what it is made from, and
  // must be writable.
  CheckNotAnInput(output_path, {database_path, rig_config_path});
  CheckCanWrite(output_path, "the match list");
  CheckMatchListReplaceable(output_path);
  const RigConfig rig = ReadRigConfig(rig_config_path);
  const Rigid3d& lidar_from_rig =
      RequireLidarFromRig(rig, rig_config_path, "the cameras' views of the scans need it");
  const Database db = Database::Open(database_path, Database::Mode::kReadOnly);
  const std::vector<DatabaseImage> images = db.ReadAllImages();
  StationSet stations = GroupImagesIntoStations(images, rig, lidar_path);
  LogStationWarnings(stations, rig_config_path, err);
  const StereoRig stereo = StereoRigFromConfig(rig, db, stations);
  const PairSelection selection =
      SelectStationPairs(stations, stereo, lidar_from_rig, options, &out);
  std::map<uint32_t, std::string> names;
  for (const DatabaseImage& image : images) names[image.image_id] = image.name;
  const size_t num_lines =
      WriteImagePairs(output_path, stations, names, selection, options.cross_side_pairs);
  out << "match list: " << num_lines << " image pairs (" << selection.station_pairs.size()
      << " station pairs and each station's own two images): " << output_path << "\n";
  return num_lines;
}

// What kScans needs of the dataset, checked before COLMAP runs for minutes.
void CheckScansForPairSelection(const std::string& lidar_path,
                                const std::string& rig_config_path) {
  const char* instead = "; or match every pair with --pair_selection exhaustive";
  if (!std::filesystem::is_directory(lidar_path)) {
    throw std::runtime_error(lidar_path + ": no scan folder; the pair selection chooses the pairs "
                             "to match from the scans" + std::string(instead));
  }
  RequireLidarFromRig(ReadRigConfig(rig_config_path), rig_config_path,
                      "the pair selection needs it" + std::string(instead));
}

// Where extract_and_match builds the database before it is complete.
std::string PartialDatabasePath(const std::string& database_path) {
  return database_path + ".partial";
}

// extract_and_match's work, throwing: features, then the mode's matching,
// into DB.partial, renamed onto DB once matched, so that an interrupted run
// leaves no database under the final name for `automatic` to take as
// complete (issue 14, class 6); a DB.partial such a run left is ours and is
// removed first.
void ExtractAndMatch(const std::string& dataset_path, const std::string& database_path,
                     const ExtractAndMatchOptions& options, std::ostream& out,
                     std::ostream& err) {
  const std::string lidar_path = dataset_path + "/lidar";
  const std::string rig_config_path = dataset_path + "/rig.json";
  const std::string match_list_path = database_path + ".pairs.txt";
  RequireNoDatabase(database_path);
  const std::string partial_path = PartialDatabasePath(database_path);
  if (options.pair_selection == PairSelectionMode::kScans) {
    CheckScansForPairSelection(lidar_path, rig_config_path);
    CheckNotAnInput(match_list_path, {database_path, partial_path, rig_config_path});
    CheckCanWrite(match_list_path, "the match list");
    CheckMatchListReplaceable(match_list_path);
  }
  CheckCanWrite(database_path, "the database");
  for (const std::string suffix : {"", "-journal", "-wal", "-shm"}) {
    if (std::filesystem::exists(partial_path + suffix)) {
      out << "removing " << partial_path + suffix
          << ", left by an interrupted extract_and_match\n";
      std::filesystem::remove(partial_path + suffix);
    }
  }
  RunColmapFeatureExtraction(dataset_path, partial_path, options.colmap, &err);
  switch (options.pair_selection) {
    case PairSelectionMode::kScans:
      out << "pair selection from the scans of " << lidar_path << "\n" << std::flush;
      SelectPairsIntoFile(partial_path, lidar_path, rig_config_path, match_list_path,
                          options.selection, out, err);
      RunColmapMatchesImporter(partial_path, match_list_path, options.colmap, &err);
      break;
    case PairSelectionMode::kExhaustive:
      RunColmapExhaustiveMatching(partial_path, options.colmap, &err);
      break;
    case PairSelectionMode::kNone:
      out << "no matching (--pair_selection none)\n";
      break;
  }
  std::error_code error;
  std::filesystem::rename(partial_path, database_path, error);
  if (error) {
    throw std::runtime_error(partial_path + ": cannot rename the finished database onto " +
                             database_path + " (" + error.message() + ")");
  }
  // COLMAP's logs (named after the database it was given) follow it.
  for (const char* program : {"feature_extractor", "exhaustive_matcher", "matches_importer"}) {
    const std::string log = "." + std::string(program) + ".log";
    if (std::filesystem::exists(partial_path + log)) {
      std::filesystem::rename(partial_path + log, database_path + log, error);
    }
  }
}

}  // namespace

int RunExtractAndMatch(const std::string& dataset_path, const std::string& database_path,
                       const ExtractAndMatchOptions& options, std::ostream& out,
                       std::ostream& err) {
  try {
    if (!OptionsPass(options, err)) return 2;
    ExtractAndMatch(dataset_path, database_path, options, out, err);
    const Database database = Database::Open(database_path, Database::Mode::kReadOnly);
    out << DatabaseSummaryToJson(database.Summary()).dump(2) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunSelectPairs(const std::string& database_path, const std::string& lidar_path,
                   const std::string& rig_config_path, const std::string& output_path,
                   const PairSelectionOptions& options, std::ostream& out, std::ostream& err) {
  try {
    if (!OptionsPass(options, err)) return 2;
    SelectPairsIntoFile(database_path, lidar_path, rig_config_path, output_path, options, out,
                        err);
    out << "match them with: colmap matches_importer --database_path " << database_path
        << " --match_list_path " << output_path << " --match_type pairs\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunRelativeMotions(const std::string& database_path, const std::string& rig_config_path,
                       const std::string& output_path, const RelativeMotionsOptions& options,
                       std::ostream& out, std::ostream& err) {
  try {
    if (!OptionsPass(options, err)) return 2;
    // Before any work: the table must not replace what it is made from, and
    // must be writable.
    CheckNotAnInput(output_path, {database_path, rig_config_path});
    CheckCanWrite(output_path, "the relative-motion table");
    CheckRelativeMotionsCsvReplaceable(output_path);
    const RigConfig rig = ReadRigConfig(rig_config_path);
    const Database db = Database::Open(database_path, Database::Mode::kReadOnly);
    const StationSet stations = ReadStations(db, rig, rig_config_path, "", err);
    const StereoRig stereo = StereoRigFromConfig(rig, db, stations);
    const RelativeMotionsResult result = SolveRelativeMotions(db, stations, stereo, options, &err);
    WriteRelativeMotionsCsv(output_path, stations, result.solved);
    std::map<std::string, int> by_type;
    for (const StationPairMotion& m : result.solved) ++by_type[ViewTypeName(m.motion.view_type)];
    out << "solved " << result.solved.size() << " of " << result.num_candidates
        << " candidate station pairs (";
    bool first = true;
    for (const auto& [type, count] : by_type) {
      out << (first ? "" : ", ") << type << " " << count;
      first = false;
    }
    out << "); " << result.failed.size() << " failed; table: " << output_path << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

namespace {

// The motion table as edges between the stations' indices; nullopt (with the
// error on `err`) when it names a station the database does not have.
std::optional<std::vector<MotionEdge>> ReadMotionEdges(const FilterPairsPaths& paths,
                                                       const StationSet& stations,
                                                       std::ostream& err) {
  std::map<std::string, int> station_index;
  for (size_t s = 0; s < stations.stations.size(); ++s) {
    station_index[stations.stations[s].name] = static_cast<int>(s);
  }
  std::vector<MotionEdge> motions;
  for (const RelativeMotionRecord& r : ReadRelativeMotionsCsv(paths.motions_path)) {
    for (const std::string& name : {r.station_i, r.station_j}) {
      if (station_index.count(name) == 0) {
        err << "error: " << paths.motions_path << ": station " << name
            << " is not a station of " << paths.database_path
            << " (no image named by the prefixes of " << paths.rig_config_path
            << "); was the table made from another database?\n";
        return std::nullopt;
      }
    }
    motions.push_back({station_index[r.station_i], station_index[r.station_j],
                       r.left_j_from_left_i});
  }
  return motions;
}

// filter_pairs' summary: each check's counts, the verdicts, the marks.
void LogFilterPairsSummary(const FilterPairsPaths& paths, const FilterPairsOptions& filter_options,
                           const StationSet& stations, const StationPairsValidation& checked,
                           bool image_check_ran, const RejectionSummary& marked,
                           std::ostream& out) {
  const PairValidationOptions& options = filter_options.validation;
  const StationGrids& grids = checked.grids;
  const std::vector<PairValidation>& validations = checked.validations;
  size_t grid_checked = 0, grid_rejected = 0, image_checked = 0, image_rejected = 0,
         cycle_checked = 0, cycle_rejected = 0, no_triplet = 0, valid = 0;
  for (const PairValidation& v : validations) {
    grid_checked += v.grid_checked ? 1 : 0;
    grid_rejected += v.grid_valid ? 0 : 1;
    image_checked += v.image.checked ? 1 : 0;
    image_rejected += v.image_valid ? 0 : 1;
    cycle_checked += v.cycle_checked ? 1 : 0;
    cycle_rejected += v.cycle_valid ? 0 : 1;
    no_triplet += v.cycle_checked && v.cycle.num_checks == 0 ? 1 : 0;
    valid += v.valid ? 1 : 0;
  }
  out << "station pairs: " << validations.size() << " in " << paths.motions_path << "\n";
  if (options.grid_check) {
    out << "grid check (r_c > " << options.min_consistency_ratio << " both ways, "
        << options.grid.resolution << " m cells to " << options.grid.EffectiveMaxRange()
        << " m, " << (options.grid.grazing_margin ? "grazing margin" : "one-cell margin")
        << ", " << grids.NumUsable() << " of "
        << stations.stations.size() << " scans usable): " << grid_checked << " checked, "
        << grid_rejected << " rejected, " << validations.size() - grid_checked
        << " not checked (a scan missing or unusable)\n";
  }
  if (image_check_ran) {
    out << "image check (keypoints carried through the scans' depth, "
        << checked.images.NumUsableStations() << " of " << stations.stations.size()
        << " stations usable): " << image_checked << " checked, " << image_rejected
        << " rejected, " << validations.size() - image_checked
        << " not checked (too little co-visible with depth, or a station unusable)\n";
  }
  if (options.cycle_check) {
    out << "cycle check ("
        << (options.cycle.mode == CycleCheckOptions::Mode::kTransform ? "rotation < " +
                std::to_string(options.cycle.max_rotation_deg) + " deg, translation < " +
                std::to_string(options.cycle.max_translation_m) + " m"
            : "rotation < " + std::to_string(options.cycle.max_rotation_deg) + " deg")
        << ", r_s >= " << options.cycle.min_success_rate << "): " << cycle_checked
        << " checked, " << cycle_rejected << " rejected, " << no_triplet
        << " in no triplet (kept)\n";
  }
  out << "valid: " << valid << ", rejected: " << validations.size() - valid << "\n";
  if (filter_options.reject_unvalidated) {
    out << "station pairs with verified matches but no motion in the table (rejected too): "
        << marked.station_pairs_unvalidated << "\n";
  }
  out << paths.database_path << ": " << marked.image_pairs_marked
      << " image pairs of the rejected station pairs marked DEGENERATE";
  if (marked.image_pairs_already_marked > 0) {
    out << " (" << marked.image_pairs_already_marked << " were already)";
  }
  out << "; originals kept, restore_two_view_geometries undoes it\n";
  out << "table: " << paths.output_path << "\n";
}

}  // namespace

int RunFilterPairs(const FilterPairsPaths& paths, const FilterPairsOptions& filter_options,
                   std::ostream& out, std::ostream& err) {
  const PairValidationOptions& options = filter_options.validation;
  try {
    if (!OptionsPass(options, err)) return 2;
    if (!options.grid_check && !options.cycle_check) {
      err << "error: both the grid check and the cycle check are off; nothing to do\n";
      return 2;
    }
    if (options.backbone_check) {
      err << "error: --Validation.backbone_check 1 tests each motion with its covariance, which "
          << paths.motions_path << " (a relative_motions table) does not carry; the mapper "
             "runs the backbone check on the motions it solves\n";
      return 2;
    }
    // Before any work: the table must not replace what it is made from.
    CheckNotAnInput(paths.output_path,
                    {paths.database_path, paths.rig_config_path, paths.motions_path});
    CheckCanWrite(paths.output_path, "the validation table");
    CheckPairValidationCsvReplaceable(paths.output_path);
    const RigConfig rig = ReadRigConfig(paths.rig_config_path);
    if (options.grid_check) {
      RequireLidarFromRig(rig, paths.rig_config_path, "the grid check needs it");
    }
    Database db = Database::Open(paths.database_path, Database::Mode::kReadWrite);
    const size_t already_saved = db.NumBackedUpTwoViewGeometries();
    if (already_saved > 0) {
      err << "warning: " << paths.database_path << ": " << already_saved
          << " two_view_geometries rows were changed by colmap-lidar before; this run adds its "
             "rejections to them (restore_two_view_geometries starts again from COLMAP's "
             "rows)\n";
    }
    const StationSet stations = ReadStations(db, rig, paths.rig_config_path,
                                             options.grid_check ? paths.lidar_path : "", err);
    const std::optional<std::vector<MotionEdge>> motions = ReadMotionEdges(paths, stations, err);
    if (!motions) return 1;
    // The image check reads the stations' keypoints and descriptors; it needs
    // the rig's two cameras and the extrinsic for the scans' depth.
    std::optional<StereoRig> stereo;
    if (options.image_check && rig.lidar_from_rig) {
      try {
        stereo = StereoRigFromConfig(rig, db, stations);
      } catch (const std::exception& e) {
        err << "warning: " << paths.rig_config_path << ": " << e.what()
            << "; the image check is skipped\n";
      }
    }
    const StationPairsValidation checked = ValidateStationPairsWithScans(
        stations, *motions, rig.lidar_from_rig.value_or(Rigid3d()), options, &err,
        stereo ? &db : nullptr, stereo ? &*stereo : nullptr);
    // The marks first: a table exists only for marks that were made (a
    // locked or read-only database fails here, with no table written).
    const RejectionSummary marked = MarkRejectedPairsDegenerate(
        &db, stations, checked.validations, filter_options.reject_unvalidated);
    WritePairValidationCsv(paths.output_path, stations, checked.validations);
    LogFilterPairsSummary(paths, filter_options, stations, checked, stereo.has_value(), marked,
                          out);
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunAutomatic(const std::string& dataset_path, const std::string& output_path,
                 const ExtractAndMatchOptions& matching, const LidarMapperOptions& mapper,
                 std::ostream& out, std::ostream& err) {
  if (!OptionsPass(matching, err)) return 2;
  if (matching.pair_selection == PairSelectionMode::kNone) {
    err << "error: --pair_selection none extracts features only; the pipeline needs matches "
           "(use extract_and_match --pair_selection none to extract alone)\n";
    return 2;
  }
  LidarMapperPaths paths;
  paths.database_path = dataset_path + "/database.db";
  paths.image_path = dataset_path + "/images";
  paths.lidar_path = dataset_path + "/lidar";
  paths.rig_config_path = dataset_path + "/rig.json";
  paths.output_path = output_path.empty() ? dataset_path + "/sparse" : output_path;
  try {
    for (const std::string& needed : {paths.image_path, paths.rig_config_path}) {
      if (!std::filesystem::exists(needed)) {
        err << "error: " << needed << " does not exist (" << dataset_path
            << " is not a dataset: docs/DATASET_FORMAT.md)\n";
        return 1;
      }
    }
    if (std::filesystem::exists(paths.database_path)) {
      out << "using the existing " << paths.database_path
          << " (delete it to extract and match again)\n";
    } else {
      out << "COLMAP feature extraction and matching (pairs: "
          << PairSelectionModeName(matching.pair_selection) << ") into " << paths.database_path
          << "\n" << std::flush;
      ExtractAndMatch(dataset_path, paths.database_path, matching, out, err);
    }
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
  return RunLidarMapper(paths, mapper, out, err);
}

int RunApplyRig(const std::string& database_path, const std::string& rig_config_path,
                std::ostream& out, std::ostream& err) {
  try {
    const RigConfig rig = ReadRigConfig(rig_config_path);
    Database db = Database::Open(database_path, Database::Mode::kReadWrite);
    const std::vector<Camera> cameras = db.ReadAllCameras();
    const std::vector<IntrinsicsMismatch> mismatches =
        CheckRigIntrinsicsAgainstDatabase(cameras, db.ReadAllImages(), rig);
    std::vector<Camera> updated;
    for (const IntrinsicsMismatch& m : mismatches) {
      const RigCameraConfig& config = rig.cameras[static_cast<size_t>(m.rig_camera_index)];
      for (Camera camera : cameras) {
        if (camera.camera_id != m.camera_id) continue;
        camera.model_id = *config.camera_model_id;
        camera.params = config.camera_params;
        camera.has_prior_focal_length = true;
        updated.push_back(camera);
        out << "camera " << camera.camera_id << ": " << m.description << "\n";
      }
    }
    db.UpdateCamerasWithBackup(updated);
    out << database_path << ": " << updated.size()
        << " cameras set to the rig's intrinsics (originals kept; restore_database undoes it)\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunRestoreDatabase(const std::string& database_path, std::ostream& out, std::ostream& err) {
  try {
    Database database = Database::Open(database_path, Database::Mode::kReadWrite);
    const size_t geometries = database.RestoreTwoViewGeometries();
    const size_t cameras = database.RestoreCameras();
    out << database_path << ": restored " << geometries << " two_view_geometries rows and "
        << cameras << " cameras rows\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

int RunRestoreTwoViewGeometries(const std::string& database_path,
                                std::ostream& out, std::ostream& err) {
  try {
    Database database = Database::Open(database_path, Database::Mode::kReadWrite);
    const size_t restored = database.RestoreTwoViewGeometries();
    if (restored == 0) {
      out << database_path << ": no saved two_view_geometries rows; nothing to restore\n";
    } else {
      out << database_path << ": restored " << restored
          << " two_view_geometries rows and removed table "
          << Database::kTwoViewGeometriesBackupTable << "\n";
    }
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
