#include "colmap_ext/camera_models.h"

#include <algorithm>
#include <cmath>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>

namespace colmap_lidar {
namespace {

struct ModelInfo {
  const char* name;
  int num_params;
  // 1: one focal length f (params[0]); 2: fx, fy (params[0], params[1]).
  // The principal point follows the focal lengths in every model.
  int num_focal_lengths;
  bool has_mapping;
};

// Indexed by the model id, as COLMAP numbers them.
constexpr ModelInfo kModels[] = {
    {"SIMPLE_PINHOLE", 3, 1, true},          // f, cx, cy
    {"PINHOLE", 4, 2, true},                 // fx, fy, cx, cy
    {"SIMPLE_RADIAL", 4, 1, true},           // f, cx, cy, k
    {"RADIAL", 5, 1, true},                  // f, cx, cy, k1, k2
    {"OPENCV", 8, 2, true},                  // fx, fy, cx, cy, k1, k2, p1, p2
    {"OPENCV_FISHEYE", 8, 2, true},          // fx, fy, cx, cy, k1, k2, k3, k4
    {"FULL_OPENCV", 12, 2, true},            // fx, fy, cx, cy, k1, k2, p1, p2,
                                             //   k3, k4, k5, k6
    {"FOV", 5, 2, false},                    // fx, fy, cx, cy, omega
    {"SIMPLE_RADIAL_FISHEYE", 4, 1, false},  // f, cx, cy, k
    {"RADIAL_FISHEYE", 5, 1, false},         // f, cx, cy, k1, k2
    {"THIN_PRISM_FISHEYE", 12, 2, false},    // fx, fy, cx, cy, k1, k2, p1, p2,
                                             //   k3, k4, sx1, sy1
};
constexpr int kNumModels = static_cast<int>(std::size(kModels));

std::string UnknownIdMessage(int model_id) {
  return "unknown camera model id " + std::to_string(model_id) +
         " (COLMAP knows 0-" + std::to_string(kNumModels - 1) + ")";
}

const ModelInfo& Info(CameraModelId model_id) {
  const int id = static_cast<int>(model_id);
  if (id < 0 || id >= kNumModels) {
    throw std::invalid_argument(UnknownIdMessage(id));
  }
  return kModels[id];
}

// "OPENCV (id 4)", for error messages.
std::string Describe(CameraModelId model_id) {
  return std::string(Info(model_id).name) + " (id " +
         std::to_string(static_cast<int>(model_id)) + ")";
}

Eigen::Vector2d NaNPoint() {
  return Eigen::Vector2d::Constant(std::numeric_limits<double>::quiet_NaN());
}

// Radial (optionally rational) and tangential distortion of a point p = (x, y)
// on the normalised plane, the common form of COLMAP's distortion models:
//   s = x^2 + y^2,
//   R = (1 + a1 s + a2 s^2 + a3 s^3 + a4 s^4) / (1 + b1 s + b2 s^2 + b3 s^3),
//   xd = x R + 2 p1 x y + p2 (s + 2 x^2),
//   yd = y R + 2 p2 x y + p1 (s + 2 y^2).
// SIMPLE_RADIAL, RADIAL, OPENCV and FULL_OPENCV are special cases; so is
// OPENCV_FISHEYE once the point is expressed in fisheye coordinates (see
// FisheyeFromNormal), where it is purely radial with a1..a4 = k1..k4.
struct Distortion {
  double a[4] = {0, 0, 0, 0};
  double b[3] = {0, 0, 0};
  double p1 = 0;
  double p2 = 0;

  bool IsZero() const {
    for (const double c : a) {
      if (c != 0) return false;
    }
    for (const double c : b) {
      if (c != 0) return false;
    }
    return p1 == 0 && p2 == 0;
  }

  // The distorted point; its Jacobian d(xd, yd) / d(x, y) into *jacobian if
  // not null.
  Eigen::Vector2d Apply(const Eigen::Vector2d& p,
                        Eigen::Matrix2d* jacobian) const {
    const double x = p.x();
    const double y = p.y();
    const double s = x * x + y * y;
    // Numerator N(s), denominator D(s) and their derivatives by Horner.
    const double n = 1 + s * (a[0] + s * (a[1] + s * (a[2] + s * a[3])));
    const double dn = a[0] + s * (2 * a[1] + s * (3 * a[2] + s * 4 * a[3]));
    const double d = 1 + s * (b[0] + s * (b[1] + s * b[2]));
    const double dd = b[0] + s * (2 * b[1] + s * 3 * b[2]);
    const double r = n / d;
    const Eigen::Vector2d distorted(
        x * r + 2 * p1 * x * y + p2 * (s + 2 * x * x),
        y * r + 2 * p2 * x * y + p1 * (s + 2 * y * y));
    if (jacobian != nullptr) {
      // dR/ds = (N' D - N D') / D^2 and ds/dx = 2x, ds/dy = 2y.
      const double dr = (dn * d - n * dd) / (d * d);
      (*jacobian)(0, 0) = r + 2 * x * x * dr + 2 * p1 * y + 6 * p2 * x;
      (*jacobian)(0, 1) = 2 * x * y * dr + 2 * p1 * x + 2 * p2 * y;
      (*jacobian)(1, 0) = 2 * x * y * dr + 2 * p2 * y + 2 * p1 * x;
      (*jacobian)(1, 1) = r + 2 * y * y * dr + 2 * p2 * x + 6 * p1 * y;
    }
    return distorted;
  }

  // The point p with Apply(p) = distorted, by Newton's method started at the
  // distorted point, as COLMAP's IterativeUndistortion. COLMAP 3.8 uses a
  // numerical Jacobian and stops once a step is shorter than 1e-5; here the
  // Jacobian is analytic and the iteration runs to a step below ~1e-13
  // relative, i.e. to double precision. Steps are limited to
  // max(0.1 |p|, 0.1) (the trust region of newer COLMAP) so that a poor
  // first guess under strong distortion does not overshoot. NaN if the
  // iteration breaks down or does not converge.
  Eigen::Vector2d Invert(const Eigen::Vector2d& distorted) const {
    if (IsZero()) return distorted;
    constexpr int kMaxIterations = 100;
    constexpr double kRelTolerance = 1e-13;
    constexpr double kStepRadius = 0.1;
    Eigen::Vector2d p = distorted;
    for (int i = 0; i < kMaxIterations; ++i) {
      Eigen::Matrix2d j;
      const Eigen::Vector2d residual = Apply(p, &j) - distorted;
      // step = J^-1 residual, with the 2x2 inverse written out.
      const double det = j(0, 0) * j(1, 1) - j(0, 1) * j(1, 0);
      Eigen::Vector2d step(j(1, 1) * residual.x() - j(0, 1) * residual.y(),
                           j(0, 0) * residual.y() - j(1, 0) * residual.x());
      step /= det;
      if (!step.allFinite()) return NaNPoint();
      const double radius = std::max(kStepRadius * p.norm(), kStepRadius);
      const double step_norm = step.norm();
      if (step_norm > radius) step *= radius / step_norm;
      p -= step;
      if (step_norm <= kRelTolerance * (1 + p.norm())) return p;
    }
    return NaNPoint();
  }
};

// The equidistant fisheye projection of OPENCV_FISHEYE: a normalised point p
// at radius r = |p| lies at angle theta = atan(r) from the optical axis and
// maps to the fisheye point theta * p / r (p itself as r -> 0, as COLMAP
// does below machine epsilon).
Eigen::Vector2d FisheyeFromNormal(const Eigen::Vector2d& p) {
  const double r = p.norm();
  if (r <= std::numeric_limits<double>::epsilon()) return p;
  return p * (std::atan(r) / r);
}

// Inverse of FisheyeFromNormal: p = tan(theta) * q / theta for theta = |q|.
// Directions at or beyond 90 degrees from the axis have no normalised
// coordinates: NaN.
Eigen::Vector2d NormalFromFisheye(const Eigen::Vector2d& q) {
  constexpr double kHalfPi = 1.57079632679489661923;
  const double theta = q.norm();
  if (!(theta < kHalfPi)) return NaNPoint();
  if (theta <= std::numeric_limits<double>::epsilon()) return q;
  return q * (std::tan(theta) / theta);
}

// A mapped model's parameters in a common layout: pixel = (fx xd + cx,
// fy yd + cy), where (xd, yd) is the distorted point.
struct Intrinsics {
  double fx = 0;
  double fy = 0;
  double cx = 0;
  double cy = 0;
  Distortion distortion;
  bool fisheye = false;  // distortion applies in fisheye coordinates
};

// Checks the camera and unpacks its parameters; throws for a model without
// mapping or a wrong parameter count.
Intrinsics IntrinsicsOf(const Camera& camera) {
  if (!CameraModelHasMapping(camera.model_id)) {
    throw std::invalid_argument("camera model " + Describe(camera.model_id) +
                                ": image/camera mapping not implemented");
  }
  camera.CheckParams();
  const std::vector<double>& p = camera.params;
  Intrinsics in;
  if (Info(camera.model_id).num_focal_lengths == 1) {
    in.fx = in.fy = p[0];
    in.cx = p[1];
    in.cy = p[2];
  } else {
    in.fx = p[0];
    in.fy = p[1];
    in.cx = p[2];
    in.cy = p[3];
  }
  Distortion& d = in.distortion;
  switch (camera.model_id) {
    case CameraModelId::kSimplePinhole:
    case CameraModelId::kPinhole:
      break;
    case CameraModelId::kSimpleRadial:  // k
      d.a[0] = p[3];
      break;
    case CameraModelId::kRadial:  // k1, k2
      d.a[0] = p[3];
      d.a[1] = p[4];
      break;
    case CameraModelId::kOpenCV:  // k1, k2, p1, p2
      d.a[0] = p[4];
      d.a[1] = p[5];
      d.p1 = p[6];
      d.p2 = p[7];
      break;
    case CameraModelId::kOpenCVFisheye:  // k1, k2, k3, k4 on theta^2..theta^8
      for (int i = 0; i < 4; ++i) d.a[i] = p[4 + i];
      in.fisheye = true;
      break;
    case CameraModelId::kFullOpenCV:  // k1, k2, p1, p2, k3, k4, k5, k6
      d.a[0] = p[4];
      d.a[1] = p[5];
      d.p1 = p[6];
      d.p2 = p[7];
      d.a[2] = p[8];
      for (int i = 0; i < 3; ++i) d.b[i] = p[9 + i];
      break;
    default:  // models without mapping were rejected above
      break;
  }
  return in;
}

}  // namespace

CameraModelId CameraModelIdFromInt(int model_id) {
  if (model_id < 0 || model_id >= kNumModels) {
    throw std::invalid_argument(UnknownIdMessage(model_id));
  }
  return static_cast<CameraModelId>(model_id);
}

std::string CameraModelIdToName(CameraModelId model_id) {
  return Info(model_id).name;
}

CameraModelId CameraModelNameToId(const std::string& model_name) {
  std::string known;
  for (int id = 0; id < kNumModels; ++id) {
    if (model_name == kModels[id].name) return static_cast<CameraModelId>(id);
    known += (id == 0 ? "" : ", ") + std::string(kModels[id].name);
  }
  throw std::invalid_argument("unknown camera model name \"" + model_name +
                              "\" (COLMAP knows " + known + ")");
}

int CameraModelNumFocalLengths(CameraModelId model_id) {
  return Info(model_id).num_focal_lengths;
}

int CameraModelNumParams(CameraModelId model_id) {
  return Info(model_id).num_params;
}

bool CameraModelHasMapping(CameraModelId model_id) {
  return Info(model_id).has_mapping;
}

void Camera::CheckParams() const {
  const int expected = CameraModelNumParams(model_id);
  if (params.size() != static_cast<size_t>(expected)) {
    throw std::invalid_argument("camera " + std::to_string(camera_id) +
                                ": model " + Describe(model_id) + " expects " +
                                std::to_string(expected) + " parameters, got " +
                                std::to_string(params.size()));
  }
}

double Camera::MeanFocalLength() const {
  CheckParams();
  if (Info(model_id).num_focal_lengths == 1) return params[0];
  return (params[0] + params[1]) / 2;
}

// pixel = (fx xd + cx, fy yd + cy) with (xd, yd) = Distort(x, y); for
// OPENCV_FISHEYE the distortion applies to the fisheye point
// (x, y) atan(r) / r, r = |(x, y)|, i.e. xd = x theta_d / r with
// theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8).
Eigen::Vector2d Camera::ImgFromCam(const Eigen::Vector2d& cam_point) const {
  const Intrinsics in = IntrinsicsOf(*this);
  if (!cam_point.allFinite()) return NaNPoint();
  const Eigen::Vector2d undistorted =
      in.fisheye ? FisheyeFromNormal(cam_point) : cam_point;
  const Eigen::Vector2d d = in.distortion.Apply(undistorted, nullptr);
  return Eigen::Vector2d(in.fx * d.x() + in.cx, in.fy * d.y() + in.cy);
}

// (xd, yd) = ((u - cx) / fx, (v - cy) / fy), then the distortion is inverted
// iteratively (closed form for the models without distortion); for
// OPENCV_FISHEYE the result is in fisheye coordinates and mapped back to the
// normalised plane.
Eigen::Vector2d Camera::CamFromImg(const Eigen::Vector2d& image_point) const {
  const Intrinsics in = IntrinsicsOf(*this);
  if (!image_point.allFinite()) return NaNPoint();
  const Eigen::Vector2d distorted((image_point.x() - in.cx) / in.fx,
                                  (image_point.y() - in.cy) / in.fy);
  const Eigen::Vector2d undistorted = in.distortion.Invert(distorted);
  return in.fisheye ? NormalFromFisheye(undistorted) : undistorted;
}

Camera Camera::FromFocalLength(CameraModelId model_id, double focal_length,
                               uint64_t width, uint64_t height) {
  Camera camera;
  camera.model_id = model_id;
  camera.width = width;
  camera.height = height;
  const double cx = width / 2.0;
  const double cy = height / 2.0;
  if (Info(model_id).num_focal_lengths == 1) {
    camera.params = {focal_length, cx, cy};
  } else {
    camera.params = {focal_length, focal_length, cx, cy};
  }
  camera.params.resize(CameraModelNumParams(model_id), 0.0);
  // COLMAP starts FOV at omega = 0.01 rather than 0 (where its formula has a
  // removable singularity).
  if (model_id == CameraModelId::kFOV) camera.params[4] = 1e-2;
  return camera;
}

}  // namespace colmap_lidar
