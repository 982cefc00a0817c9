#include "lidar/occupancy_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <string>
#include <type_traits>

namespace colmap_lidar {

VoxelGrid::VoxelGrid(double resolution) : resolution_(resolution) {
  if (!(resolution > 0) || !std::isfinite(resolution)) {
    throw std::invalid_argument("grid resolution must be positive, got " +
                                std::to_string(resolution));
  }
}

CellKey VoxelGrid::KeyOf(const Eigen::Vector3d& point) const {
  const std::optional<CellKey> key = CellKeyOf(point, resolution_);
  if (!key) {
    std::ostringstream message;
    message << "point (" << point.transpose() << ") has no cell key: an index is beyond int32 at "
            << "resolution " << resolution_ << " m";
    throw std::out_of_range(message.str());
  }
  return *key;
}

Eigen::Vector3d VoxelGrid::CenterOf(const CellKey& key) const {
  return CellCenter(key, resolution_);
}

void VoxelGrid::Set(const CellKey& key, CellState state) {
  if (state == CellState::kUnknown) {
    cells_.erase(key);
  } else {
    cells_[key] = state;
  }
}

CellState VoxelGrid::StateOf(const CellKey& key) const {
  const auto it = cells_.find(key);
  return it == cells_.end() ? CellState::kUnknown : it->second;
}

CellState VoxelGrid::StateAt(const Eigen::Vector3d& point) const {
  const std::optional<CellKey> key = CellKeyOf(point, resolution_);
  return key ? StateOf(*key) : CellState::kUnknown;
}

std::vector<Eigen::Vector3d> VoxelGrid::OccupiedCenters() const {
  std::vector<Eigen::Vector3d> centers;
  for (const auto& [key, state] : cells_) {
    if (state == CellState::kOccupied) centers.push_back(CenterOf(key));
  }
  return centers;
}

size_t VoxelGrid::NumCells(CellState state) const {
  if (state == CellState::kUnknown) {
    throw std::invalid_argument("unknown cells are not stored; they are all the others");
  }
  size_t n = 0;
  for (const auto& [key, s] : cells_) n += s == state ? 1 : 0;
  return n;
}

namespace {

// A key's coordinates biased to [0, 2^21) when in range; out-of-range ones
// wrap to 2^21 or more (unsigned arithmetic).
struct BiasedKey {
  explicit BiasedKey(const CellKey& key)
      : x(static_cast<uint32_t>(key.x()) - static_cast<uint32_t>(CellKeySet::kMinCoordinate)),
        y(static_cast<uint32_t>(key.y()) - static_cast<uint32_t>(CellKeySet::kMinCoordinate)),
        z(static_cast<uint32_t>(key.z()) - static_cast<uint32_t>(CellKeySet::kMinCoordinate)) {}
  bool InRange() const { return ((x | y | z) >> 21) == 0; }
  // Block coordinates (18 bits each) packed: x in bits 0-17, y 18-35, z 36-53.
  uint64_t BlockKey() const {
    return static_cast<uint64_t>(x >> 3) | (static_cast<uint64_t>(y >> 3) << 18) |
           (static_cast<uint64_t>(z >> 3) << 36);
  }
  unsigned BitInBlock() const { return (x & 7u) | ((y & 7u) << 3) | ((z & 7u) << 6); }
  uint32_t x, y, z;
};

}  // namespace

bool CellKeySet::InRange(const CellKey& key) { return BiasedKey(key).InRange(); }

CellKeySet::CellKeySet() { Rehash(16); }

size_t CellKeySet::FindSlot(uint64_t block_key) const {
  // splitmix64's finaliser spreads neighbouring blocks over the table; the
  // top bits pick the slot.
  uint64_t h = block_key;
  h = (h ^ (h >> 30)) * 0xbf58476d1ce4e5b9ull;
  h = (h ^ (h >> 27)) * 0x94d049bb133111ebull;
  h ^= h >> 31;
  const size_t mask = slots_.size() - 1;
  for (size_t i = static_cast<size_t>(h >> hash_shift_);; i = (i + 1) & mask) {
    if (slots_[i].block_key == block_key || slots_[i].block_key == kEmpty) return i;
  }
}

void CellKeySet::Rehash(size_t num_slots) {
  std::vector<Slot> old_slots(num_slots);
  old_slots.swap(slots_);
  hash_shift_ = 64;
  for (size_t n = num_slots; n > 1; n >>= 1) --hash_shift_;
  for (const Slot& slot : old_slots) {
    if (slot.block_key != kEmpty) slots_[FindSlot(slot.block_key)] = slot;
  }
}

bool CellKeySet::Insert(const CellKey& key) {
  const BiasedKey biased(key);
  if (!biased.InRange()) {
    std::ostringstream message;
    message << "cell key (" << key.transpose() << ") is outside the key set's range ["
            << kMinCoordinate << ", " << kMaxCoordinate << "] per coordinate";
    throw std::out_of_range(message.str());
  }
  const uint64_t block_key = biased.BlockKey();
  size_t i = FindSlot(block_key);
  if (slots_[i].block_key != block_key) {
    if (2 * (masks_.size() + 1) > slots_.size()) {
      Rehash(2 * slots_.size());
      i = FindSlot(block_key);
    }
    slots_[i] = {block_key, static_cast<uint32_t>(masks_.size())};
    masks_.emplace_back();
    block_origins_.emplace_back(key.x() & ~7, key.y() & ~7, key.z() & ~7);
  }
  const unsigned bit = biased.BitInBlock();
  uint64_t& word = masks_[slots_[i].block].words[bit >> 6];
  const uint64_t flag = uint64_t{1} << (bit & 63);
  if ((word & flag) != 0) return false;
  word |= flag;
  ++size_;
  return true;
}

bool CellKeySet::Contains(const CellKey& key) const {
  const BiasedKey biased(key);
  if (!biased.InRange()) return false;
  const uint64_t block_key = biased.BlockKey();
  const Slot& slot = slots_[FindSlot(block_key)];
  if (slot.block_key != block_key) return false;
  const unsigned bit = biased.BitInBlock();
  return ((masks_[slot.block].words[bit >> 6] >> (bit & 63)) & 1) != 0;
}

std::vector<CellKey> CellKeySet::Keys() const {
  std::vector<CellKey> keys;
  keys.reserve(size_);
  ForEachKey([&keys](const CellKey& key) { keys.push_back(key); });
  return keys;
}

RangeImageBinning::RangeImageBinning(double angular_resolution_deg) {
  if (!(angular_resolution_deg > 0 && angular_resolution_deg <= 45)) {
    throw std::invalid_argument("range-image angular resolution must be in (0, 45] degrees, got " +
                                std::to_string(angular_resolution_deg));
  }
  // The tolerance keeps 45 / 0.5 = 90 steps from becoming 91 by rounding.
  steps_per_octant_ = static_cast<int>(std::ceil(45.0 / angular_resolution_deg - 1e-9));
  const int n = steps_per_octant_;
  const double step = M_PI / 4 / n;  // radians
  // Edge k at tan(k step), k = 0..n (tan(45 degrees) = 1 exactly), then a
  // sentinel.
  std::vector<double> edges(static_cast<size_t>(n) + 2);
  for (int k = 0; k < n; ++k) edges[k] = std::tan(k * step);
  edges[n] = 1;
  edges[n + 1] = std::numeric_limits<double>::infinity();
  // Edges lie at least `step` apart in t (the derivative of tan is >= 1),
  // so with cells narrower than that a cell holds at most one edge.
  const int num_cells = static_cast<int>(std::ceil(1.0 / step)) + 1;
  step_cells_.resize(static_cast<size_t>(num_cells));
  int k = 0;
  for (int cell = 0; cell < num_cells; ++cell) {
    const double t = static_cast<double>(cell) / num_cells;
    while (t >= edges[k + 1]) ++k;
    step_cells_[cell] = {edges[k], edges[k + 1], k};
  }
}

int RangeImageBinning::EdgesUpTo(double t) const {
  const int num_cells = static_cast<int>(step_cells_.size());
  const StepCell& cell = step_cells_[std::min(num_cells - 1, static_cast<int>(t * num_cells))];
  // t * num_cells may round into a neighbouring cell: the guess is off by
  // at most one edge either way. Without branches: which way is data.
  return cell.step + static_cast<int>(t >= cell.upper_edge) -
         static_cast<int>(t < cell.lower_edge);
}

int RangeImageBinning::FloorSteps(double t) const { return EdgesUpTo(t + kEdgeTolerance); }

int RangeImageBinning::CeilSteps(double t) const {
  return t > kEdgeTolerance ? 1 + EdgesUpTo(t - kEdgeTolerance) : 0;
}

int RangeImageBinning::BinOf(const Eigen::Vector3d& direction) const {
  const int n = steps_per_octant_;
  const double x = direction.x(), y = direction.y(), z = direction.z();
  const double abs_x = std::abs(x), abs_y = std::abs(y), abs_z = std::abs(z);
  // Azimuth bins count from -180 degrees, n per octant. In an octant the
  // azimuth grows or shrinks with the angle to the nearer of the x and y
  // axes (tangent t): steps are added to the octant's lower edge or taken
  // from its upper one.
  int azimuth;
  if (abs_x >= abs_y) {
    const double t = abs_x > 0 ? abs_y / abs_x : 0.0;
    if (x >= 0) {
      azimuth = y >= 0 ? 4 * n + FloorSteps(t) : 4 * n - CeilSteps(t);  // around 0 degrees
    } else {
      azimuth = y >= 0 ? 8 * n - CeilSteps(t) : FloorSteps(t);  // around +-180 degrees
    }
  } else {
    const double t = abs_x / abs_y;
    if (y >= 0) {
      azimuth = x >= 0 ? 6 * n - CeilSteps(t) : 6 * n + FloorSteps(t);  // around +90 degrees
    } else {
      azimuth = x >= 0 ? 2 * n + FloorSteps(t) : 2 * n - CeilSteps(t);  // around -90 degrees
    }
  }
  azimuth = std::min(azimuth, 8 * n - 1);  // +180 degrees
  // Elevation bins count from -90 degrees, n per 45 degrees.
  const double horizontal = std::sqrt(x * x + y * y);
  int elevation;
  if (abs_z <= horizontal) {
    const double t = horizontal > 0 ? abs_z / horizontal : 0.0;  // tan |elevation|
    elevation = z >= 0 ? 2 * n + FloorSteps(t) : 2 * n - CeilSteps(t);
  } else {
    const double t = horizontal / abs_z;  // tan(90 degrees - |elevation|)
    elevation = z >= 0 ? 4 * n - CeilSteps(t) : FloorSteps(t);
  }
  elevation = std::min(elevation, 4 * n - 1);  // +90 degrees
  return elevation * NumAzimuthBins() + azimuth;
}

double ScanGridOptions::EffectiveMaxRange() const {
  if (max_range != 0) return max_range;
  return resolution / std::tan(angular_resolution_deg * M_PI / 180.0);
}

bool ScanGridOptions::Check(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (!(resolution > 0)) return fail("grid resolution must be positive");
  if (!(angular_resolution_deg > 0 && angular_resolution_deg <= 10)) {
    return fail("grid angular_resolution_deg must be in (0, 10]");
  }
  if (!(max_range == 0 || max_range > resolution)) {
    return fail("grid max_range must be 0 (derived) or exceed the resolution");
  }
  const double range = EffectiveMaxRange();
  if (!(range / resolution < CellKeySet::kMaxCoordinate)) {
    return fail("grid max_range / resolution must stay below 1048575 cells");
  }
  return true;
}

namespace {

// The options checked, with max_range resolved.
ScanGridOptions CheckedOptions(const ScanGridOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument(error);
  ScanGridOptions resolved = options;
  resolved.max_range = options.EffectiveMaxRange();
  return resolved;
}

}  // namespace

ScanOccupancyGrid::ScanOccupancyGrid(const std::vector<Eigen::Vector3d>& points_in_scan,
                                     const ScanGridOptions& options)
    : options_(CheckedOptions(options)),
      max_known_distance_sq_((options_.max_range + 2 * options_.resolution) *
                             (options_.max_range + 2 * options_.resolution)),
      free_range_step_((options_.max_range + 2 * options_.resolution) / kMaxFreeRangeCode),
      binning_(options.angular_resolution_deg) {
  // The whole range image first, in float; only the free ranges of the rows
  // with returns are kept.
  std::vector<float> max_range(static_cast<size_t>(binning_.NumBins()), 0.f);
  for (const Eigen::Vector3d& p : points_in_scan) {
    const double range = p.norm();
    if (!std::isfinite(range) || range > options_.max_range || range < 1e-6) continue;
    // |p| <= max_range keeps the key within the set's range (Check()).
    occupied_.Insert(CellKeyOfBounded(p, options_.resolution));
    float& bin = max_range[static_cast<size_t>(binning_.BinOf(p))];
    bin = std::max(bin, static_cast<float>(range));
  }
  // Only the elevation rows from the lowest to the highest with a return are
  // kept (a spinning LiDAR's 30 degrees of 180: a sixth of the image); bins
  // outside them have no return.
  const size_t num_azimuth = static_cast<size_t>(binning_.NumAzimuthBins());
  size_t first_row = max_range.size() / num_azimuth, end_row = 0;
  for (size_t i = 0; i < max_range.size(); ++i) {
    if (max_range[i] > 0) {
      first_row = std::min(first_row, i / num_azimuth);
      end_row = std::max(end_row, i / num_azimuth + 1);
    }
  }
  if (end_row <= first_row) first_row = end_row = 0;
  first_bin_ = first_row * num_azimuth;
  free_range_code_.assign((end_row - first_row) * num_azimuth, 0);

  // Per bin: the margin, and the free range max_range - margin in 16 bits.
  // With grazing_margin, tan(g) from the one-sided range differences to the
  // neighbouring bins (in elevation, and in azimuth scaled by the
  // elevation's cosine); bins without a neighbouring return on an axis have
  // no slope along it.
  const int num_azimuth_bins = binning_.NumAzimuthBins();
  const int num_elevation = binning_.NumElevationBins();
  const double step = M_PI / num_elevation;  // radians, per bin on both axes
  auto range_at = [&](int elevation, int azimuth) -> double {
    if (elevation < 0 || elevation >= num_elevation) return 0;
    azimuth = (azimuth + num_azimuth_bins) % num_azimuth_bins;
    return max_range[static_cast<size_t>(elevation * num_azimuth_bins + azimuth)];
  };
  auto slope = [](double range, double before, double after, double spacing) {
    double d = -1;
    if (before > 0) d = std::abs(range - before);
    if (after > 0) d = d < 0 ? std::abs(after - range) : std::min(d, std::abs(after - range));
    return d < 0 ? 0.0 : d / spacing;  // metres per radian
  };
  for (int e = static_cast<int>(first_row); e < static_cast<int>(end_row); ++e) {
    const double cos_elevation = std::max(1e-3, std::cos(-M_PI / 2 + (e + 0.5) * step));
    for (int a = 0; a < num_azimuth_bins; ++a) {
      const double range = range_at(e, a);
      if (range <= 0) continue;
      double margin = options_.resolution;
      if (options_.grazing_margin) {
        const double along_elevation = slope(range, range_at(e - 1, a), range_at(e + 1, a), step);
        const double along_azimuth =
            slope(range, range_at(e, a - 1), range_at(e, a + 1), step * cos_elevation);
        // margin = resolution / min(1, tan g), tan g = range / gradient.
        margin *= std::max(1.0, std::hypot(along_elevation, along_azimuth) / range);
      }
      free_range_code_[static_cast<size_t>(e * num_azimuth_bins + a) - first_bin_] =
          FreeRangeCode(range, margin);
    }
  }
}

uint16_t ScanOccupancyGrid::FreeRangeCode(double measured_range, double margin) const {
  const double code = std::floor((measured_range - margin) / free_range_step_);
  return static_cast<uint16_t>(std::clamp(code, 0.0, static_cast<double>(kMaxFreeRangeCode)));
}

std::vector<Eigen::Vector3d> ScanOccupancyGrid::OccupiedCenters() const {
  std::vector<Eigen::Vector3d> centers;
  centers.reserve(occupied_.size());
  ForEachOccupiedKey(
      [&](const CellKey& key) { centers.push_back(CellCenter(key, options_.resolution)); });
  return centers;
}

CellState ScanOccupancyGrid::StateAt(const Eigen::Vector3d& point) const {
  // Far points (and non-finite ones, which fail the comparison) are unknown;
  // the rest have keys within range.
  if (!(point.squaredNorm() <= max_known_distance_sq_)) return CellState::kUnknown;
  const CellKey key = CellKeyOfBounded(point, options_.resolution);
  if (occupied_.Contains(key)) return CellState::kOccupied;
  // A cell centre is never at the sensor: |centre| >= resolution * sqrt(3) / 2.
  const Eigen::Vector3d center = CellCenter(key, options_.resolution);
  // The position in the cropped image (wraps to a large value below it).
  const size_t bin = static_cast<size_t>(binning_.BinOf(center)) - first_bin_;
  if (bin >= free_range_code_.size()) return CellState::kUnknown;  // a row without returns
  const double distance = center.norm();
  if (distance > options_.max_range) return CellState::kUnknown;
  // Free if a beam in this direction went on beyond the whole cell, by the
  // margin of a grazing return.
  return FreeRangeOfCode(free_range_code_[bin]) > distance ? CellState::kFree
                                                           : CellState::kUnknown;
}

double ScanOccupancyGrid::FreeRangeAt(const Eigen::Vector3d& direction) const {
  const size_t bin = static_cast<size_t>(binning_.BinOf(direction)) - first_bin_;
  return bin >= free_range_code_.size() ? 0.0 : FreeRangeOfCode(free_range_code_[bin]);
}

namespace {

// Flattened: the scan grid's look-ups (key set, range-image bin) are inlined
// into the loop, worth some 10% of the pair check. `for_each_center(f)`
// calls f with each source cell's centre.
template <typename ForEachCenter, typename TargetState>
[[gnu::flatten]] ConsistencyRatio CountAgreement(const ForEachCenter& for_each_center,
                                                 const Eigen::Isometry3d& target_from_source,
                                                 const TargetState& target_state) {
  ConsistencyRatio r;
  for_each_center([&](const Eigen::Vector3d& center) {
    // Counted without branches: whether a cell is known is data, and
    // mispredicting it costs more than the additions.
    const CellState state = target_state(target_from_source * center);
    r.known += state != CellState::kUnknown ? 1 : 0;
    r.confirmed += state == CellState::kOccupied ? 1 : 0;
  });
  r.ratio = r.known == 0 ? 0.0 : static_cast<double>(r.confirmed) / static_cast<double>(r.known);
  return r;
}

}  // namespace

ConsistencyRatio ComputeConsistencyRatio(const OccupancyGrid& source, const OccupancyGrid& target,
                                         const Eigen::Isometry3d& target_from_source) {
  const auto* scan_source = dynamic_cast<const ScanOccupancyGrid*>(&source);
  const auto* scan_target = dynamic_cast<const ScanOccupancyGrid*>(&target);
  auto count = [&](const auto& for_each_center) {
    if (scan_target != nullptr) {
      // ScanOccupancyGrid is final: a direct call the compiler can inline.
      return CountAgreement(for_each_center, target_from_source,
                            [scan_target](const Eigen::Vector3d& p) {
                              return scan_target->StateAt(p);
                            });
    }
    return CountAgreement(for_each_center, target_from_source,
                          [&target](const Eigen::Vector3d& p) { return target.StateAt(p); });
  };
  if (scan_source != nullptr) {
    const double resolution = scan_source->resolution();
    return count([scan_source, resolution](const auto& f) {
      scan_source->ForEachOccupiedKey(
          [&f, resolution](const CellKey& key) { f(CellCenter(key, resolution)); });
    });
  }
  const std::vector<Eigen::Vector3d> centers = source.OccupiedCenters();
  return count([&centers](const auto& f) {
    for (const Eigen::Vector3d& c : centers) f(c);
  });
}

}  // namespace colmap_lidar
