// The subcommands of `colmap_lidar_mapper`, as functions a test can call.
// Each returns the process exit status (0 on success) and writes its result
// to `out` and problems to `err`; none of them throws.
#pragma once

#include <iosfwd>
#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "colmap_ext/database.h"
#include "colmap_ext/sparse_model.h"
#include "sfm/pair_selection.h"
#include "sfm/pair_validation.h"
#include "sfm/lidar_mapper.h"
#include "sfm/relative_motions.h"
#include "colmap_ext/colmap_runner.h"

namespace colmap_lidar {

// JSON of the numbers `database_info` prints.
nlohmann::ordered_json DatabaseSummaryToJson(const DatabaseSummary& summary);

// database_info --database_path DB: counts as JSON.
int RunDatabaseInfo(const std::string& database_path, std::ostream& out,
                    std::ostream& err);

// model_info --input_path MODEL: counts of a COLMAP sparse model (binary or
// text) as JSON, the numbers `colmap model_analyzer` prints.
nlohmann::ordered_json SparseModelSummaryToJson(const SparseModel& model);
int RunModelInfo(const std::string& model_path, std::ostream& out, std::ostream& err);

// How extract_and_match and automatic choose the image pairs COLMAP matches:
//   kScans       the pairs select_pairs chooses from DATASET/lidar (written to
//                <database>.pairs.txt), matched by colmap matches_importer;
//   kExhaustive  every image pair (colmap exhaustive_matcher);
//   kNone        no matching: features only (match later, for example with
//                select_pairs and matches_importer by hand).
enum class PairSelectionMode { kScans, kExhaustive, kNone };
// "scans", "exhaustive", "none".
const char* PairSelectionModeName(PairSelectionMode mode);
std::optional<PairSelectionMode> PairSelectionModeFromName(const std::string& name);

struct ExtractAndMatchOptions {
  ColmapMatchingOptions colmap;
  PairSelectionMode pair_selection = PairSelectionMode::kExhaustive;
  PairSelectionOptions selection;  // kScans only
  bool Check(std::string* error) const;
};

// extract_and_match --dataset_path DATASET [--database_path DB]
// [--pair_selection scans|exhaustive|none]: COLMAP's feature extraction with
// the rig's intrinsics, then COLMAP's matching of the pairs the mode gives
// (colmap_runner.h), then the database's counts as database_info prints.
// kScans needs DATASET/lidar and the rig's "lidar" extrinsic; both are
// checked before COLMAP starts.
int RunExtractAndMatch(const std::string& dataset_path, const std::string& database_path,
                       const ExtractAndMatchOptions& options, std::ostream& out,
                       std::ostream& err);

// select_pairs --database_path DB --lidar_path SCANS --rig_config rig.json
// --output_path pairs.txt: the image pairs worth matching, chosen from the
// scans (sfm/pair_selection.h), as COLMAP's match list for `colmap
// matches_importer --match_type pairs`. Needs the rig's "lidar" extrinsic.
int RunSelectPairs(const std::string& database_path, const std::string& lidar_path,
                   const std::string& rig_config_path, const std::string& output_path,
                   const PairSelectionOptions& options, std::ostream& out, std::ostream& err);

// relative_motions --database_path DB --rig_config rig.json --output_path
// motions.csv: the metric relative motion of every candidate station pair
// (sfm/relative_motions.h); warnings, progress and failures to `err`.
int RunRelativeMotions(const std::string& database_path, const std::string& rig_config_path,
                       const std::string& output_path, const RelativeMotionsOptions& options,
                       std::ostream& out, std::ostream& err);

// filter_pairs --database_path DB --rig_config rig.json --lidar_path SCANS
// --motions_path motions.csv --output_path validation.csv: the LiDAR grid
// check (and with options.cycle_check the triplet cycle check) of every
// motion of the table (sfm/pair_validation.h); writes the validation CSV,
// marks the image pairs of every rejected station pair DEGENERATE in DB
// (originals kept) and prints a summary. Stations whose scan cannot be used
// are left out of the grid check with a warning. With reject_unvalidated the
// image pairs of station pairs the table has no motion for are marked too.
struct FilterPairsPaths {
  std::string database_path;
  std::string rig_config_path;
  std::string lidar_path;
  std::string motions_path;
  std::string output_path;
};
struct FilterPairsOptions {
  PairValidationOptions validation;
  // Also mark the image pairs of station pairs without a motion in the table.
  bool reject_unvalidated = false;
};
int RunFilterPairs(const FilterPairsPaths& paths, const FilterPairsOptions& filter_options,
                   std::ostream& out, std::ostream& err);

// automatic --dataset_path DATASET [--output_path OUT]: COLMAP's extraction
// and matching into DATASET/database.db as extract_and_match does (reused
// when it exists; the CLI's default mode is kScans), then the pipeline
// (lidar_mapper.h) with DATASET/images, DATASET/lidar and DATASET/rig.json
// into OUT (default DATASET/sparse).
int RunAutomatic(const std::string& dataset_path, const std::string& output_path,
                 const ExtractAndMatchOptions& matching, const LidarMapperOptions& mapper,
                 std::ostream& out, std::ostream& err);

// apply_rig --database_path DB --rig_config rig.json: writes the rig's
// intrinsics into the database cameras of its images where they differ, as
// COLMAP's rig_configurator does, keeping the original rows (restore with
// restore_database).
int RunApplyRig(const std::string& database_path, const std::string& rig_config_path,
                std::ostream& out, std::ostream& err);

// restore_database --database_path DB: puts back every row colmap-lidar
// changed (two_view_geometries and cameras) and drops the backup tables.
int RunRestoreDatabase(const std::string& database_path, std::ostream& out, std::ostream& err);

// restore_two_view_geometries --database_path DB: puts back the rows that
// colmap-lidar saved before it changed two_view_geometries.
int RunRestoreTwoViewGeometries(const std::string& database_path,
                                std::ostream& out, std::ostream& err);

}  // namespace colmap_lidar
