#include "colmap_ext/sparse_model.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <locale>
#include <random>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <system_error>
#include <type_traits>

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;

// COLMAP's SensorType (src/colmap/util/types.h): INVALID = -1, CAMERA = 0,
// IMU = 1. Only cameras are supported here.
constexpr int32_t kSensorTypeCamera = 0;
constexpr const char* kSensorTypeCameraName = "CAMERA";

constexpr const char* kCamerasBin = "cameras.bin";
constexpr const char* kImagesBin = "images.bin";
constexpr const char* kPoints3DBin = "points3D.bin";
constexpr const char* kRigsBin = "rigs.bin";
constexpr const char* kFramesBin = "frames.bin";
constexpr const char* kCamerasTxt = "cameras.txt";
constexpr const char* kImagesTxt = "images.txt";
constexpr const char* kPoints3DTxt = "points3D.txt";
constexpr const char* kRigsTxt = "rigs.txt";
constexpr const char* kFramesTxt = "frames.txt";

std::string JoinPath(const std::string& folder, const char* name) {
  return (fs::path(folder) / name).string();
}

double MeanOrZero(size_t sum, size_t count) {
  return count == 0 ? 0.0
                    : static_cast<double>(sum) / static_cast<double>(count);
}

Rigid3d RigidFromRawParams(const double p[7]) {
  // No normalisation: the stored values are kept bit for bit.
  return Rigid3d(Eigen::Quaterniond(p[0], p[1], p[2], p[3]),
                 Eigen::Vector3d(p[4], p[5], p[6]));
}

void CheckImageName(const Image& image) {
  if (image.name.empty() ||
      image.name.find_first_of(std::string("\0\n\r", 3)) != std::string::npos) {
    throw std::runtime_error(
        "image " + std::to_string(image.image_id) +
        " has an empty name or one with NUL / line breaks");
  }
}

uint32_t CameraIdOfImage(const SparseModel& model, const Frame& frame,
                         uint32_t image_id) {
  const auto it = model.images.find(image_id);
  if (it == model.images.end()) {
    throw std::runtime_error("frame " + std::to_string(frame.frame_id) +
                             " refers to missing image " +
                             std::to_string(image_id));
  }
  return it->second.camera_id;
}

// ---------------------------------------------------------------------------
// Binary files: little-endian, independent of the host's byte order.

template <typename T>
using BitsOf =
    std::conditional_t<sizeof(T) == 1, uint8_t,
                       std::conditional_t<sizeof(T) == 4, uint32_t, uint64_t>>;

template <typename T>
void EncodeLittleEndian(T value, char* out) {
  static_assert(sizeof(T) == 1 || sizeof(T) == 4 || sizeof(T) == 8);
  BitsOf<T> bits;
  std::memcpy(&bits, &value, sizeof(T));
  for (size_t i = 0; i < sizeof(T); ++i) {
    out[i] = static_cast<char>((bits >> (8 * i)) & 0xFF);
  }
}

template <typename T>
T DecodeLittleEndian(const char* in) {
  static_assert(sizeof(T) == 1 || sizeof(T) == 4 || sizeof(T) == 8);
  BitsOf<T> bits = 0;
  for (size_t i = 0; i < sizeof(T); ++i) {
    bits |= static_cast<BitsOf<T>>(static_cast<unsigned char>(in[i]))
            << (8 * i);
  }
  T value;
  std::memcpy(&value, &bits, sizeof(T));
  return value;
}

// Reads a binary file value by value. Every read is checked against the file
// size, so a truncated or corrupt file fails with a message naming the file,
// the record being read (see SetRecord) and the offset.
class BinaryReader {
 public:
  explicit BinaryReader(const std::string& file)
      : file_(file), stream_(file, std::ios::binary) {
    if (!stream_) throw std::runtime_error(file + ": cannot open");
    stream_.seekg(0, std::ios::end);
    const std::streamoff size = stream_.tellg();
    stream_.seekg(0, std::ios::beg);
    if (size < 0 || !stream_) throw std::runtime_error(file + ": cannot read");
    size_ = static_cast<uint64_t>(size);
  }

  void SetRecord(std::string record) { record_ = std::move(record); }

  template <typename T>
  T Read() {
    char bytes[sizeof(T)];
    ReadBytes(bytes, sizeof(T));
    return DecodeLittleEndian<T>(bytes);
  }

  Rigid3d ReadRigid() {
    double p[7];
    for (double& v : p) v = Read<double>();
    return RigidFromRawParams(p);
  }

  bool ReadBool() {
    const uint8_t value = Read<uint8_t>();
    if (value > 1) Fail("invalid boolean " + std::to_string(value));
    return value == 1;
  }

  // A NUL-terminated string.
  std::string ReadString() {
    std::string value;
    std::getline(stream_, value, '\0');
    if (stream_.eof() || !stream_) {
      Fail("truncated",
           "unterminated string at offset " + std::to_string(offset_));
    }
    offset_ += value.size() + 1;
    return value;
  }

  // A count of records that take at least `min_bytes` each; fails if that
  // many cannot fit in the rest of the file (never allocate for a corrupt
  // count).
  uint64_t ReadCount(uint64_t min_bytes, const std::string& what) {
    const uint64_t count = Read<uint64_t>();
    CheckCount(count, min_bytes, what);
    return count;
  }

  void CheckCount(uint64_t count, uint64_t min_bytes,
                  const std::string& what) const {
    const uint64_t remaining = size_ - offset_;
    if (count > remaining / min_bytes) {
      Fail("truncated or corrupt",
           std::to_string(count) + " " + what + " need at least " +
               std::to_string(min_bytes) + " bytes each but only " +
               std::to_string(remaining) + " bytes remain");
    }
  }

  void ExpectEnd() {
    SetRecord("end of file");
    if (offset_ != size_) {
      Fail("corrupt", std::to_string(size_ - offset_) +
                          " unexpected bytes after the last record");
    }
  }

  // "<file>: <what> in <record>[: <details>]".
  [[noreturn]] void Fail(const std::string& what,
                         const std::string& details = "") const {
    std::string message = file_ + ": " + what + " in " + record_;
    if (!details.empty()) message += ": " + details;
    throw std::runtime_error(message);
  }

 private:
  void ReadBytes(char* out, uint64_t n) {
    if (n > size_ - offset_) {
      Fail("truncated", "needed " + std::to_string(n) + " bytes at offset " +
                            std::to_string(offset_) + ", file has " +
                            std::to_string(size_) + " bytes");
    }
    if (!stream_.read(out, static_cast<std::streamsize>(n))) {
      Fail("read error", "at offset " + std::to_string(offset_));
    }
    offset_ += n;
  }

  std::string file_;
  std::ifstream stream_;
  uint64_t size_ = 0;
  uint64_t offset_ = 0;
  std::string record_ = "header";
};

// "camera 3 of 10".
std::string RecordName(const char* kind, uint64_t index, uint64_t count) {
  return std::string(kind) + " " + std::to_string(index + 1) + " of " +
         std::to_string(count);
}

class BinaryWriter {
 public:
  explicit BinaryWriter(const std::string& file)
      : file_(file), stream_(file, std::ios::binary | std::ios::trunc) {
    if (!stream_) throw std::runtime_error(file + ": cannot create");
  }

  template <typename T>
  void Write(T value) {
    char bytes[sizeof(T)];
    EncodeLittleEndian(value, bytes);
    stream_.write(bytes, sizeof(T));
  }

  void WriteRigid(const Rigid3d& transform) {
    const Vector7d params = transform.ToParams();
    for (int i = 0; i < 7; ++i) Write<double>(params[i]);
  }

  void WriteString(const std::string& value) {
    stream_.write(value.c_str(),
                  static_cast<std::streamsize>(value.size() + 1));
  }

  // Flushes and checks that every byte reached the file (disk full, I/O
  // errors).
  void Close() {
    stream_.close();
    if (stream_.fail()) throw std::runtime_error(file_ + ": write failed");
  }

 private:
  std::string file_;
  std::ofstream stream_;
};

// Minimum record sizes, for the plausibility check of counts.
constexpr uint64_t kMinCameraBytes = 4 + 4 + 8 + 8;
constexpr uint64_t kMinImageBytes = 4 + 7 * 8 + 4 + 1 + 8;
constexpr uint64_t kPoint2DBytes = 8 + 8 + 8;
constexpr uint64_t kMinPoint3DBytes = 8 + 3 * 8 + 3 + 8 + 8;
constexpr uint64_t kTrackElementBytes = 4 + 4;
constexpr uint64_t kMinRigBytes = 4 + 4 + 4 + 4;
constexpr uint64_t kMinRigSensorBytes = 4 + 4 + 1;
constexpr uint64_t kMinFrameBytes = 4 + 4 + 7 * 8 + 4;
constexpr uint64_t kFrameDataBytes = 4 + 4 + 8;

void WriteCamerasBinary(const SparseModel& model, const std::string& file) {
  BinaryWriter out(file);
  out.Write<uint64_t>(model.cameras.size());
  for (const auto& [camera_id, camera] : model.cameras) {
    camera.CheckParams();
    out.Write<uint32_t>(camera_id);
    out.Write<int32_t>(static_cast<int32_t>(camera.model_id));
    out.Write<uint64_t>(camera.width);
    out.Write<uint64_t>(camera.height);
    for (const double param : camera.params) out.Write<double>(param);
  }
  out.Close();
}

void WriteImagesBinary(const SparseModel& model, const std::string& file) {
  BinaryWriter out(file);
  out.Write<uint64_t>(model.images.size());
  for (const auto& [image_id, image] : model.images) {
    CheckImageName(image);
    out.Write<uint32_t>(image_id);
    out.WriteRigid(image.cam_from_world);
    out.Write<uint32_t>(image.camera_id);
    out.WriteString(image.name);
    out.Write<uint64_t>(image.points2D.size());
    for (const Point2D& point : image.points2D) {
      out.Write<double>(point.xy.x());
      out.Write<double>(point.xy.y());
      out.Write<uint64_t>(point.point3D_id);
    }
  }
  out.Close();
}

void WritePoints3DBinary(const SparseModel& model, const std::string& file) {
  BinaryWriter out(file);
  out.Write<uint64_t>(model.points3D.size());
  for (const auto& [point3D_id, point] : model.points3D) {
    out.Write<uint64_t>(point3D_id);
    for (int i = 0; i < 3; ++i) out.Write<double>(point.xyz[i]);
    for (int i = 0; i < 3; ++i) out.Write<uint8_t>(point.color[i]);
    out.Write<double>(point.error);
    out.Write<uint64_t>(point.track.size());
    for (const TrackElement& element : point.track) {
      out.Write<uint32_t>(element.image_id);
      out.Write<uint32_t>(element.point2D_idx);
    }
  }
  out.Close();
}

// Rigs and frames are written in the model's order (COLMAP sorts rigs and
// frames by id, sensors and frame data by (type, id)); COLMAP reads any order.
void WriteRigsBinary(const SparseModel& model, const std::string& file) {
  BinaryWriter out(file);
  out.Write<uint64_t>(model.rigs.size());
  for (const Rig& rig : model.rigs) {
    out.Write<uint32_t>(rig.rig_id);
    out.Write<uint32_t>(static_cast<uint32_t>(rig.sensors.size() + 1));
    out.Write<int32_t>(kSensorTypeCamera);
    out.Write<uint32_t>(rig.ref_camera_id);
    for (const RigSensor& sensor : rig.sensors) {
      out.Write<int32_t>(kSensorTypeCamera);
      out.Write<uint32_t>(sensor.camera_id);
      out.Write<uint8_t>(sensor.has_pose ? 1 : 0);
      if (sensor.has_pose) out.WriteRigid(sensor.sensor_from_rig);
    }
  }
  out.Close();
}

void WriteFramesBinary(const SparseModel& model, const std::string& file) {
  BinaryWriter out(file);
  out.Write<uint64_t>(model.frames.size());
  for (const Frame& frame : model.frames) {
    out.Write<uint32_t>(frame.frame_id);
    out.Write<uint32_t>(frame.rig_id);
    out.WriteRigid(frame.rig_from_world);
    out.Write<uint32_t>(static_cast<uint32_t>(frame.image_ids.size()));
    for (const uint32_t image_id : frame.image_ids) {
      out.Write<int32_t>(kSensorTypeCamera);
      out.Write<uint32_t>(CameraIdOfImage(model, frame, image_id));
      out.Write<uint64_t>(image_id);
    }
  }
  out.Close();
}

std::vector<Rig> ReadRigsBinary(const std::string& file) {
  BinaryReader in(file);
  const uint64_t num_rigs = in.ReadCount(kMinRigBytes, "rigs");
  std::vector<Rig> rigs;
  rigs.reserve(num_rigs);
  for (uint64_t i = 0; i < num_rigs; ++i) {
    in.SetRecord(RecordName("rig", i, num_rigs));
    Rig rig;
    rig.rig_id = in.Read<uint32_t>();
    in.SetRecord(RecordName("rig", i, num_rigs) + " (rig_id " +
                 std::to_string(rig.rig_id) + ")");
    const uint32_t num_sensors = in.Read<uint32_t>();
    if (num_sensors == 0) in.Fail("unsupported rig without sensors");
    const auto read_camera_id = [&in]() {
      const int32_t type = in.Read<int32_t>();
      if (type != kSensorTypeCamera) {
        in.Fail("unsupported sensor type " + std::to_string(type));
      }
      return in.Read<uint32_t>();
    };
    rig.ref_camera_id = read_camera_id();
    in.CheckCount(num_sensors - 1, kMinRigSensorBytes, "sensors");
    rig.sensors.resize(num_sensors - 1);
    for (RigSensor& sensor : rig.sensors) {
      sensor.camera_id = read_camera_id();
      sensor.has_pose = in.ReadBool();
      if (sensor.has_pose) sensor.sensor_from_rig = in.ReadRigid();
    }
    rigs.push_back(std::move(rig));
  }
  in.ExpectEnd();
  return rigs;
}

std::vector<Frame> ReadFramesBinary(const std::string& file) {
  BinaryReader in(file);
  const uint64_t num_frames = in.ReadCount(kMinFrameBytes, "frames");
  std::vector<Frame> frames;
  frames.reserve(num_frames);
  for (uint64_t i = 0; i < num_frames; ++i) {
    in.SetRecord(RecordName("frame", i, num_frames));
    Frame frame;
    frame.frame_id = in.Read<uint32_t>();
    in.SetRecord(RecordName("frame", i, num_frames) + " (frame_id " +
                 std::to_string(frame.frame_id) + ")");
    frame.rig_id = in.Read<uint32_t>();
    frame.rig_from_world = in.ReadRigid();
    const uint32_t num_data = in.Read<uint32_t>();
    in.CheckCount(num_data, kFrameDataBytes, "data ids");
    frame.image_ids.reserve(num_data);
    for (uint32_t j = 0; j < num_data; ++j) {
      const int32_t type = in.Read<int32_t>();
      if (type != kSensorTypeCamera) {
        in.Fail("unsupported sensor type " + std::to_string(type));
      }
      in.Read<uint32_t>();  // camera id; implied by the image
      const uint64_t image_id = in.Read<uint64_t>();
      if (image_id > std::numeric_limits<uint32_t>::max()) {
        in.Fail("image id " + std::to_string(image_id) + " out of range");
      }
      frame.image_ids.push_back(static_cast<uint32_t>(image_id));
    }
    frames.push_back(std::move(frame));
  }
  in.ExpectEnd();
  return frames;
}

// ---------------------------------------------------------------------------
// Text files.

class TextWriter {
 public:
  explicit TextWriter(const std::string& file)
      : file_(file), stream_(file, std::ios::trunc) {
    if (!stream_) throw std::runtime_error(file + ": cannot create");
    stream_.imbue(std::locale::classic());
    // 17 significant digits make every double round-trip exactly.
    stream_.precision(17);
  }

  std::ostream& stream() { return stream_; }

  void WriteRigid(const Rigid3d& transform) {
    const Vector7d params = transform.ToParams();
    for (int i = 0; i < 7; ++i) stream_ << ' ' << params[i];
  }

  void Close() {
    stream_.close();
    if (stream_.fail()) throw std::runtime_error(file_ + ": write failed");
  }

 private:
  std::string file_;
  std::ofstream stream_;
};

// Reads a text file line by line, counting lines for error messages.
class TextReader {
 public:
  explicit TextReader(const std::string& file) : file_(file), stream_(file) {
    if (!stream_) throw std::runtime_error(file + ": cannot open");
  }

  // The next line that is neither blank nor a comment; false at the end.
  bool NextDataLine(std::string* line) {
    while (NextLine(line)) {
      const size_t first = line->find_first_not_of(" \t");
      if (first != std::string::npos && (*line)[first] != '#') return true;
    }
    return false;
  }

  // The next line, whatever it holds (without a trailing '\r'); false at the
  // end.
  bool NextLine(std::string* line) {
    if (!std::getline(stream_, *line)) {
      if (stream_.bad()) {
        throw std::runtime_error(file_ + ": read error after line " +
                                 std::to_string(line_number_));
      }
      return false;
    }
    ++line_number_;
    if (!line->empty() && line->back() == '\r') line->pop_back();
    return true;
  }

  // "<file>:<line>: <message>".
  [[noreturn]] void Fail(const std::string& message) const {
    throw std::runtime_error(file_ + ":" + std::to_string(line_number_) + ": " +
                             message);
  }

 private:
  std::string file_;
  std::ifstream stream_;
  size_t line_number_ = 0;
};

// Whitespace-separated fields of one line, parsed in order.
class LineParser {
 public:
  LineParser(const TextReader& reader, std::string_view line)
      : reader_(reader), line_(line) {}

  bool AtEnd() {
    SkipSpace();
    return pos_ == line_.size();
  }

  std::string_view NextToken(const char* what) {
    SkipSpace();
    if (pos_ == line_.size()) reader_.Fail("missing " + std::string(what));
    const size_t begin = pos_;
    while (pos_ < line_.size() && !IsSpace(line_[pos_])) ++pos_;
    return line_.substr(begin, pos_ - begin);
  }

  template <typename T>
  T Next(const char* what) {
    const std::string_view token = NextToken(what);
    T value{};
    const auto [end, ec] =
        std::from_chars(token.data(), token.data() + token.size(), value);
    if (ec != std::errc() || end != token.data() + token.size()) {
      reader_.Fail("invalid " + std::string(what) + " '" + std::string(token) +
                   "'");
    }
    return value;
  }

  bool NextBool(const char* what) {
    const std::string_view token = NextToken(what);
    if (token != "0" && token != "1") {
      reader_.Fail("invalid " + std::string(what) + " '" + std::string(token) +
                   "' (expected 0 or 1)");
    }
    return token == "1";
  }

  // A POINT3D_ID, where -1 means none.
  uint64_t NextPoint3DId() {
    SkipSpace();
    if (line_.substr(pos_, 2) == "-1" &&
        (pos_ + 2 == line_.size() || IsSpace(line_[pos_ + 2]))) {
      pos_ += 2;
      return kInvalidPoint3DId;
    }
    return Next<uint64_t>("POINT3D_ID");
  }

  Rigid3d NextRigid() {
    static const char* const kNames[7] = {"QW", "QX", "QY", "QZ",
                                          "TX", "TY", "TZ"};
    double p[7];
    for (int i = 0; i < 7; ++i) p[i] = Next<double>(kNames[i]);
    return RigidFromRawParams(p);
  }

  // A camera given as SENSOR_TYPE SENSOR_ID.
  uint32_t NextCameraSensor() {
    const std::string_view type = NextToken("SENSOR_TYPE");
    if (type != kSensorTypeCameraName) {
      reader_.Fail("unsupported sensor type '" + std::string(type) + "'");
    }
    return Next<uint32_t>("SENSOR_ID");
  }

  // The rest of the line without surrounding whitespace (image names may
  // contain spaces).
  std::string Rest(const char* what) {
    SkipSpace();
    size_t end = line_.size();
    while (end > pos_ && IsSpace(line_[end - 1])) --end;
    if (end == pos_) reader_.Fail("missing " + std::string(what));
    std::string rest(line_.substr(pos_, end - pos_));
    pos_ = line_.size();
    return rest;
  }

  void ExpectEnd() {
    if (!AtEnd()) {
      reader_.Fail("unexpected extra fields '" +
                   std::string(line_.substr(pos_)) + "'");
    }
  }

 private:
  static bool IsSpace(char c) { return c == ' ' || c == '\t'; }

  void SkipSpace() {
    while (pos_ < line_.size() && IsSpace(line_[pos_])) ++pos_;
  }

  const TextReader& reader_;
  std::string_view line_;
  size_t pos_ = 0;
};

void WriteCamerasText(const SparseModel& model, const std::string& file) {
  TextWriter out(file);
  std::ostream& s = out.stream();
  s << "# Camera list with one line of data per camera:\n"
    << "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n"
    << "# Number of cameras: " << model.cameras.size() << '\n';
  for (const auto& [camera_id, camera] : model.cameras) {
    camera.CheckParams();
    s << camera_id << ' ' << camera.ModelName() << ' ' << camera.width << ' '
      << camera.height;
    for (const double param : camera.params) s << ' ' << param;
    s << '\n';
  }
  out.Close();
}

void WriteImagesText(const SparseModel& model, const std::string& file) {
  TextWriter out(file);
  std::ostream& s = out.stream();
  s << "# Image list with two lines of data per image:\n"
    << "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
    << "#   POINTS2D[] as (X, Y, POINT3D_ID)\n"
    << "# Number of images: " << model.images.size()
    << ", mean observations per image: "
    << MeanOrZero(model.NumObservations(), model.images.size()) << '\n';
  for (const auto& [image_id, image] : model.images) {
    CheckImageName(image);
    s << image_id;
    out.WriteRigid(image.cam_from_world);
    s << ' ' << image.camera_id << ' ' << image.name << '\n';
    for (size_t i = 0; i < image.points2D.size(); ++i) {
      const Point2D& point = image.points2D[i];
      if (i > 0) s << ' ';
      s << point.xy.x() << ' ' << point.xy.y() << ' ';
      if (point.HasPoint3D()) {
        s << point.point3D_id;
      } else {
        s << "-1";
      }
    }
    s << '\n';
  }
  out.Close();
}

void WritePoints3DText(const SparseModel& model, const std::string& file) {
  TextWriter out(file);
  std::ostream& s = out.stream();
  s << "# 3D point list with one line of data per point:\n"
    << "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, "
       "POINT2D_IDX)\n"
    << "# Number of points: " << model.points3D.size()
    << ", mean track length: "
    << MeanOrZero(model.NumObservations(), model.points3D.size()) << '\n';
  for (const auto& [point3D_id, point] : model.points3D) {
    s << point3D_id << ' ' << point.xyz.x() << ' ' << point.xyz.y() << ' '
      << point.xyz.z() << ' ' << static_cast<int>(point.color[0]) << ' '
      << static_cast<int>(point.color[1]) << ' '
      << static_cast<int>(point.color[2]) << ' ' << point.error;
    for (const TrackElement& element : point.track) {
      s << ' ' << element.image_id << ' ' << element.point2D_idx;
    }
    s << '\n';
  }
  out.Close();
}

// COLMAP 3.12's rigs.txt / frames.txt layout.
void WriteRigsText(const SparseModel& model, const std::string& file) {
  TextWriter out(file);
  std::ostream& s = out.stream();
  s << "# Rig calib list with one line of data per calib:\n"
    << "#   RIG_ID, NUM_SENSORS, REF_SENSOR_TYPE, REF_SENSOR_ID, SENSORS[] as "
       "(SENSOR_TYPE, SENSOR_ID, HAS_POSE, [QW, QX, QY, QZ, TX, TY, TZ])\n"
    << "# Number of rigs: " << model.rigs.size() << '\n';
  for (const Rig& rig : model.rigs) {
    s << rig.rig_id << ' ' << rig.sensors.size() + 1 << ' '
      << kSensorTypeCameraName << ' ' << rig.ref_camera_id;
    for (const RigSensor& sensor : rig.sensors) {
      s << ' ' << kSensorTypeCameraName << ' ' << sensor.camera_id << ' '
        << (sensor.has_pose ? 1 : 0);
      if (sensor.has_pose) out.WriteRigid(sensor.sensor_from_rig);
    }
    s << '\n';
  }
  out.Close();
}

void WriteFramesText(const SparseModel& model, const std::string& file) {
  TextWriter out(file);
  std::ostream& s = out.stream();
  s << "# Frame list with one line of data per frame:\n"
    << "#   FRAME_ID, RIG_ID, RIG_FROM_WORLD[QW, QX, QY, QZ, TX, TY, TZ], "
       "NUM_DATA_IDS, DATA_IDS[] as (SENSOR_TYPE, SENSOR_ID, DATA_ID)\n"
    << "# Number of frames: " << model.frames.size() << '\n';
  for (const Frame& frame : model.frames) {
    s << frame.frame_id << ' ' << frame.rig_id;
    out.WriteRigid(frame.rig_from_world);
    s << ' ' << frame.image_ids.size();
    for (const uint32_t image_id : frame.image_ids) {
      s << ' ' << kSensorTypeCameraName << ' '
        << CameraIdOfImage(model, frame, image_id) << ' ' << image_id;
    }
    s << '\n';
  }
  out.Close();
}

std::vector<Rig> ReadRigsText(const std::string& file) {
  TextReader in(file);
  std::vector<Rig> rigs;
  std::string line;
  while (in.NextDataLine(&line)) {
    LineParser fields(in, line);
    Rig rig;
    rig.rig_id = fields.Next<uint32_t>("RIG_ID");
    const uint32_t num_sensors = fields.Next<uint32_t>("NUM_SENSORS");
    if (num_sensors == 0) in.Fail("unsupported rig without sensors");
    rig.ref_camera_id = fields.NextCameraSensor();
    for (uint32_t i = 1; i < num_sensors; ++i) {
      RigSensor sensor;
      sensor.camera_id = fields.NextCameraSensor();
      sensor.has_pose = fields.NextBool("HAS_POSE");
      if (sensor.has_pose) sensor.sensor_from_rig = fields.NextRigid();
      rig.sensors.push_back(sensor);
    }
    fields.ExpectEnd();
    rigs.push_back(std::move(rig));
  }
  return rigs;
}

std::vector<Frame> ReadFramesText(const std::string& file) {
  TextReader in(file);
  std::vector<Frame> frames;
  std::string line;
  while (in.NextDataLine(&line)) {
    LineParser fields(in, line);
    Frame frame;
    frame.frame_id = fields.Next<uint32_t>("FRAME_ID");
    frame.rig_id = fields.Next<uint32_t>("RIG_ID");
    frame.rig_from_world = fields.NextRigid();
    const uint32_t num_data = fields.Next<uint32_t>("NUM_DATA_IDS");
    for (uint32_t i = 0; i < num_data; ++i) {
      fields.NextCameraSensor();  // camera id; implied by the image
      frame.image_ids.push_back(fields.Next<uint32_t>("DATA_ID"));
    }
    fields.ExpectEnd();
    frames.push_back(std::move(frame));
  }
  return frames;
}

// ---------------------------------------------------------------------------
// Writing a model folder.

using FileWriter = void (*)(const SparseModel&, const std::string&);
struct ModelFile {
  const char* name;
  FileWriter write;
  bool present;  // false: the model has nothing for this optional file
};

std::vector<ModelFile> ModelFiles(const SparseModel& model,
                                  ModelFormat format) {
  const bool has_rigs = !model.rigs.empty();
  const bool has_frames = !model.frames.empty();
  if (format == ModelFormat::kBinary) {
    return {{kCamerasBin, WriteCamerasBinary, true},
            {kImagesBin, WriteImagesBinary, true},
            {kPoints3DBin, WritePoints3DBinary, true},
            {kRigsBin, WriteRigsBinary, has_rigs},
            {kFramesBin, WriteFramesBinary, has_frames}};
  }
  return {{kCamerasTxt, WriteCamerasText, true},
          {kImagesTxt, WriteImagesText, true},
          {kPoints3DTxt, WritePoints3DText, true},
          {kRigsTxt, WriteRigsText, has_rigs},
          {kFramesTxt, WriteFramesText, has_frames}};
}

// An absolute folder path without a trailing separator.
fs::path NormalizedFolder(const std::string& path) {
  fs::path folder = fs::absolute(path).lexically_normal();
  if (!folder.has_filename()) folder = folder.parent_path();
  return folder;
}

fs::path CreateTempSibling(const fs::path& folder) {
  std::random_device rng;
  std::ostringstream name;
  name << folder.filename().string() << ".tmp-" << getpid() << '-' << std::hex
       << rng() << rng();
  const fs::path temp = folder.parent_path() / name.str();
  if (!fs::create_directory(temp)) {
    throw std::runtime_error(temp.string() + ": already exists");
  }
  return temp;
}

}  // namespace

// ---------------------------------------------------------------------------

size_t SparseModel::NumObservations() const {
  size_t num_observations = 0;
  for (const auto& [point3D_id, point] : points3D) {
    num_observations += point.track.size();
  }
  return num_observations;
}

void SparseModel::CheckConsistency() const {
  const auto fail = [](const std::string& message) {
    throw std::runtime_error("inconsistent sparse model: " + message);
  };
  for (const auto& [camera_id, camera] : cameras) {
    if (camera.camera_id != camera_id) {
      fail("camera under key " + std::to_string(camera_id) + " has camera_id " +
           std::to_string(camera.camera_id));
    }
  }
  for (const auto& [image_id, image] : images) {
    const std::string name = "image " + std::to_string(image_id);
    if (image.image_id != image_id) {
      fail(name + " has image_id " + std::to_string(image.image_id));
    }
    if (cameras.count(image.camera_id) == 0) {
      fail(name + " refers to missing camera " +
           std::to_string(image.camera_id));
    }
    for (size_t idx = 0; idx < image.points2D.size(); ++idx) {
      const Point2D& point2D = image.points2D[idx];
      if (!point2D.HasPoint3D()) continue;
      const std::string point2D_name = name + " point2D " + std::to_string(idx);
      const auto point3D = points3D.find(point2D.point3D_id);
      if (point3D == points3D.end()) {
        fail(point2D_name + " refers to missing point3D " +
             std::to_string(point2D.point3D_id));
      }
      const std::vector<TrackElement>& track = point3D->second.track;
      if (std::none_of(track.begin(), track.end(),
                       [id = image_id, idx](const TrackElement& element) {
                         return element.image_id == id &&
                                element.point2D_idx == idx;
                       })) {
        fail(point2D_name + " refers to point3D " +
             std::to_string(point2D.point3D_id) +
             " whose track does not contain it");
      }
    }
  }
  // With the checks above, tracks and the points2D -> point3D references
  // are each other's inverse once tracks have no duplicate elements.
  std::vector<uint64_t> keys;
  for (const auto& [point3D_id, point] : points3D) {
    const std::string name = "point3D " + std::to_string(point3D_id);
    keys.clear();
    for (const TrackElement& element : point.track) {
      const std::string element_name =
          name + " track element (image " + std::to_string(element.image_id) +
          ", point2D " + std::to_string(element.point2D_idx) + ")";
      const auto image = images.find(element.image_id);
      if (image == images.end()) {
        fail(element_name + " refers to a missing image");
      }
      if (element.point2D_idx >= image->second.points2D.size()) {
        fail(element_name + " is beyond the image's " +
             std::to_string(image->second.points2D.size()) + " points2D");
      }
      const uint64_t back_reference =
          image->second.points2D[element.point2D_idx].point3D_id;
      if (back_reference != point3D_id) {
        fail(element_name + " but that point2D refers to " +
             (back_reference == kInvalidPoint3DId
                  ? std::string("no point3D")
                  : "point3D " + std::to_string(back_reference)));
      }
      keys.push_back(static_cast<uint64_t>(element.image_id) << 32 |
                     element.point2D_idx);
    }
    std::sort(keys.begin(), keys.end());
    if (std::adjacent_find(keys.begin(), keys.end()) != keys.end()) {
      fail(name + " has duplicate track elements");
    }
  }
}

std::map<uint32_t, Camera> ReadCamerasBinary(const std::string& file) {
  BinaryReader in(file);
  const uint64_t num_cameras = in.ReadCount(kMinCameraBytes, "cameras");
  std::map<uint32_t, Camera> cameras;
  for (uint64_t i = 0; i < num_cameras; ++i) {
    in.SetRecord(RecordName("camera", i, num_cameras));
    Camera camera;
    camera.camera_id = in.Read<uint32_t>();
    in.SetRecord(RecordName("camera", i, num_cameras) + " (camera_id " +
                 std::to_string(camera.camera_id) + ")");
    const int32_t model_id = in.Read<int32_t>();
    try {
      camera.model_id = CameraModelIdFromInt(model_id);
    } catch (const std::invalid_argument&) {
      in.Fail("unknown camera model id " + std::to_string(model_id));
    }
    camera.width = in.Read<uint64_t>();
    camera.height = in.Read<uint64_t>();
    camera.params.resize(CameraModelNumParams(camera.model_id));
    for (double& param : camera.params) param = in.Read<double>();
    if (!cameras.emplace(camera.camera_id, camera).second) {
      in.Fail("duplicate camera_id");
    }
  }
  in.ExpectEnd();
  return cameras;
}

std::map<uint32_t, Image> ReadImagesBinary(const std::string& file) {
  BinaryReader in(file);
  const uint64_t num_images = in.ReadCount(kMinImageBytes, "images");
  std::map<uint32_t, Image> images;
  for (uint64_t i = 0; i < num_images; ++i) {
    in.SetRecord(RecordName("image", i, num_images));
    Image image;
    image.image_id = in.Read<uint32_t>();
    in.SetRecord(RecordName("image", i, num_images) + " (image_id " +
                 std::to_string(image.image_id) + ")");
    image.cam_from_world = in.ReadRigid();
    image.camera_id = in.Read<uint32_t>();
    image.name = in.ReadString();
    const uint64_t num_points2D = in.ReadCount(kPoint2DBytes, "points2D");
    image.points2D.resize(num_points2D);
    for (Point2D& point : image.points2D) {
      point.xy.x() = in.Read<double>();
      point.xy.y() = in.Read<double>();
      point.point3D_id = in.Read<uint64_t>();
    }
    const uint32_t image_id = image.image_id;
    if (!images.emplace(image_id, std::move(image)).second) {
      in.Fail("duplicate image_id");
    }
  }
  in.ExpectEnd();
  return images;
}

std::map<uint64_t, Point3D> ReadPoints3DBinary(const std::string& file) {
  BinaryReader in(file);
  const uint64_t num_points = in.ReadCount(kMinPoint3DBytes, "points3D");
  std::map<uint64_t, Point3D> points3D;
  for (uint64_t i = 0; i < num_points; ++i) {
    in.SetRecord(RecordName("point3D", i, num_points));
    const uint64_t point3D_id = in.Read<uint64_t>();
    in.SetRecord(RecordName("point3D", i, num_points) + " (point3D_id " +
                 std::to_string(point3D_id) + ")");
    Point3D point;
    for (int k = 0; k < 3; ++k) point.xyz[k] = in.Read<double>();
    for (int k = 0; k < 3; ++k) point.color[k] = in.Read<uint8_t>();
    point.error = in.Read<double>();
    const uint64_t track_length =
        in.ReadCount(kTrackElementBytes, "track elements");
    point.track.resize(track_length);
    for (TrackElement& element : point.track) {
      element.image_id = in.Read<uint32_t>();
      element.point2D_idx = in.Read<uint32_t>();
    }
    if (!points3D.emplace(point3D_id, std::move(point)).second) {
      in.Fail("duplicate point3D_id");
    }
  }
  in.ExpectEnd();
  return points3D;
}

std::map<uint32_t, Camera> ReadCamerasText(const std::string& file) {
  TextReader in(file);
  std::map<uint32_t, Camera> cameras;
  std::string line;
  while (in.NextDataLine(&line)) {
    LineParser fields(in, line);
    Camera camera;
    camera.camera_id = fields.Next<uint32_t>("CAMERA_ID");
    try {
      camera.model_id =
          CameraModelNameToId(std::string(fields.NextToken("MODEL")));
    } catch (const std::invalid_argument& e) {
      in.Fail(e.what());
    }
    camera.width = fields.Next<uint64_t>("WIDTH");
    camera.height = fields.Next<uint64_t>("HEIGHT");
    while (!fields.AtEnd())
      camera.params.push_back(fields.Next<double>("PARAM"));
    try {
      camera.CheckParams();
    } catch (const std::invalid_argument& e) {
      in.Fail(e.what());
    }
    if (!cameras.emplace(camera.camera_id, camera).second) {
      in.Fail("duplicate camera_id " + std::to_string(camera.camera_id));
    }
  }
  return cameras;
}

std::map<uint32_t, Image> ReadImagesText(const std::string& file) {
  TextReader in(file);
  std::map<uint32_t, Image> images;
  std::string line;
  while (in.NextDataLine(&line)) {
    LineParser fields(in, line);
    Image image;
    image.image_id = fields.Next<uint32_t>("IMAGE_ID");
    image.cam_from_world = fields.NextRigid();
    image.camera_id = fields.Next<uint32_t>("CAMERA_ID");
    image.name = fields.Rest("NAME");
    // The POINTS2D line follows directly and may be empty; a missing one at
    // the end of the file (trailing blank line stripped) means no points.
    if (in.NextLine(&line)) {
      LineParser points(in, line);
      while (!points.AtEnd()) {
        Point2D point;
        point.xy.x() = points.Next<double>("X");
        point.xy.y() = points.Next<double>("Y");
        point.point3D_id = points.NextPoint3DId();
        image.points2D.push_back(point);
      }
    }
    const uint32_t image_id = image.image_id;
    if (!images.emplace(image_id, std::move(image)).second) {
      in.Fail("duplicate image_id " + std::to_string(image_id));
    }
  }
  return images;
}

std::map<uint64_t, Point3D> ReadPoints3DText(const std::string& file) {
  TextReader in(file);
  std::map<uint64_t, Point3D> points3D;
  std::string line;
  while (in.NextDataLine(&line)) {
    LineParser fields(in, line);
    const uint64_t point3D_id = fields.Next<uint64_t>("POINT3D_ID");
    Point3D point;
    point.xyz.x() = fields.Next<double>("X");
    point.xyz.y() = fields.Next<double>("Y");
    point.xyz.z() = fields.Next<double>("Z");
    point.color[0] = fields.Next<uint8_t>("R");
    point.color[1] = fields.Next<uint8_t>("G");
    point.color[2] = fields.Next<uint8_t>("B");
    point.error = fields.Next<double>("ERROR");
    while (!fields.AtEnd()) {
      TrackElement element;
      element.image_id = fields.Next<uint32_t>("IMAGE_ID");
      element.point2D_idx = fields.Next<uint32_t>("POINT2D_IDX");
      point.track.push_back(element);
    }
    if (!points3D.emplace(point3D_id, std::move(point)).second) {
      in.Fail("duplicate point3D_id " + std::to_string(point3D_id));
    }
  }
  return points3D;
}

SparseModel ReadSparseModelBinary(const std::string& path) {
  SparseModel model;
  model.cameras = ReadCamerasBinary(JoinPath(path, kCamerasBin));
  model.images = ReadImagesBinary(JoinPath(path, kImagesBin));
  model.points3D = ReadPoints3DBinary(JoinPath(path, kPoints3DBin));
  if (const std::string rigs = JoinPath(path, kRigsBin); fs::exists(rigs)) {
    model.rigs = ReadRigsBinary(rigs);
  }
  if (const std::string frames = JoinPath(path, kFramesBin);
      fs::exists(frames)) {
    model.frames = ReadFramesBinary(frames);
  }
  return model;
}

SparseModel ReadSparseModelText(const std::string& path) {
  SparseModel model;
  model.cameras = ReadCamerasText(JoinPath(path, kCamerasTxt));
  model.images = ReadImagesText(JoinPath(path, kImagesTxt));
  model.points3D = ReadPoints3DText(JoinPath(path, kPoints3DTxt));
  if (const std::string rigs = JoinPath(path, kRigsTxt); fs::exists(rigs)) {
    model.rigs = ReadRigsText(rigs);
  }
  if (const std::string frames = JoinPath(path, kFramesTxt);
      fs::exists(frames)) {
    model.frames = ReadFramesText(frames);
  }
  return model;
}

SparseModel ReadSparseModel(const std::string& path) {
  if (fs::exists(JoinPath(path, kCamerasBin))) {
    return ReadSparseModelBinary(path);
  }
  if (fs::exists(JoinPath(path, kCamerasTxt))) {
    return ReadSparseModelText(path);
  }
  throw std::runtime_error(path +
                           ": no COLMAP model (cameras.bin or cameras.txt) "
                           "found");
}

// The files of the written format replace those in `path`; rigs / frames
// files of that format are removed when the model has none, so that they do
// not pair with the new model. Files of the other format and all other files
// are left alone (ReadSparseModel prefers binary when both exist).
void WriteSparseModel(const SparseModel& model, const std::string& path,
                      ModelFormat format) {
  const fs::path folder = NormalizedFolder(path);
  fs::path temp;
  try {
    fs::create_directories(folder);
    temp = CreateTempSibling(folder);
    const std::vector<ModelFile> files = ModelFiles(model, format);
    for (const ModelFile& file : files) {
      if (file.present) file.write(model, (temp / file.name).string());
    }
    for (const ModelFile& file : files) {
      if (file.present) {
        fs::rename(temp / file.name, folder / file.name);
      } else {
        fs::remove(folder / file.name);
      }
    }
    fs::remove(temp);
  } catch (const std::exception& e) {
    if (!temp.empty()) {
      std::error_code ignored;
      fs::remove_all(temp, ignored);
    }
    throw std::runtime_error(path + ": cannot write sparse model: " + e.what());
  }
}

}  // namespace colmap_lidar
