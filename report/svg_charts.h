// The pieces of report.html: HTML escaping, inline SVG charts (horizontal
// bars, paired histograms) and the top view of a model (its LiDAR cloud,
// stations and station-pair edges). Every figure is a self-contained <svg>
// element: no script, font or image is fetched from anywhere.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Core>

#include "lidar/point_cloud.h"

namespace colmap_lidar {

// Text for HTML element content and attribute values.
std::string HtmlEscape(const std::string& text);
// A number with `digits` significant digits (no exponent for ordinary sizes).
std::string FormatNumber(double value, int digits = 3);

struct Bar {
  std::string label;
  double value = 0;
};
// Horizontal bars, one line per bar: label, bar, value with `unit`.
std::string BarChartSvg(const std::vector<Bar>& bars, const std::string& unit);

// Two histograms on the same bins (the first in grey, the second in
// green): counts[k] over [edges[k], edges[k + 1]) (the last bin open). Bins
// are drawn of equal width, labelled with their lower edge.
struct HistogramLabels {
  std::string title, axis, first = "before", second = "after";
};
std::string PairedHistogramSvg(const HistogramLabels& labels, const std::vector<double>& edges,
                               const std::vector<size_t>& first,
                               const std::vector<size_t>& second);

// A legend of line styles: entries left to right in rows of at most
// `width` pixels, the first row's text at top + 12; *bottom is set below
// the last row.
struct LegendEntry {
  std::string label, color;
  bool dashed = false;
};
std::string LegendSvg(const std::vector<LegendEntry>& entries, double top, double width,
                      double* bottom);

// How a station pair is drawn in a top view.
enum class EdgeKind { kPoseGraph, kBackbone, kGrid, kImage, kCycle, kLeftOut, kOther };
std::string EdgeKindColor(EdgeKind kind);
std::string EdgeKindLabel(EdgeKind kind);
// The kind of the reason a validation gives ("grid", "image", "cycle").
EdgeKind EdgeKindOfReason(const std::string& reason);

// Stations with an error are drawn green (0) to red (this many metres or
// more: colmap_lidar_eval's default threshold of a wrong registration).
inline constexpr double kErrorColorScaleM = 0.25;

struct TopViewStation {
  std::string name;
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  // Error against ground truth (metres), negative when unknown; colours
  // the station when any is known.
  double error_m = -1;
};
struct TopViewEdge {
  size_t a = 0, b = 0;  // indices into the stations
  EdgeKind kind = EdgeKind::kPoseGraph;
  std::string title;  // tooltip
};
struct TopView {
  std::vector<TopViewStation> stations;
  std::vector<TopViewEdge> edges;
  // World up (unit) and the in-plane axis drawn to the right.
  Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
  Eigen::Vector3d right = Eigen::Vector3d::UnitX();
  // Drawn below everything: points with their colour (grey when the cloud
  // has no colours: darker higher up).
  const PointCloud* cloud = nullptr;
  // A second trajectory (ground truth) drawn as a line under the stations,
  // one point per station (same order), with a segment to each station.
  std::vector<Eigen::Vector3d> reference;
  int size_px = 760;
  int cloud_cell_px = 3;  // the cloud is drawn as cells of this side
};

// The top view as one <svg>: the stations' extent plus a margin is shown;
// cloud points outside it are left out.
std::string TopViewSvg(const TopView& view);

// Up from cameras' orientations (cam_from_world rotations of level
// cameras: image y points down), and the stations' main direction in the
// plane as "right" (any in-plane axis when they do not spread).
void ChooseTopViewAxes(const std::vector<Eigen::Matrix3d>& cam_from_world_rotations,
                       const std::vector<Eigen::Vector3d>& centers, Eigen::Vector3d* up,
                       Eigen::Vector3d* right);

}  // namespace colmap_lidar
