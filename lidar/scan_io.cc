#include "lidar/scan_io.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <vector>

namespace colmap_lidar {

void WritePcd(const std::string& path, const PointCloud& cloud, PcdEncoding encoding) {
  const bool has_intensity = cloud.intensities.size() == cloud.points.size();
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::binary);
    if (!out) throw std::runtime_error(path + ": cannot write PCD scan");
    const size_t n = cloud.points.size();
    out << "# .PCD v0.7 - Point Cloud Data file format\n"
        << "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
        << "COUNT 1 1 1 1\nWIDTH " << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        << "POINTS " << n << "\nDATA " << (encoding == PcdEncoding::kBinary ? "binary" : "ascii")
        << "\n";
    if (encoding == PcdEncoding::kBinary) {
      std::vector<float> data(4 * n);
      for (size_t i = 0; i < n; ++i) {
        data[4 * i] = static_cast<float>(cloud.points[i].x());
        data[4 * i + 1] = static_cast<float>(cloud.points[i].y());
        data[4 * i + 2] = static_cast<float>(cloud.points[i].z());
        data[4 * i + 3] = has_intensity ? cloud.intensities[i] : 0.f;
      }
      out.write(reinterpret_cast<const char*>(data.data()),
                static_cast<std::streamsize>(data.size() * sizeof(float)));
    } else {
      char line[128];
      for (size_t i = 0; i < n; ++i) {
        std::snprintf(line, sizeof(line), "%.9g %.9g %.9g %.9g\n",
                      static_cast<float>(cloud.points[i].x()),
                      static_cast<float>(cloud.points[i].y()),
                      static_cast<float>(cloud.points[i].z()),
                      has_intensity ? cloud.intensities[i] : 0.f);
        out << line;
      }
    }
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(temp, ignored);
      throw std::runtime_error(path + ": cannot write PCD scan (disk full?)");
    }
  }
  std::filesystem::rename(temp, path);
}

}  // namespace colmap_lidar
