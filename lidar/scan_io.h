// Reading and writing LiDAR scans: the Point Cloud Library's PCD format, the
// PLY format and KITTI Velodyne .bin files. Plain C++/Eigen, no PCL.
//
// Readers return points in the frame of the scan with intensities (one per
// point) where the file has an "intensity" field, drop points with a NaN or
// Inf coordinate (counted in ScanReadStats), and throw std::runtime_error
// whose message starts with the path and says what is wrong: an unsupported
// or malformed header, a missing x/y/z field, truncated data, a malformed
// number, or a scan without finite points ("no finite points"; callers may
// leave such a station out with a warning).
#pragma once

#include <string>

#include "lidar/point_cloud.h"

namespace colmap_lidar {

enum class PcdEncoding { kBinary, kAscii };

// Writes `cloud` in PCD v0.7 (fields x y z intensity as float32, an
// unorganised cloud (HEIGHT 1), VIEWPOINT identity; intensity 0 where the
// cloud has none) to `path` through a temporary file renamed into place.
// Throws std::runtime_error naming the file if it cannot be written.
void WritePcd(const std::string& path, const PointCloud& cloud,
              PcdEncoding encoding = PcdEncoding::kBinary);

// Writes `cloud` as PLY 1.0 (binary_little_endian, or ascii if !binary): one
// element vertex with float properties x y z intensity (0 where the cloud has
// none), through a temporary file renamed into place. Throws
// std::runtime_error naming the file if it cannot be written.
void WritePly(const std::string& path, const PointCloud& cloud, bool binary = true);

// PCD v0.6 or v0.7 with DATA ascii or binary; fields x y z are required,
// intensity is optional, other fields are skipped using SIZE/TYPE/COUNT (of a
// field with COUNT > 1 the first value is used). DATA binary_compressed is
// unsupported.
PointCloud ReadPcd(const std::string& path, ScanReadStats* stats = nullptr);

// PLY 1.0, format ascii or binary_little_endian (binary_big_endian is
// unsupported): the element "vertex" with scalar properties x y z and an
// optional intensity; other properties (lists too) and elements are skipped.
PointCloud ReadPly(const std::string& path, ScanReadStats* stats = nullptr);

// Reads a scan by its (case-insensitive) extension: .pcd (ReadPcd), .ply
// (ReadPly) or .bin (ReadKittiScan, which must yield finite points too).
PointCloud ReadScan(const std::string& path, ScanReadStats* stats = nullptr);

}  // namespace colmap_lidar
