#include "stereo_rig/cycle_check.h"

#include <algorithm>
#include <cmath>
#include <functional>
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

// CycleCheckOptions::prune over the unique edges; kept[e] on return.
std::vector<bool> PrunedVote(const std::vector<MotionEdge>& edges,
                             const std::vector<size_t>& unique,
                             const std::vector<Triplet>& triplets, double min_success_rate) {
  const size_t num_edges = edges.size();
  std::vector<bool> alive(num_edges, false);
  for (size_t e : unique) alive[e] = true;
  std::vector<EdgeCycleResult> counts(num_edges), initial(num_edges);
  Vote(triplets, alive, &initial);
  std::vector<size_t> removed;
  for (;;) {
    Vote(triplets, alive, &counts);
    size_t worst = num_edges;
    double worst_rate = 2;
    int worst_failed = -1;
    for (size_t e : unique) {
      if (!alive[e] || counts[e].num_checks == 0) continue;
      const double rate = Rate(counts[e].num_passed, counts[e].num_checks);
      if (rate >= min_success_rate) continue;
      const int failed = counts[e].num_checks - counts[e].num_passed;
      if (rate < worst_rate || (rate == worst_rate && failed > worst_failed)) {
        worst = e;
        worst_rate = rate;
        worst_failed = failed;
      }
    }
    if (worst == num_edges) break;
    alive[worst] = false;
    removed.push_back(worst);
  }
  // Back, the last removed first, when the triplets with the motions left
  // pass; each return is kept only if every motion left still passes.
  for (auto it = removed.rbegin(); it != removed.rend(); ++it) {
    const size_t e = *it;
    int checks = 0, passed = 0;
    for (const Triplet& t : triplets) {
      if (t.edges[0] != e && t.edges[1] != e && t.edges[2] != e) continue;
      bool others_alive = true;
      for (size_t other : t.edges) others_alive = others_alive && (other == e || alive[other]);
      if (!others_alive) continue;
      ++checks;
      passed += t.passed ? 1 : 0;
    }
    if (checks == 0 || Rate(passed, checks) < min_success_rate) continue;
    alive[e] = true;
    Vote(triplets, alive, &counts);
    bool all_pass = true;
    for (size_t other : unique) {
      if (alive[other] && Rate(counts[other].num_passed, counts[other].num_checks) < min_success_rate) {
        all_pass = false;
        break;
      }
    }
    if (!all_pass) alive[e] = false;
  }
  // A motion whose triplets all went with the removed ones is unverified:
  // kept only where it joins stations the others do not connect (then it
  // can have no triplet with them), the best paper's r_s first.
  Vote(triplets, alive, &counts);
  std::vector<size_t> unverified;
  for (size_t e : unique) {
    if (alive[e] && counts[e].num_checks == 0 && initial[e].num_checks > 0) {
      alive[e] = false;
      unverified.push_back(e);
    }
  }
  std::map<int, int> parent;
  std::function<int(int)> root = [&](int station) {
    auto it = parent.find(station);
    if (it == parent.end() || it->second == station) return station;
    return it->second = root(it->second);
  };
  for (size_t e : unique) {
    if (alive[e]) parent[root(edges[e].station_i)] = root(edges[e].station_j);
  }
  std::stable_sort(unverified.begin(), unverified.end(), [&](size_t a, size_t b) {
    return Rate(initial[a].num_passed, initial[a].num_checks) >
           Rate(initial[b].num_passed, initial[b].num_checks);
  });
  for (size_t e : unverified) {
    const int a = root(edges[e].station_i), b = root(edges[e].station_j);
    if (a == b) continue;
    alive[e] = true;
    parent[a] = b;
  }
  return alive;
}

// Steps 1-4 of the header over the unique edges; kept[e] on return.
std::vector<bool> RobustChoice(const std::vector<MotionEdge>& edges,
                               const std::vector<size_t>& unique, const std::vector<Triplet>& triplets,
                               double min_success_rate) {
  const size_t n = edges.size();
  std::vector<std::vector<size_t>> triplets_of(n);
  for (size_t t = 0; t < triplets.size(); ++t) {
    for (size_t e : triplets[t].edges) triplets_of[e].push_back(t);
  }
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
  // Counts against the kept edges: for edge e, the triplets whose two other
  // edges are kept (e itself kept or not).
  std::vector<bool> kept(n, false);
  std::vector<int> kept_checks(n, 0), kept_passed(n, 0);
  // Keeping or dropping edge e changes the counts of the other two edges of
  // each of its triplets whose third edge is kept.
  auto set_kept = [&](size_t e, bool keep) {
    kept[e] = keep;
    const int sign = keep ? 1 : -1;
    for (size_t t : triplets_of[e]) {
      const Triplet& triplet = triplets[t];
      for (size_t f : triplet.edges) {
        if (f == e) continue;
        size_t third = e;
        for (size_t g : triplet.edges) {
          if (g != e && g != f) third = g;
        }
        if (!kept[third]) continue;
        kept_checks[f] += sign;
        kept_passed[f] += triplet.passed ? sign : 0;
      }
    }
  };
  auto consistent = [&](size_t e) {
    return kept_checks[e] == 0 || Rate(kept_passed[e], kept_checks[e]) >= min_success_rate;
  };
  // 2. Grow, in passes over the edges not yet decided: an edge with
  // triplets against the kept edges is kept or rejected by them; one without
  // is kept if it joins stations the kept edges do not connect yet, else it
  // waits for a later pass (and is rejected if it never gets any).
  std::map<int, int> parent;
  std::function<int(int)> root = [&](int s) {
    auto it = parent.find(s);
    if (it == parent.end() || it->second == s) return s;
    return it->second = root(it->second);
  };
  std::vector<bool> decided(n, false);
  for (bool changed = true; changed;) {
    changed = false;
    for (size_t e : order) {
      if (decided[e]) continue;
      const int a = root(edges[e].station_i), b = root(edges[e].station_j);
      if (kept_checks[e] > 0) {
        decided[e] = true;
        changed = true;
        if (!consistent(e)) continue;
      } else if (a != b) {
        decided[e] = true;
        changed = true;
      } else {
        continue;
      }
      set_kept(e, true);
      parent[a] = b;
    }
  }
  // 3. Prune the worst kept edge while one fails.
  for (;;) {
    size_t worst = n;
    double worst_rate = 2;
    for (size_t e : order) {
      if (!kept[e] || kept_checks[e] == 0) continue;
      const double rate = Rate(kept_passed[e], kept_checks[e]);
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
    set_kept(worst, false);
  }
  // 4. Re-admit, best first, edges that agree with the kept ones (and do not
  // make a kept edge fail).
  std::vector<bool> tried(n, false);
  for (;;) {
    size_t best = n;
    double best_rate = -1;
    for (size_t e : order) {
      if (kept[e] || tried[e] || kept_checks[e] == 0) continue;
      const double rate = Rate(kept_passed[e], kept_checks[e]);
      if (rate >= min_success_rate && rate > best_rate) {
        best = e;
        best_rate = rate;
      }
    }
    if (best == n) break;
    tried[best] = true;
    set_kept(best, true);
    bool breaks_one = false;
    for (size_t t : triplets_of[best]) {
      for (size_t f : triplets[t].edges) {
        if (f != best && kept[f] && !consistent(f)) breaks_one = true;
      }
    }
    if (breaks_one) set_kept(best, false);
  }
  // 5. Edges in no triplet at all are valid, as in the paper's vote.
  for (size_t e : unique) {
    if (triplets_of[e].empty()) kept[e] = true;
  }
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
