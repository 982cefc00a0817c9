#include "sfm/lidar_backbone.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <set>
#include <optional>
#include <ostream>
#include <queue>
#include <stdexcept>
#include <tuple>

#include <Eigen/Eigenvalues>

#include "base/parallel.h"

namespace colmap_lidar {
namespace {

// The median of chi-square with 6 degrees of freedom.
constexpr double kChiSquare6Median = 5.3481206;

std::string Num(double value, const char* format = "%.3g") {
  char buffer[48];
  std::snprintf(buffer, sizeof(buffer), format, value);
  return buffer;
}

Matrix6d Symmetric(const Matrix6d& m) { return 0.5 * (m + m.transpose()); }

double SquaredMahalanobis(const Vector6d& error, const Matrix6d& covariance) {
  const Eigen::LDLT<Matrix6d> ldlt(Symmetric(covariance));
  if (ldlt.info() != Eigen::Success) return std::numeric_limits<double>::infinity();
  return error.dot(ldlt.solve(error));
}

// The inverse of a motion with its covariance: (T^-1, Ad_{T^-1} S Ad_{T^-1}^T).
std::pair<Rigid3d, Matrix6d> Inverted(const Rigid3d& motion, const Matrix6d& covariance) {
  const Rigid3d inverse = motion.Inverse();
  const Matrix6d adjoint = Adjoint(inverse);
  return {inverse, adjoint * covariance * adjoint.transpose()};
}

// The adjacency of the backbone: per station, (edge index, other station).
std::vector<std::vector<std::pair<size_t, int>>> Adjacency(const LidarBackbone& backbone) {
  std::vector<std::vector<std::pair<size_t, int>>> adjacent(backbone.frame.size());
  for (size_t e = 0; e < backbone.edges.size(); ++e) {
    const BackboneEdge& edge = backbone.edges[e];
    adjacent[static_cast<size_t>(edge.station_i)].push_back({e, edge.station_j});
    adjacent[static_cast<size_t>(edge.station_j)].push_back({e, edge.station_i});
  }
  return adjacent;
}

// Composes the edges of `path` (edge indices, from station_i on) into
// lidar_last_from_lidar_first with its covariance, each step's
// Exp(d_step) E_step * C = Exp(d_step + Ad_E d_C) E C.
BackbonePrediction Compose(const LidarBackbone& backbone, int station_i,
                           const std::vector<size_t>& path) {
  BackbonePrediction prediction;
  prediction.has_path = true;
  prediction.path.reserve(path.size() + 1);
  prediction.path.push_back(station_i);
  for (const size_t e : path) {
    const BackboneEdge& edge = backbone.edges[e];
    const int from = prediction.path.back();
    Rigid3d step = edge.lidar_j_from_lidar_i;
    Matrix6d step_covariance = edge.covariance;
    if (edge.station_i != from) std::tie(step, step_covariance) = Inverted(step, step_covariance);
    prediction.path.push_back(edge.station_i == from ? edge.station_j : edge.station_i);
    const Matrix6d adjoint = Adjoint(step);
    prediction.covariance =
        step_covariance + adjoint * prediction.covariance * adjoint.transpose();
    prediction.lidar_j_from_lidar_i = step * prediction.lidar_j_from_lidar_i;
  }
  return prediction;
}

// The path of least summed translational variance from i to j (Dijkstra),
// as edge indices; empty when none (or i == j).
std::vector<size_t> BestPath(const LidarBackbone& backbone,
                          const std::vector<std::vector<std::pair<size_t, int>>>& adjacent,
                          int station_i, int station_j, bool chain_only) {
  const size_t n = backbone.frame.size();
  std::vector<double> cost(n, std::numeric_limits<double>::infinity());
  std::vector<size_t> previous_edge(n, 0);  // the edge each station was reached by
  using Entry = std::pair<double, int>;
  std::priority_queue<Entry, std::vector<Entry>, std::greater<Entry>> queue;
  cost[static_cast<size_t>(station_i)] = 0;
  queue.push({0, station_i});
  while (!queue.empty()) {
    const auto [c, s] = queue.top();
    queue.pop();
    if (c > cost[static_cast<size_t>(s)]) continue;
    if (s == station_j) break;
    for (const auto& [e, other] : adjacent[static_cast<size_t>(s)]) {
      const BackboneEdge& edge = backbone.edges[e];
      if (chain_only && !edge.chain) continue;
      const double next = c + edge.covariance.topLeftCorner<3, 3>().trace();
      if (next < cost[static_cast<size_t>(other)]) {
        cost[static_cast<size_t>(other)] = next;
        previous_edge[static_cast<size_t>(other)] = e;
        queue.push({next, other});
      }
    }
  }
  if (!std::isfinite(cost[static_cast<size_t>(station_j)])) return {};
  std::vector<size_t> path;
  for (int s = station_j; s != station_i;) {
    const BackboneEdge& edge = backbone.edges[previous_edge[static_cast<size_t>(s)]];
    path.push_back(previous_edge[static_cast<size_t>(s)]);
    s = edge.station_i == s ? edge.station_j : edge.station_i;
  }
  std::reverse(path.begin(), path.end());
  return path;
}

// The squared Mahalanobis distance of a motion of station j from station i
// (lidar_j_from_lidar_i with its covariance) to what the chain's steps alone
// predict; nullopt where no chain path joins them.
// `through_ambiguous`, when not null, says whether the chain's path holds an
// ambiguous step (whose covariance makes the distance say nothing).
std::optional<double> SquaredDistanceToChain(
    const LidarBackbone& backbone,
    const std::vector<std::vector<std::pair<size_t, int>>>& chain_adjacent, int station_i,
    int station_j, const Rigid3d& lidar_j_from_lidar_i, const Matrix6d& covariance,
    bool* through_ambiguous = nullptr) {
  const std::vector<size_t> path = BestPath(backbone, chain_adjacent, station_i, station_j, true);
  if (path.empty()) return std::nullopt;
  if (through_ambiguous) {
    *through_ambiguous = std::any_of(path.begin(), path.end(),
                                     [&](size_t e) { return backbone.edges[e].ambiguous; });
  }
  const BackbonePrediction chain = Compose(backbone, station_i, path);
  const Vector6d error = Log(lidar_j_from_lidar_i * chain.lidar_j_from_lidar_i.Inverse());
  return SquaredMahalanobis(error, chain.covariance + covariance);
}

// Ambiguous: a restart stopped farther from the kept result than its own
// Hessian allows, with the backbone's resolution (max_sigma_m,
// max_sigma_deg) added to that covariance: optima closer together than the
// backbone resolves (GICP's convergence, millimetres) change no decision,
// and along a direction the Hessian does not constrain (a lone wall) the
// restarts may stop anywhere.
std::vector<Vector6d> AmbiguousOffsets(const ScanRegistration& r,
                                       const LidarBackboneOptions& options) {
  const double bound = ChiSquareQuantileEvenDof(6, 1 - options.false_rejection_rate);
  Vector6d resolution_variance;
  resolution_variance.head<3>().setConstant(options.max_sigma_m * options.max_sigma_m);
  resolution_variance.tail<3>().setConstant(std::pow(options.max_sigma_deg * M_PI / 180, 2));
  const Matrix6d information =
      (CovarianceFromInformation(r.information) + Matrix6d(resolution_variance.asDiagonal()))
          .inverse();
  std::vector<Vector6d> offsets;
  for (const Vector6d& d : r.restart_offsets) {
    if (!(d.dot(information * d) <= bound)) offsets.push_back(d);
  }
  return offsets;
}

bool Ambiguous(const ScanRegistration& r, const LidarBackboneOptions& options) {
  return !AmbiguousOffsets(r, options).empty();
}

// The direct edge of stations i < j from a registration of j's scan (target)
// with i's (source), its covariance scaled by the backbone's variance factor.
BackboneEdge DirectEdge(int station_i, int station_j, const ScanRegistration& registered,
                        double variance_factor) {
  BackboneEdge edge;
  edge.station_i = station_i;
  edge.station_j = station_j;
  edge.lidar_j_from_lidar_i = registered.target_from_source;
  edge.covariance = registered.covariance * variance_factor;
  edge.inlier_fraction = registered.inlier_fraction;
  return edge;
}

// Whether a guess with this covariance is within the restarts' reach: a
// standard deviation of at most translation_m and rotation_deg in every
// direction.
bool WithinReach(const Matrix6d& covariance, const RegistrationRestarts& restarts) {
  const double reach_rad = restarts.rotation_deg * M_PI / 180;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> translation(
      covariance.topLeftCorner<3, 3>()),
      rotation(covariance.bottomRightCorner<3, 3>());
  return translation.eigenvalues().maxCoeff() <= restarts.translation_m * restarts.translation_m &&
         rotation.eigenvalues().maxCoeff() <= reach_rad * reach_rad;
}

}  // namespace

Matrix6d LidarFromRigCovariance(const Rigid3d& lidar_from_rig,
                                const Matrix6d& rotation_translation_covariance) {
  // rho = dt - w x t = dt + [t]x w.
  Matrix6d to_twist = Matrix6d::Zero();
  to_twist.topLeftCorner<3, 3>() = CrossProductMatrix(lidar_from_rig.translation);
  to_twist.topRightCorner<3, 3>() = Eigen::Matrix3d::Identity();
  to_twist.bottomLeftCorner<3, 3>() = Eigen::Matrix3d::Identity();
  return to_twist * rotation_translation_covariance * to_twist.transpose();
}

Matrix6d LidarFromRigCovariance(const Rigid3d& lidar_from_rig, double sigma_rotation_deg,
                                double sigma_translation_m) {
  Vector6d variances;
  const double rad = sigma_rotation_deg * M_PI / 180;
  variances << rad * rad, rad * rad, rad * rad, sigma_translation_m * sigma_translation_m,
      sigma_translation_m * sigma_translation_m, sigma_translation_m * sigma_translation_m;
  return LidarFromRigCovariance(lidar_from_rig, Matrix6d(variances.asDiagonal()));
}

bool LidarBackboneOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = "LiDAR backbone " + message;
    return false;
  };
  if (!registration.Check(error) || !restarts.Check(error)) return false;
  if (!(false_rejection_rate > 0 && false_rejection_rate < 1)) {
    return fail("false_rejection_rate must be in (0, 1), got " + Num(false_rejection_rate));
  }
  if (!(max_sigma_m > 0 && std::isfinite(max_sigma_m))) {
    return fail("max_sigma_m must be positive and finite, got " + Num(max_sigma_m));
  }
  if (!(max_sigma_deg > 0 && max_sigma_deg <= 180)) {
    return fail("max_sigma_deg must be in (0, 180], got " + Num(max_sigma_deg));
  }
  if (!lidar_from_rig_covariance.allFinite()) return fail("lidar_from_rig_covariance must be finite");
  return true;
}

double ChiSquareQuantileEvenDof(int degrees_of_freedom, double probability) {
  if (degrees_of_freedom < 2 || degrees_of_freedom % 2 != 0 || !(probability > 0) ||
      !(probability < 1)) {
    throw std::invalid_argument("ChiSquareQuantileEvenDof: an even number of degrees of freedom "
                                "and a probability in (0, 1)");
  }
  // P(X <= x) = 1 - exp(-x/2) sum_{k < dof/2} (x/2)^k / k!.
  auto cdf = [degrees_of_freedom](double x) {
    double term = 1, sum = 1;
    for (int k = 1; k < degrees_of_freedom / 2; ++k) {
      term *= (x / 2) / k;
      sum += term;
    }
    return 1 - std::exp(-x / 2) * sum;
  };
  double lo = 0, hi = 1;
  while (cdf(hi) < probability) hi *= 2;
  for (int iteration = 0; iteration < 200; ++iteration) {
    const double mid = (lo + hi) / 2;
    (cdf(mid) < probability ? lo : hi) = mid;
  }
  return (lo + hi) / 2;
}

LidarBackbone BuildLidarBackbone(const std::vector<std::vector<Eigen::Vector3d>>& scans,
                                 const std::vector<std::string>& names,
                                 const std::vector<std::pair<int, int>>& pairs,
                                 const LidarBackboneOptions& options, std::ostream* log) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  const size_t n = scans.size();
  if (names.size() != n) throw std::invalid_argument("BuildLidarBackbone: a name per scan");
  for (const auto& [i, j] : pairs) {
    if (i < 0 || j < 0 || static_cast<size_t>(std::max(i, j)) >= n || i == j) {
      throw std::invalid_argument("BuildLidarBackbone: station pair (" + std::to_string(i) + ", " +
                                  std::to_string(j) + ") outside the " + std::to_string(n) +
                                  " stations");
    }
  }
  const double bound = ChiSquareQuantileEvenDof(6, 1 - options.false_rejection_rate);
  LidarBackbone backbone;
  backbone.frame.assign(n, -1);
  backbone.lidar_from_world.assign(n, std::nullopt);

  // Each scan thinned, searched and its GICP covariances computed once, for
  // every registration it is in.
  std::vector<PreparedScan> prepared(n);
  ParallelFor(n, options.num_threads, [&](size_t s) {
    if (!scans[s].empty()) prepared[s] = PrepareScanForRegistration(scans[s], options.registration);
  });

  // 1. The chain, in name order.
  std::optional<size_t> previous;
  Rigid3d previous_motion;  // lidar_previous_from_lidar_current of the last step
  int num_frames = 0;
  for (size_t s = 0; s < n; ++s) {
    if (scans[s].empty()) {
      backbone.warnings.push_back("station " + names[s] + ": no usable scan");
      continue;
    }
    if (previous) {
      // target = the previous scan: target_from_source = previous_from_current.
      const ScanRegistration registered =
          RegisterScansWithRestarts(prepared[*previous], prepared[s], previous_motion,
                                    options.registration, options.restarts, options.num_threads);
      if (registered.success) {
        BackboneEdge edge;
        edge.station_i = static_cast<int>(s);
        edge.station_j = static_cast<int>(*previous);
        edge.lidar_j_from_lidar_i = registered.target_from_source;
        // Along each offset to another optimum, nothing is known.
        edge.covariance = registered.covariance;
        for (const Vector6d& d : AmbiguousOffsets(registered, options)) {
          edge.ambiguous = true;
          edge.covariance += kUnconstrainedVariance * d * d.transpose() / d.squaredNorm();
        }
        edge.inlier_fraction = registered.inlier_fraction;
        edge.chain = true;
        backbone.edges.push_back(edge);
        backbone.lidar_from_world[s] =
            registered.target_from_source.Inverse() * *backbone.lidar_from_world[*previous];
        backbone.frame[s] = backbone.frame[*previous];
        previous_motion = registered.target_from_source;
        previous = s;
        continue;
      }
      backbone.warnings.push_back("station " + names[s] + ": its scan does not register onto "
                                  "station " + names[*previous] + " (" + registered.failure +
                                  "); the LiDAR backbone starts a new frame at it");
    }
    backbone.lidar_from_world[s] = Rigid3d();
    backbone.frame[s] = num_frames++;
    previous_motion = Rigid3d();
    previous = s;
  }
  const size_t num_chain = backbone.edges.size();

  // 2. The direct registrations, from the chain's prediction.
  std::set<std::pair<int, int>> chain_steps;
  for (const BackboneEdge& edge : backbone.edges) {
    chain_steps.insert({std::min(edge.station_i, edge.station_j),
                        std::max(edge.station_i, edge.station_j)});
  }
  std::vector<std::pair<int, int>> direct;
  for (const auto& [a, b] : pairs) {
    const int i = std::min(a, b), j = std::max(a, b);
    const int fi = backbone.frame[static_cast<size_t>(i)], fj = backbone.frame[static_cast<size_t>(j)];
    if (fi < 0 || fi != fj || chain_steps.count({i, j}) != 0) continue;
    if (std::find(direct.begin(), direct.end(), std::make_pair(i, j)) != direct.end()) continue;
    direct.push_back({i, j});
  }
  // A pair whose guess the chain knows only beyond the restarts' reach (a
  // standard deviation above translation_m or rotation_deg in some
  // direction: a step along a lone wall, an ambiguous one) is not
  // registered: from such a guess GICP stops wherever the guess happens to
  // be, and along a repeating facade that is a wrong panel with a sharp
  // Hessian, which no restart questions and no closure through the free
  // chain contradicts.
  const auto chain_adjacent = Adjacency(backbone);
  std::vector<ScanRegistration> registered(direct.size());
  std::vector<bool> within_reach(direct.size(), false);
  ParallelFor(direct.size(), options.num_threads, [&](size_t d) {
    const int i = direct[d].first, j = direct[d].second;
    const BackbonePrediction chain =
        Compose(backbone, i, BestPath(backbone, chain_adjacent, i, j, true));
    if (!WithinReach(chain.covariance, options.restarts)) return;
    within_reach[d] = true;
    const Rigid3d guess = *backbone.lidar_from_world[static_cast<size_t>(j)] *
                          backbone.lidar_from_world[static_cast<size_t>(i)]->Inverse();
    registered[d] =
        RegisterScansWithRestarts(prepared[static_cast<size_t>(j)], prepared[static_cast<size_t>(i)],
                                  guess, options.registration, options.restarts,
                                  /*num_threads=*/1);
  });

  // 3. The closures against the chain, the variance factor, the edges kept.
  std::vector<double> closures_sq(direct.size(), std::numeric_limits<double>::quiet_NaN());
  std::vector<double> finite;  // the closures that measure the registrations
  std::vector<bool> usable(direct.size(), false);  // registered, within reach, not ambiguous
  for (size_t d = 0; d < direct.size(); ++d) {
    if (!within_reach[d]) {
      ++backbone.num_direct_beyond_reach;
      backbone.pairs_beyond_reach.push_back(direct[d]);
      continue;
    }
    if (!registered[d].success) {
      ++backbone.num_direct_failed;
      continue;
    }
    if (Ambiguous(registered[d], options)) {
      ++backbone.num_direct_ambiguous;
      continue;
    }
    usable[d] = true;
    // One frame is one chain: a path always joins the pair.
    bool through_ambiguous = false;
    closures_sq[d] = SquaredDistanceToChain(backbone, chain_adjacent, direct[d].first,
                                            direct[d].second, registered[d].target_from_source,
                                            registered[d].covariance, &through_ambiguous)
                         .value_or(std::numeric_limits<double>::quiet_NaN());
    // A closure through an ambiguous step measures nothing of the others.
    if (std::isfinite(closures_sq[d]) && !through_ambiguous) finite.push_back(closures_sq[d]);
  }
  backbone.num_closures = finite.size();
  if (!finite.empty()) {
    std::nth_element(finite.begin(), finite.begin() + finite.size() / 2, finite.end());
    backbone.variance_factor = std::max(1.0, finite[finite.size() / 2] / kChiSquare6Median);
  }
  for (BackboneEdge& edge : backbone.edges) edge.covariance *= backbone.variance_factor;
  for (size_t d = 0; d < direct.size(); ++d) {
    if (!usable[d]) continue;
    if (!(closures_sq[d] / backbone.variance_factor <= bound)) {
      ++backbone.num_direct_contradicted;
      continue;
    }
    backbone.edges.push_back(
        DirectEdge(direct[d].first, direct[d].second, registered[d], backbone.variance_factor));
  }
  backbone.scans = std::move(prepared);
  if (log) {
    size_t placed = 0, ambiguous_steps = 0;
    for (const auto& pose : backbone.lidar_from_world) placed += pose ? 1 : 0;
    for (const BackboneEdge& edge : backbone.edges) ambiguous_steps += edge.ambiguous ? 1 : 0;
    *log << "LiDAR backbone: " << placed << " of " << n << " stations in " << num_frames
         << " frame(s), " << num_chain << " chain steps (" << ambiguous_steps
         << " ambiguous), " << backbone.edges.size() - num_chain << " of " << direct.size()
         << " direct registrations kept (" << backbone.num_direct_beyond_reach
         << " beyond the chain's reach, " << backbone.num_direct_failed
         << " did not register, " << backbone.num_direct_ambiguous << " ambiguous, "
         << backbone.num_direct_contradicted
         << " contradicted by the chain); variance factor " << Num(backbone.variance_factor)
         << " from " << backbone.num_closures << " closures\n";
  }
  return backbone;
}

BackbonePrediction PredictMotion(const LidarBackbone& backbone, int station_i, int station_j) {
  const int n = static_cast<int>(backbone.frame.size());
  if (station_i < 0 || station_j < 0 || station_i >= n || station_j >= n) {
    throw std::invalid_argument("PredictMotion: station index outside the backbone");
  }
  const int fi = backbone.frame[static_cast<size_t>(station_i)];
  if (fi < 0 || fi != backbone.frame[static_cast<size_t>(station_j)]) return {};
  if (station_i == station_j) return Compose(backbone, station_i, {});
  const std::vector<size_t> path =
      BestPath(backbone, Adjacency(backbone), station_i, station_j, false);
  if (path.empty()) return {};
  return Compose(backbone, station_i, path);
}

BackbonePrediction PredictImageMotion(const LidarBackbone& sharpened,
                                      const LidarBackbone& scans_only, int own_step,
                                      int station_i, int station_j) {
  if (own_step < 0) return PredictMotion(sharpened, station_i, station_j);
  const size_t e = static_cast<size_t>(own_step);
  if (e >= sharpened.edges.size() || e >= scans_only.edges.size() ||
      !sharpened.edges[e].chain || !scans_only.edges[e].chain) {
    throw std::invalid_argument("PredictImageMotion: edge " + std::to_string(own_step) +
                                " is not a chain step of both backbones");
  }
  LidarBackbone without_own = sharpened;
  without_own.edges[e] = scans_only.edges[e];
  return PredictMotion(without_own, station_i, station_j);
}

std::pair<Rigid3d, Matrix6d> ImageMotionInLidarFrame(const Rigid3d& left_j_from_left_i,
                                                     const Matrix6d& motion_covariance,
                                                     const Rigid3d& lidar_from_rig,
                                                     const Matrix6d& lidar_from_rig_covariance) {
  const Rigid3d lidar_j_from_lidar_i =
      lidar_from_rig * left_j_from_left_i * lidar_from_rig.Inverse();
  // L M L^-1: M's perturbation by Ad_L, L's (Exp(e) L) by (I - Ad_{L M L^-1}) e.
  const Matrix6d adjoint = Adjoint(lidar_from_rig);
  const Matrix6d through_extrinsic = Matrix6d::Identity() - Adjoint(lidar_j_from_lidar_i);
  return {lidar_j_from_lidar_i,
          adjoint * motion_covariance * adjoint.transpose() +
              through_extrinsic * lidar_from_rig_covariance * through_extrinsic.transpose()};
}

namespace {

// Each chain step with the image motion of its own station pair (the first
// motion naming the pair either way, with a finite covariance): (edge,
// motion).
std::vector<std::pair<size_t, size_t>> StepsWithImageMotions(
    const LidarBackbone& backbone, const std::vector<ImageMotion>& motions) {
  std::vector<std::pair<size_t, size_t>> matched;
  std::vector<bool> taken(backbone.edges.size(), false);
  for (size_t m = 0; m < motions.size(); ++m) {
    const ImageMotion& motion = motions[m];
    if (!motion.covariance.allFinite()) continue;
    for (size_t e = 0; e < backbone.edges.size(); ++e) {
      const BackboneEdge& edge = backbone.edges[e];
      if (!edge.chain || taken[e]) continue;
      if ((edge.station_i == motion.station_i && edge.station_j == motion.station_j) ||
          (edge.station_i == motion.station_j && edge.station_j == motion.station_i)) {
        taken[e] = true;
        matched.push_back({e, m});
        break;
      }
    }
  }
  return matched;
}

// The image motion of a chain step's pair in the step's frame and direction,
// its covariance scaled by `image_variance_factor`.
std::pair<Rigid3d, Matrix6d> ImageMotionOfStep(const BackboneEdge& edge, const ImageMotion& motion,
                                               const Rigid3d& lidar_from_rig,
                                               const LidarBackboneOptions& options,
                                               double image_variance_factor) {
  auto measured = ImageMotionInLidarFrame(motion.left_j_from_left_i,
                                          image_variance_factor * motion.covariance,
                                          lidar_from_rig, options.lidar_from_rig_covariance);
  if (edge.station_i != motion.station_i) measured = Inverted(measured.first, measured.second);
  return measured;
}

}  // namespace

size_t RegisterPairsBeyondReach(LidarBackbone* backbone, const LidarBackbone& sharpened,
                                const std::vector<std::pair<int, int>>& wanted,
                                const LidarBackboneOptions& options) {
  std::set<std::pair<int, int>> wanted_pairs;
  for (const auto& [a, b] : wanted) wanted_pairs.insert({std::min(a, b), std::max(a, b)});
  std::vector<std::pair<int, int>> tried, left;
  for (const auto& pair : backbone->pairs_beyond_reach) {
    (wanted_pairs.count(pair) != 0 ? tried : left).push_back(pair);
  }
  if (tried.empty()) return 0;
  const auto sharpened_chain = Adjacency(sharpened);
  std::vector<std::optional<ScanRegistration>> registered(tried.size());
  ParallelFor(tried.size(), options.num_threads, [&](size_t d) {
    const auto [i, j] = tried[d];
    const std::vector<size_t> path = BestPath(sharpened, sharpened_chain, i, j, true);
    if (path.empty()) return;
    const BackbonePrediction chain = Compose(sharpened, i, path);
    if (!WithinReach(chain.covariance, options.restarts)) return;
    const PreparedScan& scan_i = backbone->scans[static_cast<size_t>(i)];
    const PreparedScan& scan_j = backbone->scans[static_cast<size_t>(j)];
    if (!scan_i.data || !scan_j.data) return;
    registered[d] = RegisterScansWithRestarts(scan_j, scan_i, chain.lidar_j_from_lidar_i,
                                              options.registration, options.restarts,
                                              /*num_threads=*/1);
  });
  size_t joined = 0;
  for (size_t d = 0; d < tried.size(); ++d) {
    if (!registered[d] || !registered[d]->success || Ambiguous(*registered[d], options)) continue;
    backbone->edges.push_back(DirectEdge(tried[d].first, tried[d].second, *registered[d],
                                         backbone->variance_factor));
    ++joined;
  }
  backbone->pairs_beyond_reach = std::move(left);
  backbone->num_direct_from_image_odometry += joined;
  return joined;
}

double ImageMotionVarianceFactor(const LidarBackbone& backbone,
                                 const std::vector<ImageMotion>& motions,
                                 const Rigid3d& lidar_from_rig,
                                 const LidarBackboneOptions& options) {
  const std::vector<std::pair<size_t, size_t>> matched = StepsWithImageMotions(backbone, motions);
  if (matched.empty()) return 1;
  auto median_sq = [&](double factor) {
    std::vector<double> sq;
    for (const auto& [e, m] : matched) {
      const BackboneEdge& edge = backbone.edges[e];
      const auto [image, covariance] =
          ImageMotionOfStep(edge, motions[m], lidar_from_rig, options, factor);
      sq.push_back(SquaredMahalanobis(Log(image * edge.lidar_j_from_lidar_i.Inverse()),
                                      edge.covariance + covariance));
    }
    std::nth_element(sq.begin(), sq.begin() + sq.size() / 2, sq.end());
    return sq[sq.size() / 2];
  };
  if (!(median_sq(1) > kChiSquare6Median)) return 1;
  // The squared distances fall as the factor grows; bisection on its log
  // between 1 and 1e12 (a millimetre claimed, a kilometre held).
  double lo = 0, hi = 12 * std::log(10.0);
  for (int iteration = 0; iteration < 60; ++iteration) {
    const double mid = (lo + hi) / 2;
    (median_sq(std::exp(mid)) > kChiSquare6Median ? lo : hi) = mid;
  }
  return std::exp(hi);
}

std::vector<int> SharpenChainWithImageMotions(LidarBackbone* backbone,
                                              const std::vector<ImageMotion>& motions,
                                              const Rigid3d& lidar_from_rig,
                                              const LidarBackboneOptions& options) {
  const double bound = ChiSquareQuantileEvenDof(6, 1 - options.false_rejection_rate);
  std::vector<int> sharpened(motions.size(), -1);
  for (const auto& [e, m] : StepsWithImageMotions(*backbone, motions)) {
    BackboneEdge& edge = backbone->edges[e];
    // The step as its own prediction: a motion it contradicts stays out.
    const auto [image, image_covariance] =
        ImageMotionOfStep(edge, motions[m], lidar_from_rig, options, 1);
    const Vector6d difference = Log(image * edge.lidar_j_from_lidar_i.Inverse());
    if (!(SquaredMahalanobis(difference, edge.covariance + image_covariance) <= bound)) continue;
    // Two independent measurements of one motion, combined by their
    // information about the step's own estimate.
    const Matrix6d scan_information = Symmetric(edge.covariance).inverse();
    const Matrix6d image_information = Symmetric(image_covariance).inverse();
    const Matrix6d covariance = Symmetric((scan_information + image_information).inverse());
    edge.lidar_j_from_lidar_i =
        Exp(covariance * image_information * difference) * edge.lidar_j_from_lidar_i;
    edge.covariance = covariance;
    edge.image_motion = static_cast<int>(m);
    sharpened[m] = static_cast<int>(e);
  }
  // The direct edges against the sharpened chain: where the chain's steps
  // were free, a wrong direct registration (a corner of a box building laid
  // on another) passed the closure test; now the chain says where it is.
  const auto chain_adjacent = Adjacency(*backbone);
  std::vector<BackboneEdge> kept;
  for (const BackboneEdge& edge : backbone->edges) {
    const std::optional<double> closure_sq =
        edge.chain ? std::nullopt
                   : SquaredDistanceToChain(*backbone, chain_adjacent, edge.station_i,
                                            edge.station_j, edge.lidar_j_from_lidar_i,
                                            edge.covariance);
    if (closure_sq && !(*closure_sq <= bound)) {
      ++backbone->num_direct_contradicted;
      continue;
    }
    kept.push_back(edge);
  }
  backbone->edges = std::move(kept);
  return sharpened;
}

BackboneTest TestMotionAgainstBackbone(const BackbonePrediction& prediction,
                                       const Rigid3d& left_j_from_left_i,
                                       const Matrix6d& motion_covariance,
                                       const Rigid3d& lidar_from_rig,
                                       const LidarBackboneOptions& options) {
  BackboneTest test;
  if (!prediction.has_path || !motion_covariance.allFinite()) return test;
  test.tested = true;
  const auto [lidar_j_from_lidar_i, image_covariance] = ImageMotionInLidarFrame(
      left_j_from_left_i, motion_covariance, lidar_from_rig, options.lidar_from_rig_covariance);
  const Matrix6d covariance = prediction.covariance + image_covariance;
  test.mahalanobis_sq =
      SquaredMahalanobis(Log(lidar_j_from_lidar_i * prediction.lidar_j_from_lidar_i.Inverse()),
                         covariance);
  test.bound = ChiSquareQuantileEvenDof(6, 1 - options.false_rejection_rate);
  test.contradicts = !(test.mahalanobis_sq <= test.bound);
  // The test's widest directions (the prediction's and the motion's
  // covariance), translation and rotation apart: a motion known only to a
  // metre passes a prediction of a centimetre as easily as the truth.
  const double max_sigma_rad = options.max_sigma_deg * M_PI / 180;
  for (const bool rotation : {false, true}) {
    const Eigen::Matrix3d block = covariance.block<3, 3>(rotation ? 3 : 0, rotation ? 3 : 0);
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(0.5 * (block + block.transpose()));
    const double sigma = std::sqrt(std::max(0.0, eigen.eigenvalues()(2)));
    if (sigma <= (rotation ? max_sigma_rad : options.max_sigma_m)) continue;
    const Eigen::Vector3d axis = eigen.eigenvectors().col(2);
    if (!test.unconstrained.empty()) test.unconstrained += "; ";
    test.unconstrained += std::string(rotation ? "rotation about (" : "translation along (") +
                          Num(axis.x(), "%.2f") + " " + Num(axis.y(), "%.2f") + " " +
                          Num(axis.z(), "%.2f") + ") of lidar_j: sigma " +
                          (rotation ? Num(sigma * 180 / M_PI) + " deg" : Num(sigma) + " m");
  }
  test.confirms = !test.contradicts && test.unconstrained.empty();
  return test;
}

}  // namespace colmap_lidar
