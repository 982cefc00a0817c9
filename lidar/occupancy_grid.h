// Occupancy grids and the consistency ratio of two of them (paper,
// "Relative Motion Validation", equation (1)).
//
// A grid divides space into cubes of side `resolution` (metres); cell
// (i, j, k) covers [i r, (i + 1) r) x [j r, (j + 1) r) x [k r, (k + 1) r)
// and has centre ((i + 1/2) r, ...). Each cell is occupied (1), free (0) or
// unknown (-1); cells never set are unknown.
#pragma once

#include <cstdint>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "lidar/cell_key.h"

namespace colmap_lidar {

enum class CellState : int8_t { kUnknown = -1, kFree = 0, kOccupied = 1 };


// What the consistency ratio needs of a grid.
class OccupancyGrid {
 public:
  virtual ~OccupancyGrid() = default;
  virtual CellState StateAt(const Eigen::Vector3d& point) const = 0;
  // Centres of the occupied cells (in no particular order).
  virtual std::vector<Eigen::Vector3d> OccupiedCenters() const = 0;
};

// Cells set one by one (hand-made grids, tests).
class VoxelGrid : public OccupancyGrid {
 public:
  // Throws std::invalid_argument unless resolution > 0.
  explicit VoxelGrid(double resolution);

  double resolution() const { return resolution_; }
  // Throws std::out_of_range if the cell index of a coordinate does not fit
  // in int32 (or the point is not finite).
  CellKey KeyOf(const Eigen::Vector3d& point) const;
  Eigen::Vector3d CenterOf(const CellKey& key) const;

  void Set(const CellKey& key, CellState state);
  CellState StateOf(const CellKey& key) const;
  // Unknown for points beyond the int32 key range: no cell can be set there.
  CellState StateAt(const Eigen::Vector3d& point) const override;
  std::vector<Eigen::Vector3d> OccupiedCenters() const override;
  size_t NumCells(CellState state) const;

 private:
  double resolution_;
  std::unordered_map<CellKey, CellState, CellKeyHash> cells_;
};

// A set of cell keys with coordinates in [kMinCoordinate, kMaxCoordinate]
// (+-2^20 cells: +-104 km at 0.1 m). Cells are grouped into blocks of
// 8 x 8 x 8; a block is a 512-bit mask (one cache line) found through one
// flat open-addressing table of packed 64-bit block keys (linear probing, at
// most half full). Neighbouring cells share a block, so a run of nearby
// look-ups, such as the cells of one surface, stays in cache.
class CellKeySet {
 public:
  static constexpr int32_t kMinCoordinate = -(1 << 20);
  static constexpr int32_t kMaxCoordinate = (1 << 20) - 1;
  static bool InRange(const CellKey& key);

  CellKeySet();
  // True if the key was not in the set. Throws std::out_of_range for a key
  // outside the coordinate range.
  bool Insert(const CellKey& key);
  // False for keys outside the coordinate range (they cannot be inserted).
  bool Contains(const CellKey& key) const;
  size_t size() const { return size_; }
  // All keys, block by block in the order the blocks were first inserted:
  // neighbouring cells come together.
  std::vector<CellKey> Keys() const;
  // visit(key) for every key, in the order of Keys(), without a copy.
  template <typename Visit>
  void ForEachKey(Visit&& visit) const {
    for (size_t block = 0; block < masks_.size(); ++block) {
      for (unsigned w = 0; w < 8; ++w) {
        for (uint64_t word = masks_[block].words[w]; word != 0; word &= word - 1) {
          const unsigned bit = 64 * w + static_cast<unsigned>(__builtin_ctzll(word));
          visit(block_origins_[block] + CellKey(bit & 7, (bit >> 3) & 7, bit >> 6));
        }
      }
    }
  }

 private:
  static constexpr uint64_t kEmpty = ~uint64_t{0};  // no block key has bit 63 set
  struct alignas(64) BlockMask {
    uint64_t words[8] = {};  // bit (x & 7) + 8 (y & 7) + 64 (z & 7) of the biased key
  };
  struct Slot {
    uint64_t block_key = kEmpty;
    uint32_t block = 0;  // index into masks_
  };
  // The slot holding `block_key`, or the empty slot where it would go.
  size_t FindSlot(uint64_t block_key) const;
  void Rehash(size_t num_slots);

  std::vector<Slot> slots_;  // a power of two of them
  std::vector<BlockMask> masks_;
  std::vector<CellKey> block_origins_;  // per block: the key of its cell 0
  int hash_shift_ = 0;  // 64 - log2(slots_.size())
  size_t size_ = 0;     // cells
};

// The bins of a scan's range image over the directions from the sensor:
// azimuth atan2(y, x) in [-180, 180] degrees and elevation asin(z / |d|) in
// [-90, 90] degrees, each cut into equal steps of at most
// `angular_resolution_deg` (a whole number of steps per 45 degrees; 0.5
// gives 720 x 360 bins), bin floor(angle / step) with +180 and +90 degrees
// in the last bins. A direction on a bin edge, to within 1e-12 rad (beams
// fired at whole multiples of the step, cell centres on the plane x = y),
// goes to the bin that starts there whatever the rounding. The bins are
// found without trigonometric functions: in each 45-degree octant the
// tangent of the angle, a ratio of coordinates, is compared with the
// tabulated tangents of the step edges.
class RangeImageBinning {
 public:
  // Throws std::invalid_argument unless 0 < angular_resolution_deg <= 45.
  explicit RangeImageBinning(double angular_resolution_deg);

  int NumAzimuthBins() const { return 8 * steps_per_octant_; }
  int NumElevationBins() const { return 4 * steps_per_octant_; }
  int NumBins() const { return NumAzimuthBins() * NumElevationBins(); }
  // Bin elevation_bin * NumAzimuthBins() + azimuth_bin of a direction, any
  // finite vector in the sensor's frame (it need not be a unit one; the
  // zero vector gets the bin of +x).
  int BinOf(const Eigen::Vector3d& direction) const;

 private:
  static constexpr double kEdgeTolerance = 1e-12;  // in t; about as many radians
  // The number of edges k step, k = 1..steps_per_octant_, with
  // tan(k step) <= t, for t >= 0.
  int EdgesUpTo(double t) const;
  // floor(a / step) and ceil(a / step) for a = atan(t) in [0, 45] degrees,
  // an angle within the tolerance of an edge taken as on it.
  int FloorSteps(double t) const;
  int CeilSteps(double t) const;

  // t in [0, 1] is cut into cells narrower than a step: a cell holds the
  // count of edges at its start, off by at most one anywhere in the cell,
  // and the tangents of the edges around it.
  struct StepCell {
    double lower_edge = 0;  // tan(step * angular step)
    double upper_edge = 0;  // tan((step + 1) * angular step); 1 at 45 degrees
    int step = 0;
  };
  int steps_per_octant_ = 0;
  std::vector<StepCell> step_cells_;
};

// The grid of one scan, in the scan's frame with the sensor at the origin:
// a cell is occupied if a point falls in it; free if it lies along a
// measured beam, i.e. the scan measured a longer range in the cell centre's
// direction, past the whole cell by a margin (max range in the centre's bin
// - margin, rounded down to FreeRangeStep(), > centre distance; the range
// image of RangeImageBinning stands in for casting every ray); unknown
// otherwise (behind surfaces, beyond max_range, directions with no return).
//
// The margin (grazing_margin; on by default, see the option). A beam that meets its surface
// at a grazing angle g runs within one cell side of that surface for the
// last resolution / tan(g) metres before its return: the cells there may
// hold the surface (the ground between two rings of a multi-beam scanner,
// which the beam passed just above), so they are not known to be free. The
// grid measures g per range-image bin from the scan itself: the range's
// rate of change across the neighbouring bins, in elevation and azimuth,
// gives tan(g) = range / |d range / d angle| (the smaller one-sided
// difference on each axis, so that a depth edge does not count as a
// slope). The margin is resolution / min(1, tan g): one cell side for a
// beam meeting its surface at 45 degrees or steeper (the paper's rule),
// 0.59 m for KITTI's ground 10 m out (tan g = 0.17). With
// grazing_margin = false the margin is the resolution everywhere.
struct ScanGridOptions {
  double resolution = 0.1;          // metres, cell side
  // Metres; farther points are ignored and farther cells are unknown. 0:
  // the range at which one range-image bin spans one cell, resolution /
  // tan(angular_resolution_deg) (11.5 m at the defaults, 22.9 m at 0.2 m
  // cells). Beyond it a bin's one range decides the state of several cells
  // across it: on the ground, seen at a grazing angle, a beam that lands a
  // few cells behind a cell marks it free even though the ground runs
  // through it, and correct motions between distant stations fail the check.
  double max_range = 0;
  double angular_resolution_deg = 0.5;  // range-image bin, degrees
  // Free space ends resolution / tan(grazing angle) short of each return
  // (above); false: one resolution short, the paper's rule. On by default:
  // with the paper's rule the rough ground of real single-sweep scans
  // (KITTI 02) fails 12 of 16 correct motions between scanned stations; with
  // the margin none. The price: on the generated worlds r_c of a motion 1 m
  // towards the facade rises from below 0.56 to 0.57-0.61, so the grid
  // check alone no longer fails every such motion; the image check does
  // (docs/VALIDATION.md, docs/BENCHMARKS.md).
  bool grazing_margin = true;
  // max_range as used: the value given, or the derived one for 0.
  double EffectiveMaxRange() const;
  // Also requires the effective max_range / resolution below
  // CellKeySet::kMaxCoordinate.
  bool Check(std::string* error) const;
};

class ScanOccupancyGrid final : public OccupancyGrid {
 public:
  // Throws std::invalid_argument for bad options.
  ScanOccupancyGrid(const std::vector<Eigen::Vector3d>& points_in_scan,
                    const ScanGridOptions& options);
  CellState StateAt(const Eigen::Vector3d& point) const override;
  // In CellKeySet::Keys() order: the consistency check visits neighbouring
  // cells one after the other, so its look-ups in the other grid mostly hit
  // the cache.
  std::vector<Eigen::Vector3d> OccupiedCenters() const override;
  // visit(key) for the occupied cells' keys in the same order, without a
  // copy (the check computes each centre as it goes, CellCenter(key,
  // resolution), the same numbers).
  template <typename Visit>
  void ForEachOccupiedKey(Visit&& visit) const {
    occupied_.ForEachKey(std::forward<Visit>(visit));
  }
  double resolution() const { return options_.resolution; }
  size_t NumOccupied() const { return occupied_.size(); }
  // How far free space reaches in the direction's range-image bin (metres):
  // the bin's longest return less its margin (the resolution, or more for a
  // grazing return; ScanGridOptions::grazing_margin), rounded down to a
  // multiple of FreeRangeStep(); 0 for a bin without a return. A cell is
  // free when its centre is nearer than this.
  double FreeRangeAt(const Eigen::Vector3d& direction) const;
  // The free ranges' step: the known range (max_range plus two cell sides)
  // over 65535, 0.21 mm at the defaults (a 480th of a cell).
  double FreeRangeStep() const { return free_range_step_; }

 private:
  static constexpr uint16_t kMaxFreeRangeCode = 65535;
  uint16_t FreeRangeCode(double measured_range, double margin) const;
  double FreeRangeOfCode(uint16_t code) const { return code * free_range_step_; }

  ScanGridOptions options_;
  // Every cell is unknown beyond this distance from the sensor (squared,
  // m^2): max_range plus two cell sides, past any cell with a point or
  // with its centre within max_range.
  double max_known_distance_sq_ = 0;
  double free_range_step_ = 0;
  CellKeySet occupied_;
  RangeImageBinning binning_;
  // The range image's rows with returns only: bin first_bin_ + i is entry i;
  // every bin outside them has none. Per bin one number, 2 bytes: the free
  // range in steps of free_range_step_ (FreeRangeAt), where the longest
  // return and its margin would take 6 (the comparison needs only their
  // difference).
  size_t first_bin_ = 0;
  std::vector<uint16_t> free_range_code_;
};

struct ConsistencyRatio {
  double ratio = 0;        // confirmed / known; 0 when known == 0
  size_t confirmed = 0;    // source occupied cells landing on target occupied cells
  size_t known = 0;        // ... landing on target cells that are not unknown
};

// Equation (1): over the occupied cells c of `source`,
//   r_c = sum I(G_t(R c + t) = 1) / sum I(G_t(R c + t) != -1),
// with (R, t) = target_from_source. Unknown target cells count in neither
// sum. Scan grids are read in place (no copy of the centres, no virtual
// calls); any other grid through the OccupancyGrid interface.
ConsistencyRatio ComputeConsistencyRatio(const OccupancyGrid& source, const OccupancyGrid& target,
                                         const Eigen::Isometry3d& target_from_source);

}  // namespace colmap_lidar
