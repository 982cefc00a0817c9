// Writing scans in the Point Cloud Library's PCD format (v0.7): fields
// x y z intensity as float32, an unorganised cloud (HEIGHT 1), in the
// frame of the scan (VIEWPOINT identity).
#pragma once

#include <string>

#include "lidar/point_cloud.h"

namespace colmap_lidar {

enum class PcdEncoding { kBinary, kAscii };

// Writes `cloud` (intensity 0 where the cloud has none) to `path` through a
// temporary file renamed into place. Throws std::runtime_error naming the
// file if it cannot be written.
void WritePcd(const std::string& path, const PointCloud& cloud,
              PcdEncoding encoding = PcdEncoding::kBinary);

}  // namespace colmap_lidar
