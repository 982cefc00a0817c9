#include "sfm/global_poses.h"

#include <algorithm>
#include <map>
#include <numeric>
#include <queue>
#include <stdexcept>

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include "base/parallel.h"
#include "base/union_find.h"

namespace colmap_lidar {

bool PoseGraphOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(rotation_weight > 0) || !(translation_weight > 0)) {
    return fail("pose graph rotation_weight and translation_weight must be positive");
  }
  if (!(huber_scale >= 0)) return fail("pose graph huber_scale must not be negative");
  if (max_num_iterations < 0) return fail("pose graph max_num_iterations must not be negative");
  if (!(max_tree_disagreement_deg > 0) || !(max_tree_disagreement_m > 0)) {
    return fail("pose graph max_tree_disagreement_deg and _m must be positive");
  }
  return true;
}

namespace {

void CheckEdges(int num_stations, const std::vector<PoseGraphEdge>& edges) {
  for (size_t e = 0; e < edges.size(); ++e) {
    const PoseGraphEdge& edge = edges[e];
    const std::string name = "pose graph edge " + std::to_string(e);
    if (edge.station_i < 0 || edge.station_j < 0 || edge.station_i >= num_stations ||
        edge.station_j >= num_stations) {
      throw std::invalid_argument(name + " has a station outside 0.." +
                                  std::to_string(num_stations - 1));
    }
    if (edge.station_i == edge.station_j) {
      throw std::invalid_argument(name + " joins station " + std::to_string(edge.station_i) +
                                  " to itself");
    }
    if (!(edge.weight > 0)) throw std::invalid_argument(name + " has a weight <= 0");
  }
}

// The residual of one motion: w * Log(measured^-1 * estimated), with
// estimated = j_from_world * (i_from_world)^-1, as [rho; omega] (the SE(3)
// logarithm, translation part first). Parameters: quaternions (Eigen order
// x, y, z, w) and translations of rig_i_from_world and rig_j_from_world.
struct RelativePoseLogError {
  RelativePoseLogError(const Rigid3d& measured_j_from_i, double rotation_weight,
                       double translation_weight)
      : measured_i_from_j(measured_j_from_i.Inverse()),
        rotation_weight(rotation_weight),
        translation_weight(translation_weight) {}

  template <typename T>
  bool operator()(const T* q_i, const T* t_i, const T* q_j, const T* t_j, T* residual) const {
    using Quaternion = Eigen::Quaternion<T>;
    using Vector3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Quaternion> rot_i(q_i), rot_j(q_j);
    const Eigen::Map<const Vector3> trans_i(t_i), trans_j(t_j);
    // estimated j_from_i = j_from_world * world_from_i.
    const Quaternion rot_i_inv = rot_i.conjugate();
    const Quaternion est_rot = rot_j * rot_i_inv;
    const Vector3 est_trans = trans_j - est_rot * trans_i;
    // error = measured_i_from_j * estimated_j_from_i (identity when they agree).
    const Quaternion meas_rot = measured_i_from_j.rotation.cast<T>();
    const Quaternion err_rot = meas_rot * est_rot;
    const Vector3 err_trans = meas_rot * est_trans + measured_i_from_j.translation.cast<T>();
    // SE(3) log: omega from the quaternion, rho = V(omega)^-1 t.
    const T quaternion[4] = {err_rot.w(), err_rot.x(), err_rot.y(), err_rot.z()};
    T omega_array[3];
    ceres::QuaternionToAngleAxis(quaternion, omega_array);
    const Vector3 omega(omega_array[0], omega_array[1], omega_array[2]);
    const T theta_sq = omega.squaredNorm();
    const Vector3 w_cross_t = omega.cross(err_trans);
    const Vector3 w_cross_w_cross_t = omega.cross(w_cross_t);
    T coefficient;
    if (theta_sq > T(1e-10)) {
      const T theta = ceres::sqrt(theta_sq);
      coefficient = (T(1) - theta * ceres::sin(theta) / (T(2) * (T(1) - ceres::cos(theta)))) /
                    theta_sq;
    } else {
      coefficient = T(1.0 / 12.0) + theta_sq / T(720);
    }
    const Vector3 rho = err_trans - T(0.5) * w_cross_t + coefficient * w_cross_w_cross_t;
    for (int k = 0; k < 3; ++k) {
      residual[k] = T(translation_weight) * rho[k];
      residual[3 + k] = T(rotation_weight) * omega[k];
    }
    return true;
  }

  static ceres::CostFunction* Create(const Rigid3d& measured_j_from_i, double rotation_weight,
                                     double translation_weight) {
    return new ceres::AutoDiffCostFunction<RelativePoseLogError, 6, 4, 3, 4, 3>(
        new RelativePoseLogError(measured_j_from_i, rotation_weight, translation_weight));
  }

  Rigid3d measured_i_from_j;
  double rotation_weight;
  double translation_weight;
};

}  // namespace

std::vector<std::vector<int>> ConnectedComponents(int num_stations,
                                                  const std::vector<PoseGraphEdge>& edges) {
  CheckEdges(num_stations, edges);
  UnionFind sets(static_cast<size_t>(num_stations));
  std::vector<bool> has_edge(static_cast<size_t>(num_stations), false);
  for (const PoseGraphEdge& e : edges) {
    sets.Union(static_cast<size_t>(e.station_i), static_cast<size_t>(e.station_j));
    has_edge[static_cast<size_t>(e.station_i)] = has_edge[static_cast<size_t>(e.station_j)] = true;
  }
  std::map<int, std::vector<int>> by_root;
  for (int s = 0; s < num_stations; ++s) {
    if (has_edge[static_cast<size_t>(s)]) by_root[static_cast<int>(sets.Find(static_cast<size_t>(s)))].push_back(s);
  }
  std::vector<std::vector<int>> components;
  for (auto& [root, stations] : by_root) components.push_back(std::move(stations));
  std::stable_sort(components.begin(), components.end(),
                   [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return components;
}

std::vector<size_t> MaximumSpanningForest(int num_stations,
                                          const std::vector<PoseGraphEdge>& edges) {
  CheckEdges(num_stations, edges);
  std::vector<size_t> order(edges.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return edges[a].weight > edges[b].weight; });
  UnionFind sets(static_cast<size_t>(num_stations));
  std::vector<size_t> chosen;
  for (size_t e : order) {
    if (sets.Union(static_cast<size_t>(edges[e].station_i),
                   static_cast<size_t>(edges[e].station_j))) {
      chosen.push_back(e);
    }
  }
  return chosen;
}

std::vector<PoseGraphComponent> EstimateGlobalPoses(int num_stations,
                                                    const std::vector<PoseGraphEdge>& edges,
                                                    const PoseGraphOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  const std::vector<std::vector<int>> components = ConnectedComponents(num_stations, edges);
  const std::vector<size_t> forest = MaximumSpanningForest(num_stations, edges);
  std::vector<int> component_of(static_cast<size_t>(num_stations), -1);
  for (size_t c = 0; c < components.size(); ++c) {
    for (int s : components[c]) component_of[static_cast<size_t>(s)] = static_cast<int>(c);
  }
  std::vector<PoseGraphComponent> results(components.size());
  std::vector<double> station_weight(static_cast<size_t>(num_stations), 0);
  for (size_t e = 0; e < edges.size(); ++e) {
    const PoseGraphEdge& edge = edges[e];
    results[static_cast<size_t>(component_of[static_cast<size_t>(edge.station_i)])].edges.push_back(e);
    station_weight[static_cast<size_t>(edge.station_i)] += edge.weight;
    station_weight[static_cast<size_t>(edge.station_j)] += edge.weight;
  }
  for (size_t e : forest) {
    results[static_cast<size_t>(component_of[static_cast<size_t>(edges[e].station_i)])]
        .tree_edges.push_back(e);
  }
  for (size_t c = 0; c < components.size(); ++c) {
    PoseGraphComponent& result = results[c];
    result.stations = components[c];
    result.rig_from_world.assign(static_cast<size_t>(num_stations), Rigid3d());
    result.root = result.stations.front();
    for (int s : result.stations) {
      if (station_weight[static_cast<size_t>(s)] >
          station_weight[static_cast<size_t>(result.root)]) {
        result.root = s;
      }
    }
    // Chain the tree's motions outwards from the root (breadth first).
    std::map<int, std::vector<size_t>> tree_adjacency;
    for (size_t e : result.tree_edges) {
      tree_adjacency[edges[e].station_i].push_back(e);
      tree_adjacency[edges[e].station_j].push_back(e);
    }
    std::vector<bool> placed(static_cast<size_t>(num_stations), false);
    placed[static_cast<size_t>(result.root)] = true;
    std::queue<int> frontier;
    frontier.push(result.root);
    while (!frontier.empty()) {
      const int s = frontier.front();
      frontier.pop();
      for (size_t e : tree_adjacency[s]) {
        const PoseGraphEdge& edge = edges[e];
        const int other = edge.station_i == s ? edge.station_j : edge.station_i;
        if (placed[static_cast<size_t>(other)]) continue;
        const Rigid3d& s_from_world = result.rig_from_world[static_cast<size_t>(s)];
        result.rig_from_world[static_cast<size_t>(other)] =
            edge.station_i == s ? edge.j_from_i * s_from_world
                                : edge.j_from_i.Inverse() * s_from_world;
        placed[static_cast<size_t>(other)] = true;
        frontier.push(other);
      }
    }
    // Edges that disagree grossly with the tree's poses are left out: a
    // wrong motion the validation kept (repeated signs along a corridor
    // shift a station by metres) would otherwise pull the optimisation, and
    // the SE(3) logarithm of a large disagreement can be lowered by turning
    // stations half around.
    std::vector<size_t> consistent;
    for (size_t e : result.edges) {
      const PoseGraphEdge& edge = edges[e];
      const Rigid3d estimated = result.rig_from_world[static_cast<size_t>(edge.station_j)] *
                                result.rig_from_world[static_cast<size_t>(edge.station_i)].Inverse();
      const Rigid3d disagreement = edge.j_from_i.Inverse() * estimated;
      const double angle_deg = RotationAngleDeg(disagreement.rotation);
      const bool in_tree = std::find(result.tree_edges.begin(), result.tree_edges.end(), e) !=
                           result.tree_edges.end();
      if (in_tree || (angle_deg <= options.max_tree_disagreement_deg &&
                      disagreement.translation.norm() <= options.max_tree_disagreement_m)) {
        consistent.push_back(e);
      } else {
        result.inconsistent_edges.push_back(e);
      }
    }
    result.edges = consistent;
    // Pose graph over the consistent edges of the component, the root held
    // fixed.
    ceres::Problem problem;
    ceres::LossFunction* loss =
        options.huber_scale > 0 ? new ceres::HuberLoss(options.huber_scale) : nullptr;
    for (size_t e : result.edges) {
      const PoseGraphEdge& edge = edges[e];
      Rigid3d& pose_i = result.rig_from_world[static_cast<size_t>(edge.station_i)];
      Rigid3d& pose_j = result.rig_from_world[static_cast<size_t>(edge.station_j)];
      problem.AddResidualBlock(
          RelativePoseLogError::Create(edge.j_from_i, options.rotation_weight,
                                       options.translation_weight),
          loss, pose_i.rotation.coeffs().data(), pose_i.translation.data(),
          pose_j.rotation.coeffs().data(), pose_j.translation.data());
    }
    for (int s : result.stations) {
      problem.SetManifold(result.rig_from_world[static_cast<size_t>(s)].rotation.coeffs().data(),
                          new ceres::EigenQuaternionManifold());
    }
    Rigid3d& root_pose = result.rig_from_world[static_cast<size_t>(result.root)];
    problem.SetParameterBlockConstant(root_pose.rotation.coeffs().data());
    problem.SetParameterBlockConstant(root_pose.translation.data());
    ceres::Solver::Options solver_options;
    solver_options.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
    solver_options.max_num_iterations = options.max_num_iterations;
    solver_options.num_threads = EffectiveNumThreads(options.num_threads);
    solver_options.function_tolerance = 1e-10;
    solver_options.gradient_tolerance = 1e-12;
    solver_options.parameter_tolerance = 1e-10;
    ceres::Solver::Summary summary;
    ceres::Solve(solver_options, &problem, &summary);
    result.initial_cost = summary.initial_cost;
    result.final_cost = summary.final_cost;
    result.num_iterations = static_cast<int>(summary.iterations.size());
    for (int s : result.stations) {
      result.rig_from_world[static_cast<size_t>(s)].rotation.normalize();
    }
  }
  return results;
}

}  // namespace colmap_lidar
