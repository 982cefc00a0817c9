#include "eval/validation_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <ostream>
#include <sstream>

#include "base/atomic_file.h"
#include "colmap_ext/sparse_model.h"
#include "sfm/relative_motions.h"
#include "colmap_ext/rig_config.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

MotionError CompareWithTruth(const Rigid3d& estimate, const Rigid3d& truth,
                             const MotionLabelOptions& options) {
  MotionError e;
  e.rotation_deg = RotationDistanceDeg(estimate.rotation, truth.rotation);
  e.translation_m = (estimate.translation - truth.translation).norm();
  e.outlier = e.rotation_deg > options.max_rotation_deg || e.translation_m > options.max_translation_m;
  return e;
}

double ConfusionMatrix::Recall() const {
  const int n = true_positives + false_negatives;
  return n == 0 ? std::numeric_limits<double>::quiet_NaN()
                : static_cast<double>(true_positives) / n;
}

double ConfusionMatrix::Precision() const {
  const int n = true_positives + false_positives;
  return n == 0 ? std::numeric_limits<double>::quiet_NaN()
                : static_cast<double>(true_positives) / n;
}

ConfusionMatrix Confuse(const std::vector<bool>& outlier, const std::vector<bool>& rejected) {
  if (outlier.size() != rejected.size()) {
    throw std::invalid_argument("labels and verdicts differ in number");
  }
  ConfusionMatrix c;
  for (size_t k = 0; k < outlier.size(); ++k) {
    if (outlier[k]) {
      ++(rejected[k] ? c.true_positives : c.false_negatives);
    } else {
      ++(rejected[k] ? c.false_positives : c.true_negatives);
    }
  }
  return c;
}

std::vector<ValidationMethod> CompareValidationMethods(
    const std::vector<MotionEdge>& motions, const std::vector<bool>& outlier,
    const std::vector<PairValidation>& grid_check, const CycleCheckOptions& cycle,
    bool with_image_check) {
  if (grid_check.size() != motions.size() || outlier.size() != motions.size()) {
    throw std::invalid_argument("motions, labels and grid checks differ in number");
  }
  // Success rate 0 only: the smallest positive threshold.
  const double any_pass = std::nextafter(0.0, 1.0);
  struct Spec {
    std::string name;
    bool grid;
    bool cycles;
    CycleCheckOptions::Mode mode;
    double min_success_rate;
    bool image = false;
    bool robust = false;  // the robust choice, motions weighted by the image check
  };
  const CycleCheckOptions::Mode kRotation = CycleCheckOptions::Mode::kRotation;
  const CycleCheckOptions::Mode kTransform = CycleCheckOptions::Mode::kTransform;
  const std::vector<Spec> specs = {
      {"RC", false, true, kRotation, any_pass},     {"TC", false, true, kTransform, any_pass},
      {"GC", true, false, kTransform, 0},           {"SR(0.9)", false, true, kTransform, 0.9},
      {"SR(0.6)", false, true, kTransform, 0.6},    {"GC+SR(0.9)", true, true, kTransform, 0.9},
      {"GC+SR(0.6)", true, true, kTransform, 0.6},
  };
  std::vector<Spec> all_specs = specs;
  if (with_image_check) {
    all_specs.push_back({"IC", false, false, kTransform, 0, true});
    all_specs.push_back({"GC+IC", true, false, kTransform, 0, true});
    all_specs.push_back({"GC+IC+SR(0.6)", true, true, kTransform, 0.6, true});
    all_specs.push_back({"GC+IC+robust(0.6)", true, true, kTransform, 0.6, true, true});
  }
  std::vector<ValidationMethod> methods;
  for (const Spec& spec : all_specs) {
    ValidationMethod method;
    method.name = spec.name;
    method.rejected.assign(motions.size(), false);
    std::vector<bool> kept(motions.size());
    for (size_t m = 0; m < motions.size(); ++m) {
      method.rejected[m] = (spec.grid && !grid_check[m].grid_valid) ||
                           (spec.image && !grid_check[m].image_valid);
      kept[m] = !method.rejected[m];
    }
    if (spec.cycles) {
      CycleCheckOptions options = cycle;
      options.mode = spec.mode;
      options.min_success_rate = spec.min_success_rate;
      // The paper's rows keep the paper's vote; the image-check rows are the
      // validation as configured (its pruned vote by default).
      if (!spec.image) options.prune = false;
      std::vector<MotionEdge> weighted = motions;
      if (spec.robust) {
        // Weight: the distinctive keypoints the image check confirmed, the
        // evidence that tells a true motion from a consistent wrong one.
        options.robust = true;
        for (size_t m = 0; m < motions.size(); ++m) {
          weighted[m].weight = static_cast<double>(grid_check[m].image.num_distinct_confirmed);
        }
      }
      const std::vector<std::optional<EdgeCycleResult>> results =
          CheckTripletCyclesAmong(weighted, kept, options);
      for (size_t m = 0; m < motions.size(); ++m) {
        if (results[m] && !results[m]->valid) method.rejected[m] = true;
      }
    }
    method.confusion = Confuse(outlier, method.rejected);
    methods.push_back(std::move(method));
  }
  return methods;
}

namespace {

std::string Percent(double value) {
  if (std::isnan(value)) return "n/a";
  char text[32];
  std::snprintf(text, sizeof(text), "%.2f%%", 100 * value);
  return text;
}

}  // namespace

std::string ValidationTable(const std::vector<ValidationMethod>& methods) {
  std::ostringstream table;
  table << "| method | confusion matrix [TN, FP; FN, TP] | recall | precision |\n"
        << "| --- | --- | --- | --- |\n";
  for (const ValidationMethod& m : methods) {
    const ConfusionMatrix& c = m.confusion;
    table << "| " << m.name << " | [" << c.true_negatives << ", " << c.false_positives << "; "
          << c.false_negatives << ", " << c.true_positives << "] | " << Percent(c.Recall())
          << " | " << Percent(c.Precision()) << " |\n";
  }
  return table.str();
}

nlohmann::ordered_json ValidationMethodsToJson(const std::vector<ValidationMethod>& methods) {
  nlohmann::ordered_json json = nlohmann::ordered_json::array();
  auto number = [](double v) { return std::isnan(v) ? nlohmann::ordered_json() : nlohmann::ordered_json(v); };
  for (const ValidationMethod& m : methods) {
    const ConfusionMatrix& c = m.confusion;
    json.push_back({{"method", m.name},
                    {"true_negatives", c.true_negatives},
                    {"false_positives", c.false_positives},
                    {"false_negatives", c.false_negatives},
                    {"true_positives", c.true_positives},
                    {"recall", number(c.Recall())},
                    {"precision", number(c.Precision())}});
  }
  return json;
}

int RunValidationReport(const ValidationReportOptions& options, std::ostream& out,
                        std::ostream& err) {
  try {
    std::string error;
    PairValidationOptions grid_only = options.validation;
    grid_only.grid_check = true;
    grid_only.cycle_check = false;
    if (!grid_only.Check(&error) || !options.validation.cycle.Check(&error)) {
      err << "error: " << error << "\n";
      return 2;
    }
    const RigConfig rig = ReadRigConfig(options.rig_config_path);
    if (!rig.lidar_from_rig) {
      err << "error: " << options.rig_config_path
          << ": the rig has no \"lidar\" object (lidar_from_rig); the grid check needs it\n";
      return 1;
    }
    const std::string& prefix = rig.RefCamera().image_prefix;
    const SparseModel truth = ReadSparseModel(options.ground_truth_path);
    std::map<std::string, Rigid3d> left_from_world;
    for (const auto& [id, image] : truth.images) {
      if (image.name.rfind(prefix, 0) != 0) continue;
      const std::string rest = image.name.substr(prefix.size());
      left_from_world[rest.substr(0, rest.rfind('.'))] = image.cam_from_world;
    }
    const std::vector<RelativeMotionRecord> records = ReadRelativeMotionsCsv(options.motions_path);
    // Stations by name, in the order they first appear.
    std::map<std::string, int> index;
    std::vector<std::string> names;
    auto station = [&](const std::string& name) {
      const auto [it, inserted] = index.emplace(name, static_cast<int>(names.size()));
      if (inserted) names.push_back(name);
      return it->second;
    };
    std::vector<MotionEdge> motions;
    std::vector<MotionError> errors;
    std::vector<bool> outlier;
    for (const RelativeMotionRecord& r : records) {
      for (const std::string& name : {r.station_i, r.station_j}) {
        if (left_from_world.count(name) == 0) {
          err << "error: " << options.ground_truth_path << ": no image " << prefix << name
              << ".* (station " << name << " of " << options.motions_path << ")\n";
          return 1;
        }
      }
      motions.push_back({station(r.station_i), station(r.station_j), r.left_j_from_left_i});
      const Rigid3d true_motion =
          left_from_world.at(r.station_j) * left_from_world.at(r.station_i).Inverse();
      errors.push_back(CompareWithTruth(r.left_j_from_left_i, true_motion, options.labels));
      outlier.push_back(errors.back().outlier);
    }
    std::vector<std::string> scan_paths;
    for (const std::string& name : names) {
      scan_paths.push_back(FindLidarScan(options.lidar_path, name));
      if (scan_paths.back().empty()) {
        err << "warning: station " << name << ": no scan in " << options.lidar_path
            << " (.pcd, .ply or .bin); its motions are kept by the grid check\n";
      }
    }
    const StationGrids grids = BuildStationGrids(scan_paths, grid_only.grid,
                                                 grid_only.num_threads, &err);
    for (const std::string& warning : grids.warnings) err << "warning: " << warning << "\n";
    // The image check needs the stations' images: those of the database, in
    // the order of `names`.
    StationImageEvidence images;
    const bool with_image_check = !options.database_path.empty() && grid_only.image_check;
    if (with_image_check) {
      const Database db = Database::Open(options.database_path);
      const StationSet all = GroupImagesIntoStations(db.ReadAllImages(), rig, options.lidar_path);
      StationSet ordered;
      for (const std::string& name : names) {
        Station station;
        station.name = name;
        for (const Station& s : all.stations) {
          if (s.name == name) station = s;
        }
        ordered.stations.push_back(station);
      }
      const StereoRig stereo = StereoRigFromConfig(rig, db, ordered);
      images = BuildStationImageEvidence(db, ordered, stereo, *rig.lidar_from_rig, grid_only.image,
                                         grid_only.num_threads, &err);
      for (const std::string& warning : images.warnings) err << "warning: " << warning << "\n";
    }
    const std::vector<PairValidation> grid_check =
        ValidateStationPairs(motions, grids, *rig.lidar_from_rig, grid_only, &err,
                             with_image_check ? &images : nullptr);
    const std::vector<ValidationMethod> methods = CompareValidationMethods(
        motions, outlier, grid_check, options.validation.cycle, with_image_check);
    const int num_outliers = static_cast<int>(std::count(outlier.begin(), outlier.end(), true));
    out << motions.size() << " motions, " << num_outliers << " outliers (more than "
        << options.labels.max_rotation_deg << " deg or " << options.labels.max_translation_m
        << " m from the truth); " << grids.NumUsable() << " of " << names.size()
        << " scans usable; r_c threshold " << grid_only.min_consistency_ratio << ", "
        << grid_only.grid.resolution << " m cells to " << grid_only.grid.EffectiveMaxRange()
        << " m, " << (grid_only.grid.grazing_margin ? "grazing margin" : "one-cell margin")
        << "; cycles within " << options.validation.cycle.max_rotation_deg << " deg and "
        << options.validation.cycle.max_translation_m << " m or "
        << 100 * options.validation.cycle.relative_translation_tolerance
        << "% of the triplet's path\n\n"
        << ValidationTable(methods);
    if (!options.output_path.empty()) {
      nlohmann::ordered_json rows = nlohmann::ordered_json::array();
      for (size_t m = 0; m < motions.size(); ++m) {
        nlohmann::ordered_json rejected = nlohmann::ordered_json::object();
        for (const ValidationMethod& method : methods) rejected[method.name] = method.rejected[m];
        auto ratio = [&](const ConsistencyRatio& r) {
          return grid_check[m].grid_checked ? nlohmann::ordered_json(r.ratio)
                                            : nlohmann::ordered_json();
        };
        rows.push_back({{"station_i", records[m].station_i},
                        {"station_j", records[m].station_j},
                        {"view_type", records[m].view_type},
                        {"rotation_error_deg", errors[m].rotation_deg},
                        {"translation_error_m", errors[m].translation_m},
                        {"outlier", errors[m].outlier},
                        {"rc_ij", ratio(grid_check[m].rc_ij)},
                        {"rc_ji", ratio(grid_check[m].rc_ji)},
                        {"image_checked", grid_check[m].image.checked},
                        {"image_reason", grid_check[m].image.reason},
                        {"image_cells", grid_check[m].image.num_cells},
                        {"image_dead_cells", grid_check[m].image.num_dead_cells},
                        {"image_distinct_covisible", grid_check[m].image.num_distinct_covisible},
                        {"image_distinct_confirmed", grid_check[m].image.num_distinct_confirmed},
                        {"image_distinct_searched", grid_check[m].image.num_distinct_searched},
                        {"image_distinct_conflicting", grid_check[m].image.num_distinct_conflicting},
                        {"image_repeated_covisible", grid_check[m].image.num_repeated_covisible},
                        {"image_repeated_confirmed", grid_check[m].image.num_repeated_confirmed},
                        {"rejected", rejected}});
      }
      const nlohmann::ordered_json report = {
          {"motions_path", options.motions_path},
          {"rig_config_path", options.rig_config_path},
          {"lidar_path", options.lidar_path},
          {"ground_truth_path", options.ground_truth_path},
          {"outlier_max_rotation_deg", options.labels.max_rotation_deg},
          {"outlier_max_translation_m", options.labels.max_translation_m},
          {"min_consistency_ratio", grid_only.min_consistency_ratio},
          {"grid_resolution_m", grid_only.grid.resolution},
          {"num_motions", motions.size()},
          {"num_outliers", num_outliers},
          {"methods", ValidationMethodsToJson(methods)},
          {"motions", rows}};
      WriteFileAtomically(options.output_path, "the report",
                          [&](std::ostream& file) { file << report.dump(2) << "\n"; },
                          {options.motions_path, options.rig_config_path, options.database_path});
    }
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
