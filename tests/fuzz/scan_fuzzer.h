// The scan targets' one body: any bytes as a scan file named `name` (its
// extension picks the reader through ReadScan); a cloud read must be
// consistent with its statistics.
#pragma once

#include "lidar/scan_io.h"
#include "tests/fuzz/fuzz_support.h"

namespace colmap_lidar::fuzz {

inline int ScanTargetOneInput(const char* name, const uint8_t* data, size_t size) {
  const std::string path = WriteScratchFile(name, data, size);
  ExpectNamedErrorOnly(path, [&] {
    ScanReadStats stats;
    const PointCloud cloud = ReadScan(path, &stats);
    if (cloud.points.empty() || cloud.points.size() + stats.num_non_finite != stats.num_records ||
        (!cloud.intensities.empty() && cloud.intensities.size() != cloud.points.size())) {
      std::fprintf(stderr, "fuzz: inconsistent cloud: %zu points, %zu intensities, %zu records, "
                   "%zu non-finite\n", cloud.points.size(), cloud.intensities.size(),
                   stats.num_records, stats.num_non_finite);
      std::abort();
    }
  });
  return 0;
}

}  // namespace colmap_lidar::fuzz
