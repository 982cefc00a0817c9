#include "datasets/kitti_converter.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;

// Folders of the KITTI sample, relative to the sequence folder.
constexpr const char* kExtraStereoDir = "extra_stereo_no_lidar";
constexpr const char* kCalibrationFile = "calib.txt";

// Whitespace-separated numbers of `text`; throws naming `where` for a token
// that is not a finite number.
std::vector<double> ParseNumbers(const std::string& text, const std::string& where) {
  std::istringstream tokens(text);
  std::vector<double> values;
  std::string token;
  while (tokens >> token) {
    char* end = nullptr;
    const double value = std::strtod(token.c_str(), &end);
    if (end != token.c_str() + token.size() || !std::isfinite(value)) {
      throw std::runtime_error(where + ": '" + token + "' is not a finite number");
    }
    values.push_back(value);
  }
  return values;
}

Matrix3x4d RowMajor3x4(const std::vector<double>& values) {
  return Eigen::Map<const Eigen::Matrix<double, 3, 4, Eigen::RowMajor>>(values.data());
}

std::string Trim(const std::string& text) {
  const size_t begin = text.find_first_not_of(" \t\r");
  if (begin == std::string::npos) return "";
  const size_t end = text.find_last_not_of(" \t\r");
  return text.substr(begin, end - begin + 1);
}

// True if P = K [I | t] with K upper triangular, K(2,2) = 1, no skew and
// positive focal lengths: the form of KITTI's rectified cameras.
bool IsRectifiedProjection(const Matrix3x4d& P) {
  const double tolerance = 1e-9 * std::abs(P(0, 0));
  return P(0, 0) > 0 && P(1, 1) > 0 && std::abs(P(2, 2) - 1.0) < 1e-9 &&
         std::abs(P(0, 1)) <= tolerance && std::abs(P(1, 0)) <= tolerance &&
         std::abs(P(2, 0)) <= 1e-9 && std::abs(P(2, 1)) <= 1e-9;
}

// `path` made absolute and normalised, without a trailing separator.
fs::path NormalPath(const std::string& path) {
  std::error_code ec;
  fs::path normal = fs::weakly_canonical(fs::absolute(path), ec);
  if (ec) normal = fs::absolute(path).lexically_normal();
  if (!normal.has_filename()) normal = normal.parent_path();
  return normal;
}

// True if `inner` is `outer` or lies inside it.
bool IsSameOrInside(const fs::path& inner, const fs::path& outer) {
  return std::mismatch(outer.begin(), outer.end(), inner.begin(), inner.end()).first ==
         outer.end();
}

// One frame of the sequence and its input files.
struct KittiFrame {
  int index = 0;      // frame number = line of the pose file
  std::string name;   // "000012"
  fs::path left, right;
  fs::path scan;      // empty if the frame has no LiDAR scan
};

// Frames of `stereo_dir`/left/*.png, each with its right image (required)
// and, if present, the scan `scan_dir`/<name>.bin (scan_dir may be empty).
void AddFrames(const fs::path& stereo_dir, const fs::path& scan_dir,
               std::map<int, KittiFrame>* frames) {
  const fs::path left_dir = stereo_dir / "left";
  if (!fs::is_directory(left_dir)) {
    throw std::runtime_error(left_dir.string() + ": folder not found");
  }
  for (const fs::directory_entry& entry : fs::directory_iterator(left_dir)) {
    if (entry.path().extension() != ".png") continue;
    KittiFrame frame;
    frame.name = entry.path().stem().string();
    if (frame.name.empty() || frame.name.size() > 9 ||
        !std::all_of(frame.name.begin(), frame.name.end(),
                     [](unsigned char c) { return std::isdigit(c); })) {
      throw std::runtime_error(entry.path().string() +
                               ": not a KITTI frame name (digits expected)");
    }
    frame.index = std::stoi(frame.name);
    frame.left = entry.path();
    frame.right = stereo_dir / "right" / (frame.name + ".png");
    if (!fs::is_regular_file(frame.right)) {
      throw std::runtime_error(frame.right.string() + ": missing image (right image of " +
                               frame.left.string() + ")");
    }
    if (!scan_dir.empty() && fs::is_regular_file(scan_dir / (frame.name + ".bin"))) {
      frame.scan = scan_dir / (frame.name + ".bin");
    }
    const auto [it, inserted] = frames->emplace(frame.index, frame);
    if (!inserted) {
      throw std::runtime_error(frame.left.string() + ": frame " + frame.name +
                               " also given as " + it->second.left.string());
    }
  }
}

// The camera of all images in `files`, whose sizes must agree.
Camera CameraFromImages(uint32_t camera_id, const std::vector<double>& params,
                        const std::vector<fs::path>& files) {
  Camera camera;
  camera.camera_id = camera_id;
  camera.model_id = CameraModelId::kPinhole;
  camera.params = params;
  const Eigen::Vector2i size = ReadPngImageSize(files.front().string());
  camera.width = size.x();
  camera.height = size.y();
  for (const fs::path& file : files) {
    const Eigen::Vector2i other = ReadPngImageSize(file.string());
    if (other != size) {
      throw std::runtime_error(file.string() + ": image is " + std::to_string(other.x()) +
                               "x" + std::to_string(other.y()) + ", but " +
                               files.front().string() + " is " + std::to_string(size.x()) +
                               "x" + std::to_string(size.y()));
    }
  }
  return camera;
}

}  // namespace

Eigen::Vector3d KittiCalibration::CameraOffset(int i) const {
  return P.at(i).leftCols<3>().triangularView<Eigen::Upper>().solve(P.at(i).col(3));
}

Rigid3d KittiCalibration::CamFromCam0(int i) const {
  return Rigid3d(Eigen::Quaterniond::Identity(), CameraOffset(i));
}

std::vector<double> KittiCalibration::PinholeParams(int i) const {
  const Matrix3x4d& p = P.at(i);
  return {p(0, 0), p(1, 1), p(0, 2) + 0.5, p(1, 2) + 0.5};
}

Rigid3d KittiCalibration::Cam0FromVelo() const { return Rigid3d::FromMatrix(Tr); }

KittiCalibration ReadKittiCalibration(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open KITTI calibration file");
  const std::vector<std::string> keys = {"P0", "P1", "P2", "P3", "Tr"};
  std::map<std::string, Matrix3x4d> matrices;
  std::string line;
  for (int line_number = 1; std::getline(in, line); ++line_number) {
    if (Trim(line).empty()) continue;
    const size_t colon = line.find(':');
    if (colon == std::string::npos) {
      throw std::runtime_error(path + ": line " + std::to_string(line_number) +
                               ": expected 'KEY: 12 numbers'");
    }
    const std::string key = Trim(line.substr(0, colon));
    if (std::find(keys.begin(), keys.end(), key) == keys.end()) continue;
    const std::string where = path + ": " + key;
    if (matrices.count(key)) throw std::runtime_error(where + ": given twice");
    const std::vector<double> values = ParseNumbers(line.substr(colon + 1), where);
    if (values.size() != 12) {
      throw std::runtime_error(where + ": expected 12 numbers, found " +
                               std::to_string(values.size()));
    }
    matrices[key] = RowMajor3x4(values);
  }
  for (const std::string& key : keys) {
    if (!matrices.count(key)) throw std::runtime_error(path + ": no " + key + " line");
  }
  KittiCalibration calibration;
  for (int i = 0; i < 4; ++i) {
    const std::string key = "P" + std::to_string(i);
    calibration.P[i] = matrices[key];
    if (!IsRectifiedProjection(calibration.P[i])) {
      throw std::runtime_error(path + ": " + key +
                               ": not of the form K [I | t] of a rectified camera");
    }
  }
  calibration.Tr = matrices["Tr"];
  return calibration;
}

std::vector<Rigid3d> ReadKittiPoses(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open KITTI pose file");
  std::vector<Rigid3d> world_from_cam0;
  std::string line;
  for (int line_number = 1; std::getline(in, line); ++line_number) {
    const std::string where = path + ": line " + std::to_string(line_number);
    const std::vector<double> values = ParseNumbers(line, where);
    if (values.size() != 12) {
      throw std::runtime_error(where + ": expected 12 numbers, found " +
                               std::to_string(values.size()));
    }
    world_from_cam0.push_back(Rigid3d::FromMatrix(RowMajor3x4(values)));
  }
  return world_from_cam0;
}

Eigen::Vector2i ReadPngImageSize(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": cannot open image");
  // 8-byte signature, then the IHDR chunk: length (4), type (4), width (4),
  // height (4), all big-endian.
  unsigned char header[24];
  in.read(reinterpret_cast<char*>(header), sizeof(header));
  static const unsigned char kSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
  if (in.gcount() != sizeof(header) || std::memcmp(header, kSignature, 8) != 0 ||
      std::memcmp(header + 12, "IHDR", 4) != 0) {
    throw std::runtime_error(path + ": not a PNG file");
  }
  auto big_endian_u32 = [&header](int offset) {
    return uint32_t{header[offset]} << 24 | uint32_t{header[offset + 1]} << 16 |
           uint32_t{header[offset + 2]} << 8 | uint32_t{header[offset + 3]};
  };
  const uint32_t width = big_endian_u32(16), height = big_endian_u32(20);
  // The PNG specification limits both to 1 .. 2^31 - 1.
  if (width == 0 || height == 0 || width > INT32_MAX || height > INT32_MAX) {
    throw std::runtime_error(path + ": PNG with invalid size " + std::to_string(width) +
                             "x" + std::to_string(height));
  }
  return Eigen::Vector2i(static_cast<int>(width), static_cast<int>(height));
}

bool KittiConvertOptions::Check(std::string* error) const {
  auto fail = [error](const std::string& message) {
    if (error) *error = message;
    return false;
  };
  if (kitti_path.empty()) return fail("kitti_path must be given");
  if (output_path.empty()) return fail("output_path must be given");
  if (max_stations < 1) return fail("max_stations must be at least 1");
  const fs::path kitti = NormalPath(kitti_path), output = NormalPath(output_path);
  if (IsSameOrInside(output, kitti) || IsSameOrInside(kitti, output)) {
    return fail("output_path and kitti_path must not contain one another");
  }
  return true;
}

KittiConvertResult ConvertKittiSequence(const KittiConvertOptions& options) {
  std::string error;
  if (!options.Check(&error)) throw std::invalid_argument("KITTI conversion: " + error);
  const fs::path kitti(options.kitti_path), output(options.output_path);
  if (!fs::is_directory(kitti)) {
    throw std::runtime_error(kitti.string() + ": KITTI folder not found");
  }
  if (fs::exists(output / "rig.json") && !options.overwrite) {
    throw std::runtime_error(output.string() +
                             ": already holds a dataset (rig.json); overwrite it with "
                             "--overwrite");
  }

  // Read and check every input before writing anything.
  const KittiCalibration calibration =
      ReadKittiCalibration((kitti / kCalibrationFile).string());
  const std::string poses_file = (kitti / options.poses_file).string();
  const std::vector<Rigid3d> world_from_cam0 = ReadKittiPoses(poses_file);

  std::map<int, KittiFrame> all_frames;
  AddFrames(kitti, kitti / "lidar", &all_frames);
  if (options.include_extra_stereo && fs::is_directory(kitti / kExtraStereoDir)) {
    AddFrames(kitti / kExtraStereoDir, fs::path(), &all_frames);
  }
  std::vector<KittiFrame> frames;
  for (const auto& [index, frame] : all_frames) {
    if (static_cast<int>(frames.size()) == options.max_stations) break;
    frames.push_back(frame);
  }
  if (frames.empty()) throw std::runtime_error(kitti.string() + ": no frames in left/");
  if (frames.back().index >= static_cast<int>(world_from_cam0.size())) {
    throw std::runtime_error(poses_file + ": too short, " +
                             std::to_string(world_from_cam0.size()) + " poses, but frame " +
                             frames.back().name + " needs line " +
                             std::to_string(frames.back().index + 1));
  }
  std::vector<fs::path> left_images, right_images;
  for (const KittiFrame& frame : frames) {
    left_images.push_back(frame.left);
    right_images.push_back(frame.right);
    if (frame.scan.empty()) continue;
    const uintmax_t scan_size = fs::file_size(frame.scan);
    if (scan_size == 0 || scan_size % 16 != 0) {
      throw std::runtime_error(frame.scan.string() + ": size " + std::to_string(scan_size) +
                               " is not a positive multiple of 16 bytes (KITTI scan)");
    }
  }

  KittiConvertResult result;
  SparseModel& model = result.ground_truth;
  model.cameras[1] = CameraFromImages(1, calibration.PinholeParams(kKittiLeftCamera), left_images);
  model.cameras[2] =
      CameraFromImages(2, calibration.PinholeParams(kKittiRightCamera), right_images);

  // Rig frame = left camera (cam2) frame.
  const Rigid3d left_from_cam0 = calibration.CamFromCam0(kKittiLeftCamera);
  const Rigid3d right_from_cam0 = calibration.CamFromCam0(kKittiRightCamera);
  RigCameraConfig left;
  left.image_prefix = "left/";
  left.ref_sensor = true;
  left.camera_model_id = CameraModelId::kPinhole;
  left.camera_params = model.cameras[1].params;
  RigCameraConfig right;
  right.image_prefix = "right/";
  right.cam_from_rig = right_from_cam0 * left_from_cam0.Inverse();
  right.camera_model_id = CameraModelId::kPinhole;
  right.camera_params = model.cameras[2].params;
  result.rig.cameras = {left, right};
  result.rig.lidar_from_rig = (left_from_cam0 * calibration.Cam0FromVelo()).Inverse();

  for (const KittiFrame& frame : frames) {
    const Rigid3d cam0_from_world = world_from_cam0[frame.index].Inverse();
    const uint32_t left_id = 2 * static_cast<uint32_t>(result.stations.size()) + 1;
    Image& left_image = model.images[left_id];
    left_image.image_id = left_id;
    left_image.camera_id = 1;
    left_image.name = "left/" + frame.name + ".png";
    left_image.cam_from_world = left_from_cam0 * cam0_from_world;
    Image& right_image = model.images[left_id + 1];
    right_image.image_id = left_id + 1;
    right_image.camera_id = 2;
    right_image.name = "right/" + frame.name + ".png";
    right_image.cam_from_world = right_from_cam0 * cam0_from_world;
    result.stations.push_back(frame.name);
    if (!frame.scan.empty()) ++result.num_scans;
  }
  result.num_stations = static_cast<int>(frames.size());

  // Write: images and scans, the ground truth, and rig.json last.
  if (options.overwrite) {
    for (const char* part : {"images", "lidar", "ground_truth", "rig.json"}) {
      fs::remove_all(output / part);
    }
  }
  fs::create_directories(output / "images" / "left");
  fs::create_directories(output / "images" / "right");
  fs::create_directories(output / "lidar");
  const auto copy = fs::copy_options::overwrite_existing;
  for (const KittiFrame& frame : frames) {
    fs::copy_file(frame.left, output / "images" / "left" / (frame.name + ".png"), copy);
    fs::copy_file(frame.right, output / "images" / "right" / (frame.name + ".png"), copy);
    if (!frame.scan.empty()) {
      fs::copy_file(frame.scan, output / "lidar" / (frame.name + ".bin"), copy);
    }
  }
  WriteSparseModel(model, (output / "ground_truth").string(), ModelFormat::kText);
  WriteRigConfig(result.rig, (output / "ground_truth" / "rig.json").string());
  WriteRigConfig(result.rig, (output / "rig.json").string());
  return result;
}

}  // namespace colmap_lidar
