#include "lidar/scan_io.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace colmap_lidar {
namespace {

// ----------------------------------------------------------------------------
// Writing.

// Runs `write_body(out)` on a temporary file next to `path` and renames it
// into place, so that readers never see a half-written scan.
template <typename WriteBody>
void WriteThroughTempFile(const std::string& path, const char* format, WriteBody write_body) {
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::binary);
    if (!out) throw std::runtime_error(path + ": cannot write " + format + " scan");
    write_body(out);
    out.close();
    if (!out) {
      std::error_code ignored;
      std::filesystem::remove(temp, ignored);
      throw std::runtime_error(path + ": cannot write " + format + " scan (disk full?)");
    }
  }
  std::filesystem::rename(temp, path);
}

float IntensityOrZero(const PointCloud& cloud, size_t i) {
  return cloud.intensities.size() == cloud.points.size() ? cloud.intensities[i] : 0.f;
}

// x y z intensity as float32 per point, in the native (little-endian) order.
void WriteXyziBinary(std::ostream& out, const PointCloud& cloud) {
  const size_t n = cloud.points.size();
  std::vector<float> data(4 * n);
  for (size_t i = 0; i < n; ++i) {
    data[4 * i] = static_cast<float>(cloud.points[i].x());
    data[4 * i + 1] = static_cast<float>(cloud.points[i].y());
    data[4 * i + 2] = static_cast<float>(cloud.points[i].z());
    data[4 * i + 3] = IntensityOrZero(cloud, i);
  }
  out.write(reinterpret_cast<const char*>(data.data()),
            static_cast<std::streamsize>(data.size() * sizeof(float)));
}

// One line "x y z intensity" per point, with enough digits to restore floats.
void WriteXyziAscii(std::ostream& out, const PointCloud& cloud) {
  char line[128];
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    std::snprintf(line, sizeof(line), "%.9g %.9g %.9g %.9g\n",
                  static_cast<float>(cloud.points[i].x()), static_cast<float>(cloud.points[i].y()),
                  static_cast<float>(cloud.points[i].z()), IntensityOrZero(cloud, i));
    out << line;
  }
}

// ----------------------------------------------------------------------------
// Reading: shared pieces.

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

std::string ReadWholeFile(const std::string& path, const char* format) {
  std::ifstream in(path, std::ios::binary);
  if (!in) Fail(path, std::string("cannot open ") + format + " scan");
  std::ostringstream text;
  text << in.rdbuf();
  return text.str();
}

// Hands out the lines of `text` (without "\n" or "\r\n") from a byte offset,
// counting line numbers from the start of the file.
class LineCursor {
 public:
  LineCursor(const std::string& text, size_t pos = 0, size_t line_number = 0)
      : text_(text), pos_(pos), line_number_(line_number) {}

  // The next line, or false at the end of the text.
  bool Next(std::string_view* line) {
    if (pos_ >= text_.size()) return false;
    size_t end = text_.find('\n', pos_);
    if (end == std::string::npos) end = text_.size();
    *line = std::string_view(text_).substr(pos_, end - pos_);
    if (!line->empty() && line->back() == '\r') line->remove_suffix(1);
    pos_ = std::min(end + 1, text_.size());
    ++line_number_;
    return true;
  }

  size_t pos() const { return pos_; }                  // offset after the last line
  size_t line_number() const { return line_number_; }  // of the last line, from 1

 private:
  const std::string& text_;
  size_t pos_;
  size_t line_number_;
};

std::vector<std::string_view> SplitWhitespace(std::string_view line) {
  std::vector<std::string_view> tokens;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    const size_t begin = i;
    while (i < line.size() && !std::isspace(static_cast<unsigned char>(line[i]))) ++i;
    if (i > begin) tokens.push_back(line.substr(begin, i - begin));
  }
  return tokens;
}

// A non-negative integer from a header (a point count, COUNT, ...).
size_t ParseCount(const std::string& path, std::string_view token, const std::string& what) {
  const std::string text(token);
  char* end = nullptr;
  const unsigned long long value = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || text[0] == '-' || end != text.c_str() + text.size()) {
    Fail(path, "malformed header: " + what + " '" + text + "' is not a count");
  }
  return static_cast<size_t>(value);
}

// a * b for counts from a header, or a failure naming `what` where the
// product would not fit (a wrapped product could pass the checks after it).
size_t CheckedProduct(const std::string& path, size_t a, size_t b, const std::string& what) {
  if (a != 0 && b > std::numeric_limits<size_t>::max() / a) {
    Fail(path, "malformed header: " + what + " (" + std::to_string(a) + " * " +
                   std::to_string(b) + ") is too large");
  }
  return a * b;
}

enum class ScalarType { kInt8, kUint8, kInt16, kUint16, kInt32, kUint32, kFloat32, kFloat64 };

size_t ScalarSize(ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
    case ScalarType::kUint8:
      return 1;
    case ScalarType::kInt16:
    case ScalarType::kUint16:
      return 2;
    case ScalarType::kInt32:
    case ScalarType::kUint32:
    case ScalarType::kFloat32:
      return 4;
    case ScalarType::kFloat64:
      return 8;
  }
  return 0;
}

bool IsInteger(ScalarType type) {
  return type != ScalarType::kFloat32 && type != ScalarType::kFloat64;
}

template <typename T>
double Load(const char* bytes) {
  T value;
  std::memcpy(&value, bytes, sizeof(T));
  return static_cast<double>(value);
}

// A little-endian value at `bytes`; like the KITTI reader this assumes a
// little-endian host.
double DecodeScalar(const char* bytes, ScalarType type) {
  switch (type) {
    case ScalarType::kInt8:
      return Load<int8_t>(bytes);
    case ScalarType::kUint8:
      return Load<uint8_t>(bytes);
    case ScalarType::kInt16:
      return Load<int16_t>(bytes);
    case ScalarType::kUint16:
      return Load<uint16_t>(bytes);
    case ScalarType::kInt32:
      return Load<int32_t>(bytes);
    case ScalarType::kUint32:
      return Load<uint32_t>(bytes);
    case ScalarType::kFloat32:
      return Load<float>(bytes);
    case ScalarType::kFloat64:
      return Load<double>(bytes);
  }
  return 0;
}

// One field of a record: a PCD field (`count` values) or a PLY property
// (a scalar, or a list: a count of `list_count_type`, then that many values).
struct Property {
  std::string name;
  ScalarType type = ScalarType::kFloat32;
  size_t count = 1;
  bool is_list = false;
  ScalarType list_count_type = ScalarType::kUint8;
};

constexpr size_t kAbsent = static_cast<size_t>(-1);

// Indices of the properties a scan is made of.
struct XyziIndices {
  size_t x, y, z;
  size_t intensity;  // kAbsent if the file has none
  size_t red, green, blue, seen;  // kAbsent unless the file has all four
};

XyziIndices FindXyzi(const std::string& path, const std::vector<Property>& properties) {
  auto find = [&](const std::string& name) {
    for (size_t i = 0; i < properties.size(); ++i) {
      if (properties[i].name == name && !properties[i].is_list) return i;
    }
    return kAbsent;
  };
  auto require = [&](const std::string& name) {
    const size_t index = find(name);
    if (index == kAbsent) Fail(path, "no " + name + " field (x, y and z are required)");
    return index;
  };
  XyziIndices indices{require("x"), require("y"), require("z"), find("intensity"),
                      find("red"), find("green"), find("blue"), find("seen")};
  if (indices.red == kAbsent || indices.green == kAbsent || indices.blue == kAbsent ||
      indices.seen == kAbsent) {
    indices.red = indices.green = indices.blue = indices.seen = kAbsent;
  }
  return indices;
}

// A list's element count, read as a double from the file.
size_t ListCount(const std::string& path, double count) {
  // PLY's integer types hold at most 2^32 - 1.
  if (!(count >= 0) || count != std::floor(count) || count > 4294967295.0) {
    Fail(path, "malformed list count " + std::to_string(count));
  }
  return static_cast<size_t>(count);
}

// Walks the data section of a scan file record by record, ascii (one record
// per non-blank line) or binary (packed little-endian records).
class DataCursor {
 public:
  // The data start at byte `offset`, the line after line `header_lines`.
  DataCursor(const std::string& path, const std::string& text, size_t offset, size_t header_lines,
             bool binary)
      : path_(path),
        text_(text),
        lines_(text, offset, header_lines),
        pos_(offset),
        binary_(binary) {}

  // Reads the next record of `properties`, storing the first value of each
  // scalar property in `values`; false if the data end before the record does.
  bool Next(const std::vector<Property>& properties, double* values) {
    return binary_ ? NextBinary(properties, values) : NextAscii(properties, values);
  }

  // Binary data: how many records of `properties` the bytes left can hold
  // at most (each needs its fixed part: every non-list value and every list's
  // count), and whether that is exact (no lists). Ascii: no bound (max).
  // Throws for a record that needs no bytes (it would be read forever).
  std::pair<size_t, bool> MaxRecords(const std::vector<Property>& properties,
                                     const std::string& element) const {
    if (!binary_) return {std::numeric_limits<size_t>::max(), false};
    size_t fixed = 0;
    bool exact = true;
    for (const Property& property : properties) {
      const size_t bytes = property.is_list
                               ? ScalarSize(property.list_count_type)
                               : CheckedProduct(path_, property.count, ScalarSize(property.type),
                                                "the count of " + property.name + " times its size");
      exact = exact && !property.is_list;
      if (fixed > std::numeric_limits<size_t>::max() - bytes) {
        Fail(path_, "malformed header: the record of " + element + " is too large");
      }
      fixed += bytes;
    }
    if (fixed == 0) Fail(path_, "malformed header: the records of " + element + " hold no data");
    return {(text_.size() - pos_) / fixed, exact};
  }

 private:
  bool NextBinary(const std::vector<Property>& properties, double* values) {
    size_t pos = pos_;
    auto has = [&](size_t bytes) { return text_.size() - pos >= bytes; };
    for (size_t i = 0; i < properties.size(); ++i) {
      const Property& property = properties[i];
      size_t count = property.count;
      if (property.is_list) {
        const size_t count_size = ScalarSize(property.list_count_type);
        if (!has(count_size)) return false;
        count = ListCount(path_, DecodeScalar(text_.data() + pos, property.list_count_type));
        pos += count_size;
      }
      // The count checked against what is left before it is multiplied.
      if (count > (text_.size() - pos) / ScalarSize(property.type)) return false;
      const size_t bytes = count * ScalarSize(property.type);
      if (!property.is_list) values[i] = DecodeScalar(text_.data() + pos, property.type);
      pos += bytes;
    }
    pos_ = pos;
    return true;
  }

  bool NextAscii(const std::vector<Property>& properties, double* values) {
    std::string_view line;
    std::vector<std::string_view> tokens;
    do {
      if (!lines_.Next(&line)) return false;
      tokens = SplitWhitespace(line);
    } while (tokens.empty());
    size_t next = 0;
    auto number = [&]() {
      if (next == tokens.size()) {
        Fail(path_, "malformed record at line " + std::to_string(lines_.line_number()) +
                        ": fewer values than the header declares");
      }
      const std::string token(tokens[next++]);
      char* end = nullptr;
      const double value = std::strtod(token.c_str(), &end);
      if (end != token.c_str() + token.size()) {
        Fail(path_,
             "malformed number '" + token + "' at line " + std::to_string(lines_.line_number()));
      }
      return value;
    };
    for (size_t i = 0; i < properties.size(); ++i) {
      const Property& property = properties[i];
      const size_t count = property.is_list ? ListCount(path_, number()) : property.count;
      for (size_t k = 0; k < count; ++k) {
        const double value = number();
        // A float32 property holds a float: round as binary data would be.
        if (k == 0 && !property.is_list) {
          values[i] = property.type == ScalarType::kFloat32 ? static_cast<float>(value) : value;
        }
      }
    }
    if (next != tokens.size()) {
      Fail(path_, "malformed record at line " + std::to_string(lines_.line_number()) +
                      ": more values than the header declares");
    }
    return true;
  }

  const std::string& path_;
  const std::string& text_;
  LineCursor lines_;  // ascii
  size_t pos_;        // binary
  bool binary_;
};

// Reads `num_points` records of `properties` into a cloud.
PointCloud ReadPoints(const std::string& path, DataCursor* data,
                      const std::vector<Property>& properties, size_t num_points) {
  const XyziIndices xyzi = FindXyzi(path, properties);
  // A header's count is checked against the file before any record is read.
  const auto [max_records, exact] = data->MaxRecords(properties, "the points");
  if (num_points > max_records) {
    Fail(path, "truncated: header says " + std::to_string(num_points) + " points, file holds " +
                   (exact ? "" : "at most ") + std::to_string(max_records));
  }
  std::vector<double> values(properties.size());
  PointCloud cloud;
  for (size_t i = 0; i < num_points; ++i) {
    if (!data->Next(properties, values.data())) {
      Fail(path, "truncated: header says " + std::to_string(num_points) + " points, file holds " +
                     std::to_string(i));
    }
    cloud.points.emplace_back(values[xyzi.x], values[xyzi.y], values[xyzi.z]);
    if (xyzi.intensity != kAbsent) {
      cloud.intensities.push_back(static_cast<float>(values[xyzi.intensity]));
    }
    if (xyzi.red != kAbsent) {
      const auto byte = [&](size_t index) {
        const double v = values[index];
        return static_cast<uint8_t>(v >= 0 && v <= 255 ? v : (v > 255 ? 255 : 0));
      };
      cloud.colors.emplace_back(byte(xyzi.red), byte(xyzi.green), byte(xyzi.blue));
      cloud.seen.push_back(values[xyzi.seen] != 0 ? 1 : 0);
    }
  }
  return cloud;
}

// Points closer together than this in every axis are one point.
constexpr double kMinScanExtentM = 1e-3;

// Throws unless `cloud` (read with `stats`) has points left, and they span
// space: a scan whose points all coincide (a driver that wrote one value,
// zeros) is no scan, where it used to pass and then agree with nothing
// (issue 14, class 5).
void RequireFinitePoints(const std::string& path, const PointCloud& cloud,
                         const ScanReadStats& stats) {
  if (cloud.points.empty()) {
    Fail(path, "no finite points (" + std::to_string(stats.num_records) + " records, " +
                   std::to_string(stats.num_non_finite) + " non-finite)");
  }
  Eigen::Vector3d low = cloud.points[0], high = cloud.points[0];
  for (const Eigen::Vector3d& p : cloud.points) {
    low = low.cwiseMin(p);
    high = high.cwiseMax(p);
  }
  if ((high - low).maxCoeff() < kMinScanExtentM) {
    std::ostringstream where;
    where << "(" << low.x() << ", " << low.y() << ", " << low.z() << ")";
    Fail(path, "all " + std::to_string(cloud.points.size()) + " finite points lie within 1 mm "
               "of " + where.str() + "; a LiDAR scan spans space (was it written by a driver "
               "that returned one value?)");
  }
}

// Drops non-finite points, fills `stats` and requires points to be left.
PointCloud FinishScan(const std::string& path, PointCloud cloud, ScanReadStats* stats) {
  ScanReadStats read_stats;
  read_stats.num_records = cloud.size();
  read_stats.num_non_finite = RemoveNonFinitePoints(&cloud);
  if (stats) *stats = read_stats;
  RequireFinitePoints(path, cloud, read_stats);
  return cloud;
}

// ----------------------------------------------------------------------------
// Reading: format specifics.

// A PCD field's TYPE (F, I or U) and SIZE in bytes.
ScalarType PcdScalarType(const std::string& path, const std::string& field, std::string_view type,
                         size_t size) {
  if (type == "F" && size == 4) return ScalarType::kFloat32;
  if (type == "F" && size == 8) return ScalarType::kFloat64;
  if (type == "I" && size == 1) return ScalarType::kInt8;
  if (type == "I" && size == 2) return ScalarType::kInt16;
  if (type == "I" && size == 4) return ScalarType::kInt32;
  if (type == "U" && size == 1) return ScalarType::kUint8;
  if (type == "U" && size == 2) return ScalarType::kUint16;
  if (type == "U" && size == 4) return ScalarType::kUint32;
  Fail(path, "unsupported TYPE " + std::string(type) + " with SIZE " + std::to_string(size) +
                 " for field " + field);
}

// A PLY property type name (PLY 1.0 names and their sized aliases).
ScalarType PlyScalarType(const std::string& path, std::string_view name) {
  static const std::map<std::string_view, ScalarType> kTypes = {
      {"char", ScalarType::kInt8},      {"int8", ScalarType::kInt8},
      {"uchar", ScalarType::kUint8},    {"uint8", ScalarType::kUint8},
      {"short", ScalarType::kInt16},    {"int16", ScalarType::kInt16},
      {"ushort", ScalarType::kUint16},  {"uint16", ScalarType::kUint16},
      {"int", ScalarType::kInt32},      {"int32", ScalarType::kInt32},
      {"uint", ScalarType::kUint32},    {"uint32", ScalarType::kUint32},
      {"float", ScalarType::kFloat32},  {"float32", ScalarType::kFloat32},
      {"double", ScalarType::kFloat64}, {"float64", ScalarType::kFloat64}};
  const auto it = kTypes.find(name);
  if (it == kTypes.end()) Fail(path, "unknown PLY property type '" + std::string(name) + "'");
  return it->second;
}

struct PlyElement {
  std::string name;
  size_t count = 0;
  std::vector<Property> properties;
};

std::string AtLine(const LineCursor& lines) {
  return " at line " + std::to_string(lines.line_number());
}

}  // namespace

void WritePcd(const std::string& path, const PointCloud& cloud, PcdEncoding encoding) {
  WriteThroughTempFile(path, "PCD", [&](std::ostream& out) {
    const size_t n = cloud.points.size();
    out << "# .PCD v0.7 - Point Cloud Data file format\n"
        << "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\n"
        << "COUNT 1 1 1 1\nWIDTH " << n << "\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\n"
        << "POINTS " << n << "\nDATA " << (encoding == PcdEncoding::kBinary ? "binary" : "ascii")
        << "\n";
    if (encoding == PcdEncoding::kBinary) {
      WriteXyziBinary(out, cloud);
    } else {
      WriteXyziAscii(out, cloud);
    }
  });
}

// x y z intensity (float32), red green blue seen (uint8) per point.
void WriteXyziRgbBinary(std::ostream& out, const PointCloud& cloud) {
  std::string record(4 * sizeof(float) + 4, '\0');
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    const float xyzi[4] = {static_cast<float>(cloud.points[i].x()),
                           static_cast<float>(cloud.points[i].y()),
                           static_cast<float>(cloud.points[i].z()), IntensityOrZero(cloud, i)};
    std::memcpy(record.data(), xyzi, sizeof(xyzi));
    for (int c = 0; c < 3; ++c) record[sizeof(xyzi) + c] = static_cast<char>(cloud.colors[i][c]);
    record[sizeof(xyzi) + 3] = static_cast<char>(cloud.seen[i]);
    out.write(record.data(), static_cast<std::streamsize>(record.size()));
  }
}

void WriteXyziRgbAscii(std::ostream& out, const PointCloud& cloud) {
  char line[160];
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    std::snprintf(line, sizeof(line), "%.9g %.9g %.9g %.9g %d %d %d %d\n",
                  static_cast<float>(cloud.points[i].x()), static_cast<float>(cloud.points[i].y()),
                  static_cast<float>(cloud.points[i].z()), IntensityOrZero(cloud, i),
                  cloud.colors[i][0], cloud.colors[i][1], cloud.colors[i][2], cloud.seen[i]);
    out << line;
  }
}

void WritePly(const std::string& path, const PointCloud& cloud, bool binary) {
  const bool colors = cloud.has_colors();
  WriteThroughTempFile(path, "PLY", [&](std::ostream& out) {
    out << "ply\nformat " << (binary ? "binary_little_endian" : "ascii") << " 1.0\n"
        << "comment colmap-lidar scan\n";
    if (colors) {
      out << "comment red green blue: the colour of the nearest image that sees the point; "
             "seen 0: no image sees it (its intensity as grey)\n";
    }
    out << "element vertex " << cloud.points.size() << "\n"
        << "property float x\nproperty float y\nproperty float z\n"
        << "property float intensity\n";
    if (colors) {
      out << "property uchar red\nproperty uchar green\nproperty uchar blue\n"
          << "property uchar seen\n";
    }
    out << "end_header\n";
    if (binary) {
      colors ? WriteXyziRgbBinary(out, cloud) : WriteXyziBinary(out, cloud);
    } else {
      colors ? WriteXyziRgbAscii(out, cloud) : WriteXyziAscii(out, cloud);
    }
  });
}

PointCloud ReadPcd(const std::string& path, ScanReadStats* stats) {
  const std::string text = ReadWholeFile(path, "PCD");
  // Header keyword -> its values, up to and including DATA.
  std::map<std::string, std::vector<std::string_view>> header;
  LineCursor lines(text);
  std::string_view line;
  while (header.count("DATA") == 0) {
    if (!lines.Next(&line)) Fail(path, "missing header line DATA (not a PCD file?)");
    std::vector<std::string_view> tokens = SplitWhitespace(line);
    if (tokens.empty() || tokens[0][0] == '#') continue;
    const std::string keyword(tokens[0]);
    static const char* const kKeywords[] = {"VERSION", "FIELDS", "SIZE",      "TYPE",   "COUNT",
                                            "WIDTH",   "HEIGHT", "VIEWPOINT", "POINTS", "DATA"};
    if (std::find(std::begin(kKeywords), std::end(kKeywords), keyword) == std::end(kKeywords)) {
      Fail(path, "unknown PCD header line '" + std::string(line) + "'" + AtLine(lines));
    }
    if (!header.emplace(keyword, std::vector<std::string_view>(tokens.begin() + 1, tokens.end()))
             .second) {
      Fail(path, "repeated PCD header line " + keyword + AtLine(lines));
    }
  }
  auto values = [&](const std::string& keyword) -> const std::vector<std::string_view>& {
    const auto it = header.find(keyword);
    if (it == header.end()) Fail(path, "missing header line " + keyword);
    return it->second;
  };
  auto single_count = [&](const std::string& keyword) {
    const std::vector<std::string_view>& value = values(keyword);
    if (value.size() != 1) Fail(path, "malformed header line " + keyword + ": expected one value");
    return ParseCount(path, value[0], keyword);
  };

  // Fields; COUNT may be left out (one value per field).
  const std::vector<std::string_view>& names = values("FIELDS");
  const std::vector<std::string_view>& sizes = values("SIZE");
  const std::vector<std::string_view>& types = values("TYPE");
  const std::vector<std::string_view> counts =
      header.count("COUNT") ? header.at("COUNT") : std::vector<std::string_view>(names.size(), "1");
  for (const auto& [keyword, list] :
       {std::pair{"SIZE", &sizes}, std::pair{"TYPE", &types}, std::pair{"COUNT", &counts}}) {
    if (list->size() != names.size()) {
      Fail(path, "malformed header: " + std::to_string(names.size()) + " FIELDS but " +
                     std::to_string(list->size()) + " " + keyword + " values");
    }
  }
  std::vector<Property> fields(names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    fields[i].name = std::string(names[i]);
    fields[i].type = PcdScalarType(path, fields[i].name, types[i],
                                   ParseCount(path, sizes[i], "SIZE of " + fields[i].name));
    fields[i].count = ParseCount(path, counts[i], "COUNT of " + fields[i].name);
    if (fields[i].count == 0) Fail(path, "malformed header: COUNT of " + fields[i].name + " is 0");
  }

  const size_t width = single_count("WIDTH");
  const size_t height = single_count("HEIGHT");
  const size_t num_points = single_count("POINTS");
  if (CheckedProduct(path, width, height, "WIDTH*HEIGHT") != num_points) {
    Fail(path, "header mismatch: POINTS " + std::to_string(num_points) + " but WIDTH*HEIGHT " +
                   std::to_string(width) + "*" + std::to_string(height));
  }

  const std::vector<std::string_view>& data = values("DATA");
  const std::string encoding = data.size() == 1 ? std::string(data[0]) : "";
  if (encoding == "binary_compressed") {
    Fail(path, "unsupported DATA binary_compressed (only ascii and binary PCD are read)");
  }
  if (encoding != "ascii" && encoding != "binary") {
    Fail(path, "unknown DATA '" + encoding + "' (expected ascii or binary)");
  }
  DataCursor cursor(path, text, lines.pos(), lines.line_number(), encoding == "binary");
  return FinishScan(path, ReadPoints(path, &cursor, fields, num_points), stats);
}

PointCloud ReadPly(const std::string& path, ScanReadStats* stats) {
  const std::string text = ReadWholeFile(path, "PLY");
  LineCursor lines(text);
  std::string_view line;
  if (!lines.Next(&line) || line != "ply") {
    Fail(path, "missing header line 'ply' (not a PLY file?)");
  }
  std::string format;
  std::vector<PlyElement> elements;
  for (bool end_header = false; !end_header;) {
    if (!lines.Next(&line)) Fail(path, "missing header line end_header");
    const std::vector<std::string_view> tokens = SplitWhitespace(line);
    if (tokens.empty() || tokens[0] == "comment" || tokens[0] == "obj_info") continue;
    const std::string_view keyword = tokens[0];
    if (keyword == "format" && tokens.size() == 3) {
      if (tokens[2] != "1.0") Fail(path, "unsupported PLY version " + std::string(tokens[2]));
      format = std::string(tokens[1]);
    } else if (keyword == "element" && tokens.size() == 3) {
      elements.push_back(
          {std::string(tokens[1]), ParseCount(path, tokens[2], "element count"), {}});
    } else if (keyword == "property" && !elements.empty() &&
               (tokens.size() == 3 || (tokens.size() == 5 && tokens[1] == "list"))) {
      Property property;
      property.name = std::string(tokens.back());
      property.type = PlyScalarType(path, tokens[tokens.size() - 2]);
      if (tokens.size() == 5) {
        property.is_list = true;
        property.list_count_type = PlyScalarType(path, tokens[2]);
        if (!IsInteger(property.list_count_type)) {
          Fail(path, "list count type of " + property.name + " is not an integer type");
        }
      }
      elements.back().properties.push_back(property);
    } else if (keyword == "end_header" && tokens.size() == 1) {
      end_header = true;
    } else {
      Fail(path, "malformed PLY header line '" + std::string(line) + "'" + AtLine(lines));
    }
  }
  if (format.empty()) Fail(path, "missing header line format");
  if (format == "binary_big_endian") {
    Fail(path, "unsupported PLY format binary_big_endian (only ascii and binary_little_endian)");
  }
  if (format != "ascii" && format != "binary_little_endian") {
    Fail(path, "unknown PLY format '" + format + "'");
  }
  const auto vertex = std::find_if(elements.begin(), elements.end(),
                                   [](const PlyElement& e) { return e.name == "vertex"; });
  if (vertex == elements.end()) Fail(path, "no vertex element");

  for (const PlyElement& element : elements) {
    if (element.count > 0 && element.properties.empty()) {
      Fail(path, "malformed header: element " + element.name + " has " +
                     std::to_string(element.count) + " records but no properties");
    }
  }

  DataCursor cursor(path, text, lines.pos(), lines.line_number(), format != "ascii");
  // Elements are stored one after another: skip those before the vertices.
  for (auto element = elements.begin(); element != vertex; ++element) {
    const auto [max_records, exact] = cursor.MaxRecords(element->properties, element->name);
    if (element->count > max_records) {
      Fail(path, "truncated: element " + element->name + " has " +
                     std::to_string(element->count) + " records, the file holds " +
                     (exact ? "" : "at most ") + std::to_string(max_records));
    }
    std::vector<double> values(element->properties.size());
    for (size_t i = 0; i < element->count; ++i) {
      if (!cursor.Next(element->properties, values.data())) {
        Fail(path, "truncated: element " + element->name + " ends after " + std::to_string(i) +
                       " of " + std::to_string(element->count) + " records");
      }
    }
  }
  return FinishScan(path, ReadPoints(path, &cursor, vertex->properties, vertex->count), stats);
}

PointCloud ReadScan(const std::string& path, ScanReadStats* stats) {
  std::string extension = std::filesystem::path(path).extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (extension == ".pcd") return ReadPcd(path, stats);
  if (extension == ".ply") return ReadPly(path, stats);
  if (extension == ".bin") {
    ScanReadStats read_stats;
    PointCloud cloud = ReadKittiScan(path, &read_stats);
    if (stats) *stats = read_stats;
    RequireFinitePoints(path, cloud, read_stats);
    return cloud;
  }
  Fail(path, "unknown scan extension '" + extension + "' (expected .pcd, .ply or .bin)");
}

}  // namespace colmap_lidar
