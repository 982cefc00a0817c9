// Disjoint sets over the indices 0..n-1 (union-find with path halving). The
// root of a union is the smaller of the two roots, so a set's root is its
// smallest member and the sets come out in the same order whatever the
// order of the unions.
#pragma once

#include <cstddef>
#include <numeric>
#include <vector>

namespace colmap_lidar {

class UnionFind {
 public:
  explicit UnionFind(size_t size = 0) : parent_(size) {
    std::iota(parent_.begin(), parent_.end(), size_t{0});
  }

  size_t size() const { return parent_.size(); }

  // A new singleton set; returns its index.
  size_t Add() {
    parent_.push_back(parent_.size());
    return parent_.size() - 1;
  }

  // The root of x's set. x < size().
  size_t Find(size_t x) {
    while (parent_[x] != x) {
      parent_[x] = parent_[parent_[x]];
      x = parent_[x];
    }
    return x;
  }

  // Joins the sets of a and b; false when they were one already.
  bool Union(size_t a, size_t b) {
    a = Find(a);
    b = Find(b);
    if (a == b) return false;
    if (a < b) {
      parent_[b] = a;
    } else {
      parent_[a] = b;
    }
    return true;
  }

 private:
  std::vector<size_t> parent_;
};

}  // namespace colmap_lidar
