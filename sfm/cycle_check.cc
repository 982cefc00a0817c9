#include "sfm/cycle_check.h"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

#include "base/union_find.h"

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
  if (!(relative_translation_tolerance >= 0 && relative_translation_tolerance < 1)) {
    return fail("cycle check relative_translation_tolerance must be in [0, 1)");
  }
  if (!(min_success_rate >= 0 && min_success_rate <= 1)) {
    return fail("cycle check min_success_rate must be in [0, 1]");
  }
  return true;
}

namespace {

struct Triplet {
  size_t edges[3];    // indices of the unique edges
  bool passed = false;
  double error = 0;   // max(rotation / bound, translation / bound)
};

// The paper's vote: r_s over all triplets of each unique edge.
void Vote(const std::vector<Triplet>& triplets, const std::vector<bool>& alive_edge,
          std::vector<EdgeCycleResult>* results) {
  for (EdgeCycleResult& r : *results) r = EdgeCycleResult();
  for (const Triplet& t : triplets) {
    if (!alive_edge[t.edges[0]] || !alive_edge[t.edges[1]] || !alive_edge[t.edges[2]]) continue;
    for (size_t e : t.edges) {
      ++(*results)[e].num_checks;
      (*results)[e].num_passed += t.passed ? 1 : 0;
    }
  }
}

double Rate(int passed, int checks) {
  return checks == 0 ? 1.0 : static_cast<double>(passed) / checks;
}

// For every edge, its triplets whose two other edges are kept (the edge
// itself kept or not), counted as edges are kept or dropped.
class KeptTriplets {
 public:
  KeptTriplets(size_t num_edges, const std::vector<Triplet>& triplets)
      : triplets_(triplets), triplets_of_(num_edges), kept_(num_edges, false),
        checks_(num_edges, 0), passed_(num_edges, 0) {
    for (size_t t = 0; t < triplets.size(); ++t) {
      for (size_t e : triplets[t].edges) triplets_of_[e].push_back(t);
    }
  }
  // Keeping or dropping edge e changes the counts of the other two edges of
  // each of its triplets whose third edge is kept.
  void Set(size_t e, bool keep) {
    kept_[e] = keep;
    const int sign = keep ? 1 : -1;
    for (size_t t : triplets_of_[e]) {
      const Triplet& triplet = triplets_[t];
      for (size_t f : triplet.edges) {
        if (f == e) continue;
        size_t third = e;
        for (size_t g : triplet.edges) {
          if (g != e && g != f) third = g;
        }
        if (!kept_[third]) continue;
        checks_[f] += sign;
        passed_[f] += triplet.passed ? sign : 0;
      }
    }
  }
  bool kept(size_t e) const { return kept_[e]; }
  int checks(size_t e) const { return checks_[e]; }
  int failed(size_t e) const { return checks_[e] - passed_[e]; }
  double rate(size_t e) const { return Rate(passed_[e], checks_[e]); }
  bool Consistent(size_t e, double min_success_rate) const {
    return checks_[e] == 0 || rate(e) >= min_success_rate;
  }
  // Whether every kept edge sharing a triplet with e passes.
  bool NeighboursConsistent(size_t e, double min_success_rate) const {
    for (size_t t : triplets_of_[e]) {
      for (size_t f : triplets_[t].edges) {
        if (f != e && kept_[f] && !Consistent(f, min_success_rate)) return false;
      }
    }
    return true;
  }
  bool InNoTriplet(size_t e) const { return triplets_of_[e].empty(); }

 private:
  const std::vector<Triplet>& triplets_;
  std::vector<std::vector<size_t>> triplets_of_;
  std::vector<bool> kept_;
  std::vector<int> checks_, passed_;
};

// The stations of `edges` numbered 0, 1, ... (in increasing id), for a
// UnionFind of the stations the kept edges join.
std::map<int, size_t> DenseStations(const std::vector<MotionEdge>& edges) {
  std::map<int, size_t> dense;
  for (const MotionEdge& e : edges) {
    dense.emplace(e.station_i, 0);
    dense.emplace(e.station_j, 0);
  }
  size_t next = 0;
  for (auto& [station, index] : dense) index = next++;
  return dense;
}

// CycleCheckOptions::prune over the unique edges; kept[e] on return.
std::vector<bool> PrunedVote(const std::vector<MotionEdge>& edges,
                             const std::vector<size_t>& unique,
                             const std::vector<Triplet>& triplets, double min_success_rate) {
  KeptTriplets counts(edges.size(), triplets);
  for (size_t e : unique) counts.Set(e, true);
  std::vector<int> initial_checks(edges.size(), 0);
  std::vector<double> initial_rate(edges.size(), 1);
  for (size_t e : unique) {
    initial_checks[e] = counts.checks(e);
    initial_rate[e] = counts.rate(e);
  }
  // Remove the worst (lowest r_s, then the most failed triplets) while one
  // fails.
  std::vector<size_t> removed;
  for (;;) {
    size_t worst = edges.size();
    for (size_t e : unique) {
      if (!counts.kept(e) || counts.checks(e) == 0 || counts.rate(e) >= min_success_rate) continue;
      if (worst == edges.size() || counts.rate(e) < counts.rate(worst) ||
          (counts.rate(e) == counts.rate(worst) && counts.failed(e) > counts.failed(worst))) {
        worst = e;
      }
    }
    if (worst == edges.size()) break;
    counts.Set(worst, false);
    removed.push_back(worst);
  }
  // Back, the last removed first, when its triplets with the motions left
  // pass; each return is kept only if every motion left still passes.
  for (auto it = removed.rbegin(); it != removed.rend(); ++it) {
    const size_t e = *it;
    if (counts.checks(e) == 0 || counts.rate(e) < min_success_rate) continue;
    counts.Set(e, true);
    if (!counts.NeighboursConsistent(e, min_success_rate)) counts.Set(e, false);
  }
  // A motion whose triplets all went with the removed ones is unverified:
  // kept only where it joins stations the others do not connect (then it
  // can have no triplet with them), the best paper's r_s first.
  std::vector<size_t> unverified;
  for (size_t e : unique) {
    if (counts.kept(e) && counts.checks(e) == 0 && initial_checks[e] > 0) unverified.push_back(e);
  }
  for (size_t e : unverified) counts.Set(e, false);
  const std::map<int, size_t> dense = DenseStations(edges);
  UnionFind groups(dense.size());
  auto join = [&](size_t e) {
    return groups.Union(dense.at(edges[e].station_i), dense.at(edges[e].station_j));
  };
  for (size_t e : unique) {
    if (counts.kept(e)) join(e);
  }
  std::stable_sort(unverified.begin(), unverified.end(),
                   [&](size_t a, size_t b) { return initial_rate[a] > initial_rate[b]; });
  for (size_t e : unverified) {
    if (join(e)) counts.Set(e, true);
  }
  std::vector<bool> kept(edges.size(), false);
  for (size_t e : unique) kept[e] = counts.kept(e);
  return kept;
}

// Steps 1-4 of the header over the unique edges; kept[e] on return.
std::vector<bool> RobustChoice(const std::vector<MotionEdge>& edges,
                               const std::vector<size_t>& unique, const std::vector<Triplet>& triplets,
                               double min_success_rate) {
  const size_t n = edges.size();
  // 1. The order: weight, r_s over all edges, mean normalised error.
  std::vector<int> checks(n, 0), passed(n, 0);
  std::vector<double> mean_error(n, 0);
  for (const Triplet& t : triplets) {
    for (size_t e : t.edges) {
      ++checks[e];
      passed[e] += t.passed ? 1 : 0;
      mean_error[e] += t.error;
    }
  }
  for (size_t e = 0; e < n; ++e) mean_error[e] = checks[e] == 0 ? 0 : mean_error[e] / checks[e];
  std::vector<size_t> order = unique;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    if (edges[a].weight != edges[b].weight) return edges[a].weight > edges[b].weight;
    const double ra = Rate(passed[a], checks[a]), rb = Rate(passed[b], checks[b]);
    if (ra != rb) return ra > rb;
    return mean_error[a] < mean_error[b];
  });
  std::vector<size_t> rank(n, 0);
  for (size_t r = 0; r < order.size(); ++r) rank[order[r]] = r;
  // Counts against the kept edges.
  KeptTriplets counts(n, triplets);
  // 2. Grow, in passes over the edges not yet decided: an edge with
  // triplets against the kept edges is kept or rejected by them; one without
  // is kept if it joins stations the kept edges do not connect yet, else it
  // waits for a later pass (and is rejected if it never gets any).
  const std::map<int, size_t> dense = DenseStations(edges);
  UnionFind groups(dense.size());
  std::vector<bool> decided(n, false);
  for (bool changed = true; changed;) {
    changed = false;
    for (size_t e : order) {
      if (decided[e]) continue;
      if (counts.checks(e) > 0) {
        decided[e] = true;
        changed = true;
        if (!counts.Consistent(e, min_success_rate)) continue;
      } else if (groups.Find(dense.at(edges[e].station_i)) !=
                 groups.Find(dense.at(edges[e].station_j))) {
        decided[e] = true;
        changed = true;
      } else {
        continue;
      }
      counts.Set(e, true);
      groups.Union(dense.at(edges[e].station_i), dense.at(edges[e].station_j));
    }
  }
  // 3. Prune the worst kept edge while one fails.
  for (;;) {
    size_t worst = n;
    double worst_rate = 2;
    for (size_t e : order) {
      if (!counts.kept(e) || counts.checks(e) == 0) continue;
      const double rate = counts.rate(e);
      if (rate >= min_success_rate) continue;
      const bool worse =
          worst == n || rate < worst_rate ||
          (rate == worst_rate &&
           (edges[e].weight < edges[worst].weight ||
            (edges[e].weight == edges[worst].weight &&
             (mean_error[e] > mean_error[worst] ||
              (mean_error[e] == mean_error[worst] && rank[e] > rank[worst])))));
      if (worse) {
        worst = e;
        worst_rate = rate;
      }
    }
    if (worst == n) break;
    counts.Set(worst, false);
  }
  // 4. Re-admit, best first, edges that agree with the kept ones (and do not
  // make a kept edge fail).
  std::vector<bool> tried(n, false);
  for (;;) {
    size_t best = n;
    double best_rate = -1;
    for (size_t e : order) {
      if (counts.kept(e) || tried[e] || counts.checks(e) == 0) continue;
      const double rate = counts.rate(e);
      if (rate >= min_success_rate && rate > best_rate) {
        best = e;
        best_rate = rate;
      }
    }
    if (best == n) break;
    tried[best] = true;
    counts.Set(best, true);
    if (!counts.NeighboursConsistent(best, min_success_rate)) counts.Set(best, false);
  }
  // 5. Edges in no triplet at all are valid, as in the paper's vote.
  std::vector<bool> kept(n, false);
  for (size_t e : unique) kept[e] = counts.kept(e) || counts.InNoTriplet(e);
  return kept;
}

}  // namespace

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
  const bool with_translation = options.mode == CycleCheckOptions::Mode::kTransform;
  // Each triplet i < j < k once.
  std::vector<Triplet> triplets;
  for (const auto& [key, e] : edge_index) {
    const int i = key.first, j = key.second;
    for (int k : neighbours[j]) {
      if (k <= j || neighbours[i].count(k) == 0) continue;
      const Rigid3d t_ij = motion(i, j), t_jk = motion(j, k), t_ki = motion(k, i);
      const Rigid3d cycle = t_ki * t_jk * t_ij;  // T_ki T_jk T_ij
      Triplet triplet;
      triplet.edges[0] = e;
      triplet.edges[1] = edge_index.at({j, k});
      triplet.edges[2] = edge_index.at({i, k});
      const double rotation = RotationAngleDeg(cycle.rotation);
      triplet.passed = rotation < options.max_rotation_deg;
      triplet.error = rotation / options.max_rotation_deg;
      if (with_translation) {
        const double bound = std::max(
            options.max_translation_m,
            options.relative_translation_tolerance *
                (t_ij.translation.norm() + t_jk.translation.norm() + t_ki.translation.norm()));
        const double translation = cycle.translation.norm();
        triplet.passed = triplet.passed && translation < bound;
        triplet.error = std::max(triplet.error, translation / bound);
      }
      triplets.push_back(triplet);
    }
  }
  std::vector<size_t> unique;
  for (const auto& [key, e] : edge_index) unique.push_back(e);
  std::sort(unique.begin(), unique.end());
  std::vector<EdgeCycleResult> results(edges.size());
  if (!options.robust) {
    std::vector<bool> kept;
    if (options.prune) kept = PrunedVote(edges, unique, triplets, options.min_success_rate);
    Vote(triplets, std::vector<bool>(edges.size(), true), &results);
    for (size_t e : unique) {
      EdgeCycleResult& r = results[e];
      r.success_rate = Rate(r.num_passed, r.num_checks);
      r.valid = options.prune ? static_cast<bool>(kept[e]) : r.success_rate >= options.min_success_rate;
    }
  } else {
    // r_s stays the paper's (over all triplets, comparable with Table I);
    // the verdict is the robust choice's.
    const std::vector<bool> kept = RobustChoice(edges, unique, triplets, options.min_success_rate);
    Vote(triplets, std::vector<bool>(edges.size(), true), &results);
    for (size_t e : unique) {
      EdgeCycleResult& r = results[e];
      r.success_rate = Rate(r.num_passed, r.num_checks);
      r.valid = kept[e];
    }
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
