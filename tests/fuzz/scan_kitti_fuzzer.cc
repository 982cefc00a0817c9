// Fuzz target: ReadKittiScan (through ReadScan) on any bytes.
#include "lidar/scan_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace colmap_lidar;
  const std::string path = fuzz::WriteScratchFile("scan.bin", data, size);
  fuzz::ExpectNamedErrorOnly(path, [&] {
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
