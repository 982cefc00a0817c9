// Image evidence through LiDAR depth: the check of a relative motion where
// the scans' geometry cannot tell it from a wrong one (a shift along a flat
// wall, a turn of a symmetric footprint).
//
// Under a motion left_j_from_left_i every keypoint of station i's image that
// the station's scan gives a depth is carried into station j's image of the
// same camera; where it lands inside the image and is not hidden behind
// station j's scan, the keypoint is predicted co-visible, and it is
// confirmed when station j's image has a keypoint within the motion's
// uncertainty of the predicted position whose descriptor agrees (SIFT
// angle). Keypoints with a look-alike elsewhere in their own image belong to
// a repeated pattern and are counted apart. Under the true motion the
// distinctive keypoints are confirmed about as often as the repeated ones;
// under a wrong motion through a repeated pattern only the repeated ones
// are, and the distinctive ones that the other image sees are found there,
// but away from where the motion puts them (conflicts). Both directions and
// both cameras count.
//
// Frames: cam_from_rig of each camera (rig.json), lidar_from_rig for the
// scans' depth, motions left_j_from_left_i.
#pragma once

#include <array>
#include <cstdint>
#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "colmap_ext/camera_models.h"
#include "colmap_ext/database.h"
#include "base/rigid3.h"
#include "stereo_rig/relative_motion.h"
#include "stereo_rig/stations.h"

namespace colmap_lidar {

struct ImageConsistencyOptions {
  // Depth images: the scan projected into each camera, the nearest depth per
  // square of depth_cell_px pixels; a keypoint takes the depths of the
  // squares around it (3 x 3) and none where they disagree by more than
  // max_relative_depth_spread (a depth edge).
  double depth_cell_px = 4;
  double max_relative_depth_spread = 0.1;
  // Occlusion: a predicted point more than this fraction (plus 5 cm) behind
  // the target scan's depth at its pixel is hidden there.
  double occlusion_margin = 0.05;
  // Search radius around a predicted position, pixels:
  //   base_radius_px + f * (translation_uncertainty_m
  //                         + relative_translation_uncertainty * |t|) / depth,
  // at most max_radius_px (the motion's and the depth's uncertainty seen at
  // the point's distance).
  double base_radius_px = 4;
  double translation_uncertainty_m = 0.02;
  double relative_translation_uncertainty = 0.05;
  double max_radius_px = 40;
  // Descriptors agree below this angle (radians; COLMAP's matcher: 0.7).
  double max_descriptor_angle = 0.3;
  // A keypoint with a look-alike (descriptor angle below max_repeat_angle)
  // farther than repeat_min_distance_px in its own image belongs to a
  // repeated pattern: it says nothing about where the view is.
  double repeat_min_distance_px = 12;
  double max_repeat_angle = 0.3;
  // A pattern repeated in the world need not repeat inside one image (a
  // panel cut by the image border, seen obliquely, or the only one in
  // view). Each image is therefore also compared with the same camera's
  // image of the repeat_compare_stations stations it shares the most
  // verified matches with (COLMAP's two_view_geometries; 0: off): a keypoint
  // belongs to a repeated pattern when one of those images holds two
  // look-alikes of it more than repeat_min_distance_px apart (one world
  // point is seen once per image).
  int repeat_compare_stations = 6;
  // Distinctive keypoints (no look-alike in their own image) that are not
  // confirmed are looked for all over the target image, at most this many
  // per direction and camera: found elsewhere, they contradict the motion.
  int max_conflict_searches = 100;
  // The verdict, over both directions and both cameras, on the distinctive
  // co-visible keypoints (no look-alike in their own image): the motion
  // fails when
  // - the unconfirmed ones found elsewhere in the target image, scaled to
  //   all unconfirmed ones, outnumber max_conflict_ratio times the
  //   confirmed ones (and are at least min_conflicts, and at least
  //   min_conflict_rate of those searched): the view is there, but not
  //   where the motion puts it;
  // - or their confirmation rate is below min_distinct_rate ("unconfirmed");
  // - or the confirmations gather in a few places ("concentrated"): of the
  //   cells (cells_x x cells_y of each source image) where the pair's rate
  //   leads to expect at least min_expected_per_cell confirmations, more
  //   than max_dead_cell_fraction are dead, with fewer than dead_cell_rate
  //   times the expected (judged with min_cells such cells; off at 1);
  // - or the rate is below min_distinct_to_repeated times the rate of the
  //   repeated keypoints in a view the repeated pattern dominates (below),
  //   or below min_distinct_to_repeated_any_share times it in any view with
  //   min_repeated_covisible of them ("only_repeated"): only the repeated
  //   pattern agrees.
  // With fewer than min_covisible distinctive co-visible keypoints the motion
  // is not judged (passes).
  double max_conflict_ratio = 0.5;
  // ... and when at least min_conflict_rate of the keypoints searched are
  // found elsewhere: a distinctive keypoint has a chance look-alike
  // somewhere in a textured image a few times in a hundred under the true
  // motion too, which, scaled to many unconfirmed keypoints, would
  // outnumber a wide-baseline motion's confirmations.
  double min_conflict_rate = 0.1;
  int cells_x = 6;
  int cells_y = 4;
  double min_expected_per_cell = 4;
  double dead_cell_rate = 0.25;
  double max_dead_cell_fraction = 1.0;
  int min_cells = 6;
  int min_conflicts = 10;
  double min_distinct_rate = 0.003;
  double min_distinct_to_repeated = 0.35;
  // In any view with at least min_repeated_covisible repeated co-visible
  // keypoints, whatever their share, a distinctive rate below this times the
  // repeated one fails the motion too (only_repeated): the repeated pattern
  // agrees and almost nothing else does. (KITTI 02's correct motions: 0.26
  // and more; wrong turns of the facade scenes' footprint, where the
  // pattern is a fifth of the view: 0.01-0.1.)
  double min_distinct_to_repeated_any_share = 0.15;
  int min_covisible = 40;
  // The only_repeated rule needs a view dominated by a repeated pattern:
  // at least min_repeated_covisible repeated co-visible keypoints, and at
  // least min_repeated_share of all co-visible ones. (Elsewhere, as on
  // KITTI, the repeated keypoints are the strong man-made corners and
  // confirm more often than the distinctive ones, vegetation among them,
  // under the true motion: 16-21% of KITTI 02's co-visible keypoints are
  // repeated, and there the distinctive ones confirm at 0.26-0.4 times the
  // rate of the repeated ones; on the facade scenes mostly 30% and more.)
  int min_repeated_covisible = 200;
  double min_repeated_share = 0.25;
  bool Check(std::string* error) const;
};

// A depth image of one camera from one scan: per square, the smallest depth
// (camera z, metres) of the scan points projected into it; 0 where none.
class DepthImage {
 public:
  DepthImage() = default;
  // points_in_cam: the scan in the camera's frame.
  DepthImage(const Camera& camera, const std::vector<Eigen::Vector3d>& points_in_cam,
             double cell_px);
  bool empty() const { return cols_ == 0; }
  // The depth at a pixel from the squares around it; 0 where there is none
  // or they disagree (relative spread above max_relative_spread).
  double DepthAt(const Eigen::Vector2d& pixel, double max_relative_spread) const;
  // The nearest depth of the square of the pixel, 0 where none.
  double NearestAt(const Eigen::Vector2d& pixel) const;

 private:
  int cols_ = 0, rows_ = 0;
  double cell_px_ = 4;
  std::vector<float> depth_;
};

// Keypoints and descriptors of one image, with a bucket index for radius
// searches.
struct ImageFeatures {
  uint32_t image_id = 0;
  std::vector<Eigen::Vector2f> keypoints;
  std::vector<uint8_t> descriptors;  // 128 per keypoint
  std::vector<float> inverse_norms;  // 1 / |descriptor|, 0 for a zero one
  // 1 where the image has a look-alike of the keypoint (descriptor angle
  // below the check's max_repeat_angle) more than repeat_min_distance_px
  // away: a keypoint of a repeated pattern. Empty: none computed.
  std::vector<uint8_t> repeated;
  // Buckets of bucket_px pixels, row-major, keypoint indices.
  double bucket_px = 16;
  int bucket_cols = 0, bucket_rows = 0;
  std::vector<std::vector<uint32_t>> buckets;
  void BuildBuckets(double width, double height);
  // Smallest descriptor angle (radians) between `descriptor` (128 bytes,
  // inverse norm given) and the keypoints within `radius` of `center`;
  // a large value (10) when none is within.
  double NearestDescriptorAngle(const Eigen::Vector2d& center, double radius,
                                const uint8_t* descriptor, float inverse_norm) const;
  // Fills `repeated`.
  void FindRepeated(double min_distance_px, double max_angle);
  // Per keypoint, what `other` (an image of another station) holds of its
  // look-alikes (descriptor angle below max_angle): 0 none, 1 one place,
  // 2 two places more than min_distance_px apart.
  std::vector<uint8_t> LookAlikesIn(const ImageFeatures& other, double min_distance_px,
                                    double max_angle) const;
  // Both ways from one product of the descriptors: first = LookAlikesIn(other)
  // for this image's keypoints, second = other.LookAlikesIn(*this) for
  // other's (to float rounding).
  std::pair<std::vector<uint8_t>, std::vector<uint8_t>> LookAlikesBothWays(
      const ImageFeatures& other, double min_distance_px, double max_angle) const;
};

// What the check needs of every station: per camera (left, right) the
// image's features and the depth image of the station's scan.
struct StationImageEvidence {
  struct View {
    bool usable = false;  // features and depth both present
    ImageFeatures features;
    DepthImage depth;
  };
  std::vector<std::array<View, 2>> stations;  // [station][kLeftCamera / kRightCamera]
  StereoRig rig;
  std::vector<std::string> warnings;
  // True between ReleaseDescriptors and ReloadDescriptors: the features'
  // descriptors are empty and the check cannot run.
  bool descriptors_released = false;
  size_t NumUsableStations() const;
};

// The descriptors are most of what the evidence holds (128 bytes a
// keypoint, 150 MB at 300 stations): the mapper frees them while the
// evidence is idle (during the joint adjustment) and reads them back from
// the database after. Reloading checks that each image still has as many
// descriptors as keypoints, and throws std::runtime_error naming the image
// otherwise; it does nothing unless they were released.
void ReleaseDescriptors(StationImageEvidence* evidence);
void ReloadDescriptors(const Database& database, StationImageEvidence* evidence);

// Per station, the other stations with verified matches to it in
// `database` (two_view_geometries' inliers over the stations' images), the
// most first; stations without any have none.
std::vector<std::vector<size_t>> MatchPartners(const Database& database,
                                               const StationSet& stations);

// Marks repeated (ORs into ImageFeatures::repeated, which must be filled)
// the keypoints of which one of the same camera's images of the first
// options.repeat_compare_stations stations in partners[s] holds two
// look-alikes more than repeat_min_distance_px apart; see
// ImageConsistencyOptions::repeat_compare_stations.
void MarkRepeatedAcrossStations(const std::vector<std::vector<size_t>>& partners,
                                const ImageConsistencyOptions& options, int num_threads,
                                StationImageEvidence* evidence);

// Reads the keypoints and descriptors of the stations' images (and finds
// their look-alikes, in their own image and in those of their
// MatchPartners), then builds the depth images of their scans
// (BuildDepthImages), in parallel. A station without a scan, an unreadable
// scan or an image without descriptors takes no part (a warning for the
// scans).
StationImageEvidence BuildStationImageEvidence(const Database& database,
                                               const StationSet& stations, const StereoRig& rig,
                                               const Rigid3d& lidar_from_rig,
                                               const ImageConsistencyOptions& options,
                                               int num_threads, std::ostream* log);

// The depth images of `evidence` (built from `stations`) again for another
// lidar_from_rig: the features do not depend on it. Replaces the warnings.
void BuildDepthImages(const StationSet& stations, const Rigid3d& lidar_from_rig,
                      const ImageConsistencyOptions& options, int num_threads, std::ostream* log,
                      StationImageEvidence* evidence);

struct ImageConsistency {
  bool checked = false;  // enough distinctive co-visible keypoints to judge
  // Predicted co-visible keypoints, both ways, both cameras, and those
  // confirmed; distinctive ones (no look-alike in their own image) and
  // repeated ones apart.
  size_t num_distinct_covisible = 0;
  size_t num_distinct_confirmed = 0;
  size_t num_distinct_searched = 0;     // unconfirmed, looked for all over the target
  size_t num_distinct_conflicting = 0;  // ... and found away from the prediction
  size_t num_repeated_covisible = 0;
  size_t num_repeated_confirmed = 0;
  double distinct_rate = 0;   // num_distinct_confirmed / num_distinct_covisible
  double repeated_rate = 0;   // num_repeated_confirmed / num_repeated_covisible (0 if none)
  double conflict_rate = 0;   // num_distinct_conflicting / num_distinct_searched (0 if none)
  int num_cells = 0;          // cells judged
  int num_dead_cells = 0;
  double dead_cell_fraction = 0;  // num_dead_cells / num_cells (0 if none)
  bool valid = true;          // passes (also when not checked)
  // Why it failed: "conflicts", "unconfirmed", "concentrated" or
  // "only_repeated"; empty
  // when valid.
  std::string reason;
};

ImageConsistency CheckImageConsistency(const StationImageEvidence& evidence, int station_i,
                                       int station_j, const Rigid3d& left_j_from_left_i,
                                       const ImageConsistencyOptions& options);

}  // namespace colmap_lidar
