#include "stereo_rig/cycle_check.h"

#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>

namespace colmap_lidar {

bool CycleCheckOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(max_rotation_deg > 0 && max_rotation_deg <= 180)) {
    return fail("cycle check max_rotation_deg must be in (0, 180]");
  }
  if (!(max_translation_m > 0)) return fail("cycle check max_translation_m must be positive");
  if (!(min_success_rate >= 0 && min_success_rate <= 1)) {
    return fail("cycle check min_success_rate must be in [0, 1]");
  }
  return true;
}

std::vector<EdgeCycleResult> CheckTripletCycles(const std::vector<MotionEdge>& edges,
                                                const CycleCheckOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  // Undirected adjacency; the motion of an edge in either direction.
  std::map<std::pair<int, int>, size_t> edge_index;  // (min, max) -> first edge
  std::map<int, std::set<int>> neighbours;
  for (size_t e = 0; e < edges.size(); ++e) {
    const MotionEdge& edge = edges[e];
    if (edge.station_i == edge.station_j) {
      throw std::invalid_argument("a motion edge joins station " +
                                  std::to_string(edge.station_i) + " to itself");
    }
    const auto key = std::minmax(edge.station_i, edge.station_j);
    if (edge_index.emplace(key, e).second) {
      neighbours[edge.station_i].insert(edge.station_j);
      neighbours[edge.station_j].insert(edge.station_i);
    }
  }
  auto motion = [&](int from, int to) {  // to_from_from
    const MotionEdge& edge = edges[edge_index.at(std::minmax(from, to))];
    return edge.station_i == from ? edge.j_from_i : edge.j_from_i.Inverse();
  };
  std::vector<EdgeCycleResult> results(edges.size());
  auto record = [&](int a, int b, bool passed) {
    EdgeCycleResult& r = results[edge_index.at(std::minmax(a, b))];
    ++r.num_checks;
    r.num_passed += passed ? 1 : 0;
  };
  // Each triplet i < j < k once.
  for (const auto& [key, e] : edge_index) {
    const int i = key.first, j = key.second;
    for (int k : neighbours[j]) {
      if (k <= j || neighbours[i].count(k) == 0) continue;
      const Rigid3d cycle = motion(k, i) * motion(j, k) * motion(i, j);  // T_ki T_jk T_ij
      bool passed = RotationAngleDeg(cycle.rotation) < options.max_rotation_deg;
      if (options.mode == CycleCheckOptions::Mode::kTransform) {
        passed = passed && cycle.translation.norm() < options.max_translation_m;
      }
      record(i, j, passed);
      record(j, k, passed);
      record(i, k, passed);
    }
  }
  for (const auto& [key, e] : edge_index) {
    EdgeCycleResult& r = results[e];
    r.success_rate = r.num_checks == 0 ? 1.0 : static_cast<double>(r.num_passed) / r.num_checks;
    r.valid = r.success_rate >= options.min_success_rate;
  }
  // Duplicates share the result of the edge they repeat.
  for (size_t e = 0; e < edges.size(); ++e) {
    results[e] = results[edge_index.at(std::minmax(edges[e].station_i, edges[e].station_j))];
  }
  return results;
}

std::vector<std::optional<EdgeCycleResult>> CheckTripletCyclesAmong(
    const std::vector<MotionEdge>& edges, const std::vector<bool>& take,
    const CycleCheckOptions& options) {
  if (take.size() != edges.size()) {
    throw std::invalid_argument("cycle check: " + std::to_string(take.size()) + " flags for " +
                                std::to_string(edges.size()) + " edges");
  }
  std::vector<MotionEdge> taken;
  std::vector<size_t> index;
  for (size_t e = 0; e < edges.size(); ++e) {
    if (!take[e]) continue;
    taken.push_back(edges[e]);
    index.push_back(e);
  }
  const std::vector<EdgeCycleResult> checked = CheckTripletCycles(taken, options);
  std::vector<std::optional<EdgeCycleResult>> results(edges.size());
  for (size_t k = 0; k < taken.size(); ++k) results[index[k]] = checked[k];
  return results;
}

}  // namespace colmap_lidar
