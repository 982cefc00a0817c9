#include "sfm/pair_validation.h"

#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <ostream>
#include <stdexcept>

#include "base/csv.h"
#include "base/parallel.h"
#include "lidar/scan_io.h"

namespace colmap_lidar {

bool PairValidationOptions::Check(std::string* error) const {
  if (!(min_consistency_ratio >= 0 && min_consistency_ratio < 1)) {
    if (error) *error = "min_consistency_ratio must be in [0, 1)";
    return false;
  }
  if (backbone_check && !backbone.Check(error)) return false;
  if (grid_check && !grid.Check(error)) return false;
  if (image_check && !image.Check(error)) return false;
  if (cycle_check && !cycle.Check(error)) return false;
  return true;
}

std::string PairValidation::RejectedBy() const {
  if (backbone.Decides()) return backbone.contradicts ? "backbone" : "";
  if (!grid_valid) return "grid";
  if (!image_valid) return "image";
  if (!cycle_valid) return "cycle";
  return "";
}

std::string PairValidation::DecidedBy() const {
  if (backbone.Decides()) return "backbone";
  const std::string rejected_by = RejectedBy();
  if (!rejected_by.empty()) return rejected_by;
  if (cycle_checked) return "cycle";
  if (image.checked) return "image";
  if (grid_checked) return "grid";
  return "none";
}

LidarBackbone BuildStationBackbone(const StationSet& stations,
                                   const std::vector<MotionEdge>& motions,
                                   const LidarBackboneOptions& options, std::ostream* log) {
  const size_t n = stations.stations.size();
  std::vector<std::vector<Eigen::Vector3d>> scans(n);
  std::vector<std::string> names(n), read_errors(n);
  ParallelFor(n, options.num_threads, [&](size_t s) {
    const Station& station = stations.stations[s];
    names[s] = station.name;
    if (!station.has_scan()) return;
    try {
      // Thinned as the registrations thin them: a station's scan is kept
      // through many registrations, at a few percent of its points.
      scans[s] = ThinnedForRegistration(ReadScan(station.lidar_path).points, options.registration);
    } catch (const std::exception& e) {
      read_errors[s] = e.what();
    }
  });
  if (log) {
    for (size_t s = 0; s < n; ++s) {
      if (!read_errors[s].empty()) {
        *log << "warning: station " << names[s] << ": " << read_errors[s]
             << "; it is not in the LiDAR backbone\n";
      }
    }
  }
  std::vector<std::pair<int, int>> pairs;
  for (const MotionEdge& m : motions) pairs.push_back({m.station_i, m.station_j});
  return BuildLidarBackbone(scans, names, pairs, options, log);
}

size_t StationGrids::NumUsable() const {
  size_t n = 0;
  for (const auto& grid : grids) n += grid ? 1 : 0;
  return n;
}

StationGrids BuildStationGrids(const std::vector<std::string>& scan_paths,
                               const ScanGridOptions& options, int num_threads,
                               std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  StationGrids result;
  result.grids.resize(scan_paths.size());
  std::vector<std::string> problems(scan_paths.size());
  std::atomic<size_t> done{0};
  std::mutex log_mutex;
  ParallelFor(scan_paths.size(), num_threads, [&](size_t i) {
    if (scan_paths[i].empty()) return;
    try {
      ScanReadStats stats;
      const PointCloud cloud = ReadScan(scan_paths[i], &stats);
      auto grid = std::make_unique<ScanOccupancyGrid>(cloud.points, options);
      if (grid->NumOccupied() == 0) {
        problems[i] = scan_paths[i] + ": no point within " + std::to_string(options.EffectiveMaxRange()) +
                      " m of the sensor";
      } else {
        result.grids[i] = std::move(grid);
      }
    } catch (const std::exception& e) {
      problems[i] = e.what();
    }
    const size_t n = ++done;
    if (log && (n % 50 == 0 || n == scan_paths.size())) {
      std::lock_guard<std::mutex> lock(log_mutex);
      *log << "occupancy grids: " << n << " of " << scan_paths.size() << " scans\n";
    }
  });
  for (const std::string& problem : problems) {
    if (!problem.empty()) {
      result.warnings.push_back("unusable scan, its station takes no part in the LiDAR checks: " +
                                problem);
    }
  }
  return result;
}

StationGrids BuildStationGrids(const StationSet& stations, const ScanGridOptions& options,
                               int num_threads, std::ostream* log) {
  std::vector<std::string> scan_paths;
  for (const Station& station : stations.stations) scan_paths.push_back(station.lidar_path);
  return BuildStationGrids(scan_paths, options, num_threads, log);
}

namespace {

Eigen::Isometry3d ToIsometry(const Rigid3d& b_from_a) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = b_from_a.rotation.toRotationMatrix();
  T.translation() = b_from_a.translation;
  return T;
}

}  // namespace

void CheckGridConsistency(const ScanOccupancyGrid& grid_i, const ScanOccupancyGrid& grid_j,
                          const Rigid3d& left_j_from_left_i, const Rigid3d& lidar_from_rig,
                          double min_consistency_ratio, PairValidation* result) {
  const Rigid3d lidar_j_from_lidar_i =
      lidar_from_rig * left_j_from_left_i * lidar_from_rig.Inverse();
  const Eigen::Isometry3d j_from_i = ToIsometry(lidar_j_from_lidar_i);
  result->rc_ij = ComputeConsistencyRatio(grid_i, grid_j, j_from_i);
  result->rc_ji = ComputeConsistencyRatio(grid_j, grid_i, j_from_i.inverse());
  result->grid_checked = true;
  result->grid_valid = result->rc_ij.ratio > min_consistency_ratio &&
                       result->rc_ji.ratio > min_consistency_ratio;
}

std::vector<PairValidation> ValidateStationPairs(const std::vector<MotionEdge>& motions,
                                                 const StationGrids& grids,
                                                 const Rigid3d& lidar_from_rig,
                                                 const PairValidationOptions& options,
                                                 std::ostream* log,
                                                 const StationImageEvidence* images,
                                                 LidarBackbone* backbone) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  std::vector<PairValidation> results(motions.size());
  for (size_t m = 0; m < motions.size(); ++m) {
    const MotionEdge& edge = motions[m];
    for (int s : {edge.station_i, edge.station_j}) {
      if (s < 0 || static_cast<size_t>(s) >= grids.grids.size()) {
        throw std::invalid_argument("motion " + std::to_string(m) + " refers to station index " +
                                    std::to_string(s) + " of " +
                                    std::to_string(grids.grids.size()));
      }
    }
    results[m].station_i = edge.station_i;
    results[m].station_j = edge.station_j;
  }
  if (options.grid_check) {
    std::atomic<size_t> done{0};
    std::mutex log_mutex;
    ParallelFor(motions.size(), options.num_threads, [&](size_t m) {
      const auto& grid_i = grids.grids[static_cast<size_t>(motions[m].station_i)];
      const auto& grid_j = grids.grids[static_cast<size_t>(motions[m].station_j)];
      if (grid_i && grid_j) {
        CheckGridConsistency(*grid_i, *grid_j, motions[m].j_from_i, lidar_from_rig,
                             options.min_consistency_ratio, &results[m]);
      }
      const size_t n = ++done;
      if (log && (n % 500 == 0 || n == motions.size())) {
        std::lock_guard<std::mutex> lock(log_mutex);
        *log << "grid check: " << n << " of " << motions.size() << " station pairs\n";
      }
    });
  }
  if (options.image_check && images != nullptr) {
    if (images->stations.size() != grids.grids.size()) {
      throw std::invalid_argument("image evidence of " + std::to_string(images->stations.size()) +
                                  " stations for " + std::to_string(grids.grids.size()));
    }
    std::atomic<size_t> done{0};
    std::mutex log_mutex;
    ParallelFor(motions.size(), options.num_threads, [&](size_t m) {
      PairValidation& r = results[m];
      r.image = CheckImageConsistency(*images, motions[m].station_i, motions[m].station_j,
                                      motions[m].j_from_i, options.image);
      r.image_valid = r.image.valid;
      const size_t n = ++done;
      if (log && (n % 500 == 0 || n == motions.size())) {
        std::lock_guard<std::mutex> lock(log_mutex);
        *log << "image check: " << n << " of " << motions.size() << " station pairs\n";
      }
    });
  }
  const bool backbone_check = options.backbone_check && backbone != nullptr;
  if (backbone_check) {
    if (backbone->frame.size() != grids.grids.size()) {
      throw std::invalid_argument("a LiDAR backbone of " + std::to_string(backbone->frame.size()) +
                                  " stations for " + std::to_string(grids.grids.size()));
    }
    // The chain's steps sharpened by the image motions of their own station
    // pairs (image odometry); each of those motions is tested with its own
    // step as the scans alone measured it. Only a motion that the scans' and
    // the images' own checks pass may sharpen (and calibrate) a step: where a
    // step leaves a direction free (a wall seen alone), a motion off by the
    // scene's repeat along it agrees with the step, and every motion
    // predicted through that step would then be judged by the wrong one.
    std::vector<ImageMotion> image_motions, sharpening_motions;
    for (size_t m = 0; m < motions.size(); ++m) {
      const MotionEdge& edge = motions[m];
      image_motions.push_back({edge.station_i, edge.station_j, edge.j_from_i,
                               edge.covariance ? *edge.covariance : Matrix6d::Constant(NAN)});
      sharpening_motions.push_back(image_motions.back());
      if (!results[m].grid_valid || !results[m].image_valid) {
        sharpening_motions.back().covariance = Matrix6d::Constant(NAN);
      }
    }
    const double image_variance_factor = ImageMotionVarianceFactor(
        *backbone, sharpening_motions, lidar_from_rig, options.backbone);
    for (ImageMotion& motion : image_motions) motion.covariance *= image_variance_factor;
    for (ImageMotion& motion : sharpening_motions) motion.covariance *= image_variance_factor;
    LidarBackbone sharpened = *backbone;
    std::vector<int> sharpened_edge = SharpenChainWithImageMotions(
        &sharpened, sharpening_motions, lidar_from_rig, options.backbone);
    auto test_motions = [&] {
      ParallelFor(motions.size(), options.num_threads, [&](size_t m) {
        const MotionEdge& edge = motions[m];
        if (!edge.covariance) return;
        const BackbonePrediction prediction = PredictImageMotion(
            sharpened, *backbone, sharpened_edge[m], edge.station_i, edge.station_j);
        results[m].backbone_path = prediction.path;
        results[m].backbone =
            TestMotionAgainstBackbone(prediction, edge.j_from_i, image_motions[m].covariance,
                                      lidar_from_rig, options.backbone);
      });
    };
    test_motions();
    // The pairs the scans' chain could not guess, and whose motions the
    // backbone cannot yet decide: registered from the sharpened chain's
    // guess (once; the backbone keeps them for the next validation).
    std::vector<std::pair<int, int>> undecided;
    for (const PairValidation& r : results) {
      if (r.backbone.tested && !r.backbone.Decides()) undecided.push_back({r.station_i, r.station_j});
    }
    LidarBackboneOptions registration_options = options.backbone;
    registration_options.num_threads = options.num_threads;
    const size_t joined =
        RegisterPairsBeyondReach(backbone, sharpened, undecided, registration_options);
    if (joined > 0) {
      sharpened = *backbone;
      sharpened_edge = SharpenChainWithImageMotions(&sharpened, sharpening_motions, lidar_from_rig,
                                                    options.backbone);
      test_motions();
    }
    if (log) {
      size_t steps = 0, sharpened_steps = 0;
      for (const BackboneEdge& e : sharpened.edges) {
        steps += e.chain ? 1 : 0;
        sharpened_steps += e.image_motion >= 0 ? 1 : 0;
      }
      *log << "LiDAR backbone: " << sharpened_steps << " of " << steps
           << " chain steps sharpened by the image motion of their station pair; "
           << sharpened.num_direct_contradicted - backbone->num_direct_contradicted
           << " direct registrations left out where the sharpened chain disagrees; the image "
              "motions' variance factor "
           << image_variance_factor << "; " << joined
           << " pairs registered from the sharpened chain's guess\n";
    }
  }
  // What the checks below the backbone say, where it does not decide.
  auto checks_pass = [&](const PairValidation& r) {
    return r.backbone.Decides() ? r.backbone.confirms : r.grid_valid && r.image_valid;
  };
  if (options.cycle_check) {
    std::vector<bool> kept(motions.size());
    for (size_t m = 0; m < motions.size(); ++m) kept[m] = checks_pass(results[m]);
    const std::vector<std::optional<EdgeCycleResult>> cycles =
        CheckTripletCyclesAmong(motions, kept, options.cycle);
    for (size_t m = 0; m < motions.size(); ++m) {
      if (!cycles[m]) continue;
      PairValidation& r = results[m];
      r.cycle_checked = true;
      r.cycle = *cycles[m];
      r.cycle_valid = cycles[m]->valid;
    }
  }
  for (PairValidation& r : results) {
    r.valid = r.backbone.Decides() ? r.backbone.confirms : checks_pass(r) && r.cycle_valid;
  }
  return results;
}

StationPairsValidation ValidateStationPairsWithScans(const StationSet& stations,
                                                     const std::vector<MotionEdge>& motions,
                                                     const Rigid3d& lidar_from_rig,
                                                     const PairValidationOptions& options,
                                                     std::ostream* log, const Database* database,
                                                     const StereoRig* rig) {
  StationPairsValidation result;
  if (options.backbone_check) {
    LidarBackboneOptions backbone_options = options.backbone;
    backbone_options.num_threads = options.num_threads;
    result.backbone = BuildStationBackbone(stations, motions, backbone_options, log);
  }
  result.grids.grids.resize(stations.stations.size());
  if (options.grid_check) {
    result.grids = BuildStationGrids(stations, options.grid, options.num_threads, log);
    if (log) {
      for (const std::string& warning : result.grids.warnings) *log << "warning: " << warning << "\n";
    }
  }
  const bool image_check = options.image_check && database != nullptr && rig != nullptr;
  if (image_check) {
    result.images = BuildStationImageEvidence(*database, stations, *rig, lidar_from_rig,
                                              options.image, options.num_threads, log);
    if (log) {
      for (const std::string& warning : result.images.warnings) *log << "warning: " << warning << "\n";
    }
  }
  result.validations = ValidateStationPairs(motions, result.grids, lidar_from_rig, options, log,
                                            image_check ? &result.images : nullptr,
                                            options.backbone_check ? &result.backbone : nullptr);
  return result;
}

namespace {

// The pairs (i, j) of a model's stations, in the order of model_stations,
// whose sensors are at most max_distance_m apart (0: no bound) and whose
// rigs turn by at most max_rotation_deg from each other, at the model's
// poses, among the stations `take` accepts.
template <typename Take>
std::vector<std::pair<int, int>> ModelStationPairsInView(const std::vector<int>& model_stations,
                                                         const std::vector<Rigid3d>& rig_from_world,
                                                         double max_distance_m,
                                                         double max_rotation_deg, Take&& take) {
  std::vector<std::pair<int, int>> pairs;
  for (size_t a = 0; a < model_stations.size(); ++a) {
    for (size_t b = a + 1; b < model_stations.size(); ++b) {
      const int i = model_stations[a], j = model_stations[b];
      if (i < 0 || j < 0 || static_cast<size_t>(std::max(i, j)) >= rig_from_world.size()) {
        throw std::invalid_argument("model station index outside the poses");
      }
      const bool take_i = take(i), take_j = take(j);  // both: each may refuse its index
      if (!take_i || !take_j) continue;
      const Eigen::Vector3d ci = rig_from_world[static_cast<size_t>(i)].Inverse().translation;
      const Eigen::Vector3d cj = rig_from_world[static_cast<size_t>(j)].Inverse().translation;
      if (max_distance_m > 0 && (ci - cj).norm() > max_distance_m) continue;
      const Rigid3d j_from_i =
          rig_from_world[static_cast<size_t>(j)] * rig_from_world[static_cast<size_t>(i)].Inverse();
      if (RotationDistanceDeg(j_from_i.rotation, Eigen::Quaterniond::Identity()) > max_rotation_deg) {
        continue;
      }
      pairs.emplace_back(i, j);
    }
  }
  return pairs;
}

Rigid3d ModelMotion(const std::vector<Rigid3d>& rig_from_world, int i, int j) {
  return rig_from_world[static_cast<size_t>(j)] * rig_from_world[static_cast<size_t>(i)].Inverse();
}

}  // namespace

std::vector<PairValidation> FindModelScanContradictions(
    const std::vector<int>& model_stations, const std::vector<Rigid3d>& rig_from_world,
    const StationGrids& grids, const Rigid3d& lidar_from_rig, double max_distance_m,
    double min_consistency_ratio, int num_threads, size_t* num_checked,
    double max_rotation_deg) {
  const std::vector<std::pair<int, int>> pairs = ModelStationPairsInView(
      model_stations, rig_from_world, max_distance_m, max_rotation_deg, [&](int s) {
        if (static_cast<size_t>(s) >= grids.grids.size()) {
          throw std::invalid_argument("model station index outside the grids or poses");
        }
        return grids.grids[static_cast<size_t>(s)] != nullptr;
      });
  std::vector<PairValidation> checks(pairs.size());
  ParallelFor(pairs.size(), num_threads, [&](size_t p) {
    const auto [i, j] = pairs[p];
    checks[p].station_i = i;
    checks[p].station_j = j;
    CheckGridConsistency(*grids.grids[static_cast<size_t>(i)], *grids.grids[static_cast<size_t>(j)],
                         ModelMotion(rig_from_world, i, j), lidar_from_rig, min_consistency_ratio,
                         &checks[p]);
    checks[p].valid = checks[p].grid_valid;
  });
  if (num_checked) *num_checked = checks.size();
  std::vector<PairValidation> contradictions;
  for (const PairValidation& v : checks) {
    if (!v.grid_valid) contradictions.push_back(v);
  }
  return contradictions;
}

std::vector<PairValidation> FindModelImageContradictions(
    const std::vector<int>& model_stations, const std::vector<Rigid3d>& rig_from_world,
    const StationImageEvidence& evidence, const ImageConsistencyOptions& options,
    double max_distance_m, double max_rotation_deg, int num_threads, size_t* num_checked) {
  const std::vector<std::pair<int, int>> pairs = ModelStationPairsInView(
      model_stations, rig_from_world, max_distance_m, max_rotation_deg,
      [&](int s) { return static_cast<size_t>(s) < evidence.stations.size(); });
  std::vector<PairValidation> checks(pairs.size());
  ParallelFor(pairs.size(), num_threads, [&](size_t p) {
    const auto [i, j] = pairs[p];
    checks[p].station_i = i;
    checks[p].station_j = j;
    checks[p].image = CheckImageConsistency(evidence, i, j, ModelMotion(rig_from_world, i, j),
                                            options);
  });
  size_t judged = 0;
  std::vector<PairValidation> contradictions;
  for (PairValidation& v : checks) {
    if (!v.image.checked) continue;
    ++judged;
    if (v.image.valid || v.image.reason == "unconfirmed") continue;
    v.image_valid = false;
    v.valid = false;
    contradictions.push_back(v);
  }
  if (num_checked) *num_checked = judged;
  return contradictions;
}

RejectionSummary MarkRejectedPairsDegenerate(Database* database, const StationSet& stations,
                                             const std::vector<PairValidation>& validations,
                                             bool reject_unvalidated) {
  // Verdict per station pair (min, max): true = keep.
  std::map<std::pair<int, int>, bool> keep;
  for (const PairValidation& v : validations) {
    keep[std::minmax(v.station_i, v.station_j)] = v.valid;
  }
  RejectionSummary summary;
  std::set<std::pair<int, int>> rejected, unvalidated;
  std::vector<Database::TwoViewGeometryUpdate> updates;
  for (const TwoViewGeometryRow& row : database->ReadAllTwoViewGeometries()) {
    const auto a = stations.station_of_image.find(row.image_id1);
    const auto b = stations.station_of_image.find(row.image_id2);
    if (a == stations.station_of_image.end() || b == stations.station_of_image.end()) continue;
    const int sa = a->second.station_index, sb = b->second.station_index;
    if (sa == sb) continue;
    const auto pair = std::minmax(sa, sb);
    const auto verdict = keep.find(pair);
    if (verdict == keep.end()) {
      if (!reject_unvalidated) continue;
      unvalidated.insert(pair);
    } else if (verdict->second) {
      continue;
    } else {
      rejected.insert(pair);
    }
    const TwoViewGeometry& geometry = row.geometry;
    if (geometry.config == static_cast<int>(TwoViewGeometryConfig::kDegenerate) &&
        geometry.inlier_matches.empty()) {
      ++summary.image_pairs_already_marked;
      continue;
    }
    Database::TwoViewGeometryUpdate update;
    update.pair_id = row.pair_id;
    update.config = static_cast<int>(TwoViewGeometryConfig::kDegenerate);
    updates.push_back(std::move(update));
  }
  database->UpdateTwoViewGeometries(updates);
  for (const PairValidation& v : validations) summary.station_pairs_rejected += v.valid ? 0 : 1;
  summary.station_pairs_unvalidated = unvalidated.size();
  summary.image_pairs_marked = updates.size();
  return summary;
}

void WritePairValidationCsv(const std::string& path, const StationSet& stations,
                            const std::vector<PairValidation>& validations) {
  auto number = [](bool computed, double value) {
    return computed ? CsvField("%.6f", value) : std::string("nan");
  };
  auto flag = [](bool value) { return std::string(value ? "1" : "0"); };
  std::vector<std::vector<std::string>> rows;
  for (const PairValidation& v : validations) {
    rows.push_back({stations.stations.at(static_cast<size_t>(v.station_i)).name,
                    stations.stations.at(static_cast<size_t>(v.station_j)).name,
                    number(v.grid_checked, v.rc_ij.ratio), number(v.grid_checked, v.rc_ji.ratio),
                    flag(v.grid_valid), number(v.cycle_checked, v.cycle.success_rate),
                    flag(v.cycle_valid), flag(v.valid),
                    number(v.image.checked, v.image.distinct_rate),
                    number(v.image.checked, v.image.conflict_rate), flag(v.image_valid),
                    v.RejectedBy(), v.DecidedBy(),
                    number(v.backbone.tested, v.backbone.mahalanobis_sq), v.backbone.unconstrained});
  }
  WriteCsvTable(path, "validation table", kPairValidationCsvHeader, rows);
}

void CheckPairValidationCsvReplaceable(const std::string& path) {
  CheckCsvTableReplaceable(path, "validation table", kPairValidationCsvHeader);
}

}  // namespace colmap_lidar
