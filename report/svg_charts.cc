#include "report/svg_charts.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>
#include <unordered_map>

#include <Eigen/Eigenvalues>

namespace colmap_lidar {

std::string HtmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string FormatNumber(double value, int digits) {
  if (!std::isfinite(value)) return "n/a";
  char text[64];
  std::snprintf(text, sizeof(text), "%.*g", digits, value);
  return text;
}

namespace {

// One decimal: coordinates of the figures.
std::string Px(double v) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.1f", v);
  return text;
}

std::string Text(double x, double y, const std::string& text, const std::string& attributes = "") {
  return "<text x=\"" + Px(x) + "\" y=\"" + Px(y) + "\"" + attributes + ">" + HtmlEscape(text) +
         "</text>";
}

}  // namespace

std::string BarChartSvg(const std::vector<Bar>& bars, const std::string& unit) {
  const double label_w = 470, bar_w = 330, row_h = 22;
  double max_value = 0;
  for (const Bar& b : bars) max_value = std::max(max_value, b.value);
  const double height = row_h * static_cast<double>(bars.size()) + 10;
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << Px(label_w + bar_w + 90)
      << "\" height=\"" << Px(height) << "\" font-family=\"sans-serif\" font-size=\"12\">";
  for (size_t i = 0; i < bars.size(); ++i) {
    const double y = 5 + row_h * static_cast<double>(i);
    const double w = max_value > 0 ? bar_w * bars[i].value / max_value : 0;
    std::string label = bars[i].label;
    if (label.size() > 72) label = label.substr(0, 69) + "...";
    svg << "<g><title>" << HtmlEscape(bars[i].label) << "</title>"
        << Text(label_w - 6, y + 15, label, " text-anchor=\"end\"") << "</g><rect x=\""
        << Px(label_w) << "\" y=\"" << Px(y + 3) << "\" width=\"" << Px(std::max(w, 1.0))
        << "\" height=\"" << Px(row_h - 6) << "\" fill=\"#4a78b5\"/>"
        << Text(label_w + w + 6, y + 15, FormatNumber(bars[i].value) + " " + unit);
  }
  svg << "</svg>";
  return svg.str();
}

std::string PairedHistogramSvg(const HistogramLabels& labels, const std::vector<double>& edges,
                               const std::vector<size_t>& before,
                               const std::vector<size_t>& after) {
  const size_t bins = std::min({edges.size(), before.size(), after.size()});
  const double left = 50, plot_w = 420, plot_h = 150, top = 24, bottom = 46;
  size_t max_count = 1;
  for (size_t k = 0; k < bins; ++k) max_count = std::max({max_count, before[k], after[k]});
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << Px(left + plot_w + 20)
      << "\" height=\"" << Px(top + plot_h + bottom) << "\" font-family=\"sans-serif\" "
      << "font-size=\"11\">" << Text(left, 14, labels.title, " font-weight=\"bold\"");
  svg << "<line x1=\"" << Px(left) << "\" y1=\"" << Px(top + plot_h) << "\" x2=\""
      << Px(left + plot_w) << "\" y2=\"" << Px(top + plot_h) << "\" stroke=\"#333\"/>";
  svg << Text(left - 4, top + 8, std::to_string(max_count), " text-anchor=\"end\"")
      << Text(left - 4, top + plot_h, "0", " text-anchor=\"end\"");
  const double bin_w = bins > 0 ? plot_w / static_cast<double>(bins) : plot_w;
  for (size_t k = 0; k < bins; ++k) {
    const double x = left + bin_w * static_cast<double>(k);
    const double hb = plot_h * static_cast<double>(before[k]) / static_cast<double>(max_count);
    const double ha = plot_h * static_cast<double>(after[k]) / static_cast<double>(max_count);
    svg << "<rect x=\"" << Px(x + 1) << "\" y=\"" << Px(top + plot_h - hb) << "\" width=\""
        << Px(bin_w / 2 - 1) << "\" height=\"" << Px(hb) << "\" fill=\"#aaa\"><title>" << HtmlEscape(labels.first) << ": "
        << before[k] << "</title></rect>";
    svg << "<rect x=\"" << Px(x + bin_w / 2) << "\" y=\"" << Px(top + plot_h - ha)
        << "\" width=\"" << Px(bin_w / 2 - 1) << "\" height=\"" << Px(ha)
        << "\" fill=\"#2e7d32\"><title>" << HtmlEscape(labels.second) << ": " << after[k] << "</title></rect>";
    if (k % 4 == 0) {
      svg << Text(x, top + plot_h + 14, FormatNumber(edges[k], 2));
    }
  }
  svg << Text(left, top + plot_h + 30, labels.axis)
      << "<rect x=\"" << Px(left + plot_w - 150) << "\" y=\"" << Px(top + plot_h + 34)
      << "\" width=\"10\" height=\"10\" fill=\"#aaa\"/>"
      << Text(left + plot_w - 136, top + plot_h + 43, labels.first)
      << "<rect x=\"" << Px(left + plot_w - 80) << "\" y=\"" << Px(top + plot_h + 34)
      << "\" width=\"10\" height=\"10\" fill=\"#2e7d32\"/>"
      << Text(left + plot_w - 66, top + plot_h + 43, labels.second) << "</svg>";
  return svg.str();
}

std::string LegendSvg(const std::vector<LegendEntry>& entries, double top, double width,
                      double* bottom) {
  std::ostringstream svg;
  double x = 6, y = top + 12;
  for (const LegendEntry& e : entries) {
    const double w = 30 + 5.6 * static_cast<double>(e.label.size());
    if (x > 6 && x + w > width) {
      x = 6;
      y += 16;
    }
    svg << "<line x1=\"" << Px(x) << "\" y1=\"" << Px(y - 4) << "\" x2=\"" << Px(x + 18)
        << "\" y2=\"" << Px(y - 4) << "\" stroke=\"" << e.color << "\" stroke-width=\"2\""
        << (e.dashed ? " stroke-dasharray=\"5 3\"" : "") << "/>" << Text(x + 22, y, e.label);
    x += w;
  }
  *bottom = entries.empty() ? top + 4 : y + 8;
  return svg.str();
}

std::string EdgeKindColor(EdgeKind kind) {
  switch (kind) {
    case EdgeKind::kPoseGraph: return "#2e7d32";
    case EdgeKind::kBackbone: return "#00838f";
    case EdgeKind::kGrid: return "#d32f2f";
    case EdgeKind::kImage: return "#ef6c00";
    case EdgeKind::kCycle: return "#8e24aa";
    case EdgeKind::kLeftOut: return "#1565c0";
    case EdgeKind::kOther: return "#616161";
  }
  return "#616161";
}

std::string EdgeKindLabel(EdgeKind kind) {
  switch (kind) {
    case EdgeKind::kPoseGraph: return "in the pose graph";
    case EdgeKind::kBackbone: return "rejected: the LiDAR backbone's prediction";
    case EdgeKind::kGrid: return "rejected: LiDAR grid check";
    case EdgeKind::kImage: return "rejected: image check";
    case EdgeKind::kCycle: return "rejected: cycle check";
    case EdgeKind::kLeftOut: return "left out of the pose graph (far from the tree)";
    case EdgeKind::kOther: return "rejected (other)";
  }
  return "";
}

EdgeKind EdgeKindOfReason(const std::string& reason) {
  if (reason == "backbone") return EdgeKind::kBackbone;
  if (reason == "grid") return EdgeKind::kGrid;
  if (reason == "image") return EdgeKind::kImage;
  if (reason == "cycle") return EdgeKind::kCycle;
  return EdgeKind::kOther;
}

void ChooseTopViewAxes(const std::vector<Eigen::Matrix3d>& cam_from_world_rotations,
                       const std::vector<Eigen::Vector3d>& centers, Eigen::Vector3d* up,
                       Eigen::Vector3d* right) {
  Eigen::Vector3d down = Eigen::Vector3d::Zero();
  for (const Eigen::Matrix3d& r : cam_from_world_rotations) down += r.transpose().col(1);
  if (down.norm() > 1e-6 * std::max<size_t>(1, cam_from_world_rotations.size())) {
    *up = -down.normalized();
  } else {
    *up = Eigen::Vector3d::UnitZ();
  }
  // The stations' main direction, projected into the plane.
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& c : centers) mean += c;
  if (!centers.empty()) mean /= static_cast<double>(centers.size());
  Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
  const Eigen::Matrix3d in_plane = Eigen::Matrix3d::Identity() - *up * up->transpose();
  for (const Eigen::Vector3d& c : centers) {
    const Eigen::Vector3d d = in_plane * (c - mean);
    scatter += d * d.transpose();
  }
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
  Eigen::Vector3d main = eigen.eigenvectors().col(2);
  main = in_plane * main;
  if (main.norm() < 1e-6) {
    main = in_plane * Eigen::Vector3d::UnitX();
    if (main.norm() < 1e-6) main = in_plane * Eigen::Vector3d::UnitY();
  }
  *right = main.normalized();
}

std::string TopViewSvg(const TopView& view) {
  const Eigen::Vector3d forward = view.up.cross(view.right).normalized();
  auto plane = [&](const Eigen::Vector3d& p) {
    return Eigen::Vector2d(p.dot(view.right), p.dot(forward));
  };
  Eigen::Vector2d low(0, 0), high(0, 0);
  bool any = false;
  auto extend = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector2d q = plane(p);
    if (!q.allFinite()) return;
    low = any ? low.cwiseMin(q) : q;
    high = any ? high.cwiseMax(q) : q;
    any = true;
  };
  for (const TopViewStation& s : view.stations) extend(s.center);
  for (const Eigen::Vector3d& r : view.reference) extend(r);
  const double span = (high - low).maxCoeff();
  const double margin = std::max(0.15 * span, 6.0);
  low -= Eigen::Vector2d::Constant(margin);
  high += Eigen::Vector2d::Constant(margin);
  const Eigen::Vector2d extent = high - low;
  const double scale = view.size_px / std::max(extent.x(), extent.y());
  const double width = extent.x() * scale, height = extent.y() * scale;
  auto to_px = [&](const Eigen::Vector3d& p) {
    const Eigen::Vector2d q = plane(p);
    return Eigen::Vector2d((q.x() - low.x()) * scale, (high.y() - q.y()) * scale);
  };

  // The legend below the view, in as many rows as its entries need.
  std::vector<LegendEntry> legend;
  std::set<EdgeKind> kinds;
  for (const TopViewEdge& e : view.edges) {
    if (e.a < view.stations.size() && e.b < view.stations.size()) kinds.insert(e.kind);
  }
  for (EdgeKind kind : kinds) {
    legend.push_back({EdgeKindLabel(kind), EdgeKindColor(kind), kind != EdgeKind::kPoseGraph});
  }
  if (!view.reference.empty()) legend.push_back({"ground truth", "#000", true});
  double legend_bottom = 0;
  const std::string legend_svg = LegendSvg(legend, height + 4, width, &legend_bottom);

  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << Px(width) << "\" height=\""
      << Px(legend_bottom) << "\" font-family=\"sans-serif\" font-size=\"10\">"
      << "<rect width=\"" << Px(width) << "\" height=\"" << Px(height)
      << "\" fill=\"#fbfbf8\" stroke=\"#999\"/>";

  // The cloud, as cells: the highest point of a cell gives its colour (the
  // highest one an image saw, where the cloud is coloured and any was).
  if (view.cloud != nullptr && !view.cloud->points.empty()) {
    const PointCloud& cloud = *view.cloud;
    const bool colors = cloud.has_colors();
    const int cell = std::max(1, view.cloud_cell_px);
    const int cols = static_cast<int>(width) / cell + 1;
    const int rows = static_cast<int>(height) / cell + 1;
    std::unordered_map<int64_t, std::pair<double, size_t>> top;  // cell -> (height, point)
    std::vector<double> heights;
    for (size_t i = 0; i < cloud.points.size(); ++i) {
      const Eigen::Vector2d px = to_px(cloud.points[i]);
      if (!(px.x() >= 0 && px.y() >= 0 && px.x() < width && px.y() < height)) continue;
      const int64_t key = static_cast<int64_t>(px.y() / cell) * cols + static_cast<int64_t>(px.x() / cell);
      const double h = cloud.points[i].dot(view.up);
      heights.push_back(h);
      // Seen points rank above every unseen one.
      const double rank = h + (colors && cloud.seen[i] ? 1e6 : 0.0);
      auto [it, inserted] = top.try_emplace(key, rank, i);
      if (!inserted && rank > it->second.first) it->second = {rank, i};
    }
    double h_low = 0, h_high = 1;
    if (!heights.empty()) {
      std::sort(heights.begin(), heights.end());
      h_low = heights[heights.size() / 20];
      h_high = heights[heights.size() - 1 - heights.size() / 20];
    }
    std::map<int, std::string> paths;  // quantised colour -> path data
    for (const auto& [key, entry] : top) {
      Rgb color;
      if (colors) {
        color = cloud.colors[entry.second];
      } else {
        const double h = cloud.points[entry.second].dot(view.up);
        const double t = h_high > h_low ? std::clamp((h - h_low) / (h_high - h_low), 0.0, 1.0) : 0.5;
        const auto g = static_cast<uint8_t>(200 - 150 * t);
        color = Rgb(g, g, g);
      }
      const int q = (color[0] >> 4) << 8 | (color[1] >> 4) << 4 | (color[2] >> 4);
      const int64_t x = (key % cols) * cell, y = (key / cols) * cell;
      paths[q] += "M" + std::to_string(x) + " " + std::to_string(y) + "h" + std::to_string(cell) +
                  "v" + std::to_string(cell) + "h-" + std::to_string(cell) + "z";
    }
    (void)rows;
    for (const auto& [q, d] : paths) {
      char fill[8];
      std::snprintf(fill, sizeof(fill), "#%x%x%x", (q >> 8) & 15, (q >> 4) & 15, q & 15);
      svg << "<path fill=\"" << fill << "\" d=\"" << d << "\"/>";
    }
  }

  // The reference trajectory and each station's offset from it.
  if (!view.reference.empty()) {
    svg << "<polyline fill=\"none\" stroke=\"#000\" stroke-width=\"1.5\" stroke-dasharray=\"5 3\" "
           "points=\"";
    for (const Eigen::Vector3d& r : view.reference) {
      const Eigen::Vector2d p = to_px(r);
      svg << Px(p.x()) << "," << Px(p.y()) << " ";
    }
    svg << "\"/>";
    for (size_t i = 0; i < view.reference.size() && i < view.stations.size(); ++i) {
      const Eigen::Vector2d a = to_px(view.reference[i]), b = to_px(view.stations[i].center);
      svg << "<line x1=\"" << Px(a.x()) << "\" y1=\"" << Px(a.y()) << "\" x2=\"" << Px(b.x())
          << "\" y2=\"" << Px(b.y()) << "\" stroke=\"#d32f2f\" stroke-width=\"1\"/>";
    }
  }

  // Edges: the pose graph's first, the rejected ones over them.
  for (int pass = 0; pass < 2; ++pass) {
    for (const TopViewEdge& e : view.edges) {
      if ((e.kind == EdgeKind::kPoseGraph) != (pass == 0)) continue;
      if (e.a >= view.stations.size() || e.b >= view.stations.size()) continue;
      const Eigen::Vector2d a = to_px(view.stations[e.a].center), b = to_px(view.stations[e.b].center);
      const bool graph = e.kind == EdgeKind::kPoseGraph;
      svg << "<line x1=\"" << Px(a.x()) << "\" y1=\"" << Px(a.y()) << "\" x2=\"" << Px(b.x())
          << "\" y2=\"" << Px(b.y()) << "\" stroke=\"" << EdgeKindColor(e.kind)
          << "\" stroke-width=\"" << (graph ? "1.2" : "2") << "\""
          << (graph ? " stroke-opacity=\"0.7\"" : " stroke-dasharray=\"6 3\"") << "><title>"
          << HtmlEscape(e.title) << "</title></line>";
    }
  }

  // Stations, with their names where there is room.
  bool any_error = false;
  for (const TopViewStation& s : view.stations) any_error = any_error || s.error_m >= 0;
  // A label only where it overlaps none drawn before.
  std::vector<Eigen::Vector2d> labelled;
  for (size_t i = 0; i < view.stations.size(); ++i) {
    const TopViewStation& s = view.stations[i];
    const Eigen::Vector2d p = to_px(s.center);
    std::string fill = "#0d47a1";
    if (any_error && s.error_m >= 0) {
      const double t = std::clamp(s.error_m / kErrorColorScaleM, 0.0, 1.0);
      char color[8];
      std::snprintf(color, sizeof(color), "#%02x%02x30", static_cast<int>(40 + 215 * t),
                    static_cast<int>(160 - 120 * t));
      fill = color;
    }
    svg << "<circle cx=\"" << Px(p.x()) << "\" cy=\"" << Px(p.y()) << "\" r=\"4\" fill=\"" << fill
        << "\" stroke=\"#fff\" stroke-width=\"1\"><title>" << HtmlEscape(s.name)
        << (s.error_m >= 0 ? ": error " + FormatNumber(s.error_m) + " m" : "") << "</title></circle>";
    bool room = true;
    for (const Eigen::Vector2d& q : labelled) {
      room = room && (std::abs(q.x() - p.x()) > 6.5 * static_cast<double>(s.name.size()) ||
                      std::abs(q.y() - p.y()) > 12);
    }
    if (room) {
      labelled.push_back(p);
      svg << Text(p.x() + 5, p.y() - 5, s.name,
                  " fill=\"#0d47a1\" stroke=\"#fff\" stroke-width=\"3\" paint-order=\"stroke\"");
    }
  }

  // Legend and scale bar.
  svg << legend_svg;
  double bar_m = std::pow(10.0, std::floor(std::log10(std::max(extent.x() / 5, 1e-3))));
  const double bar_px = bar_m * scale;
  svg << "<line x1=\"" << Px(width - bar_px - 10) << "\" y1=\"" << Px(height - 10) << "\" x2=\""
      << Px(width - 10) << "\" y2=\"" << Px(height - 10) << "\" stroke=\"#000\" stroke-width=\"3\"/>"
      << Text(width - bar_px - 10, height - 14, FormatNumber(bar_m) + " m");
  svg << "</svg>";
  return svg.str();
}

}  // namespace colmap_lidar
