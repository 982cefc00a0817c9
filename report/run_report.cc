#include "report/run_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "base/atomic_file.h"
#include "base/csv.h"
#include "colmap_ext/sparse_model.h"
#include "eval/evaluation.h"
#include "lidar/scan_io.h"
#include "report/svg_charts.h"
#include "sfm/pair_validation.h"

namespace colmap_lidar {
namespace {

namespace fs = std::filesystem;
using Json = nlohmann::ordered_json;  // the stages in the order they ran

constexpr const char* kStyle =
    "body{font-family:sans-serif;margin:24px;max-width:1100px;color:#222}"
    "h1{font-size:22px}h2{font-size:18px;margin-top:32px;border-bottom:1px solid #ccc}"
    ".attention{background:#fff4e5;border:1px solid #f0b46c;padding:8px 16px}"
    ".fine{background:#eef7ee;border:1px solid #9c9;padding:8px 16px}"
    "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:2px 6px;"
    "text-align:left}figure{margin:12px 0}figcaption{font-size:13px;color:#444}"
    ".swatch{display:inline-block;width:10px;height:10px;margin-right:4px}";

std::string Head(const std::string& title) {
  return std::string("<!DOCTYPE html>\n") + kHtmlReportMarker +
         "\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>" + HtmlEscape(title) +
         "</title><style>" + kStyle + "</style></head><body>\n<h1>" + HtmlEscape(title) +
         "</h1>\n";
}

Json ReadJson(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path + ": cannot open the run's report");
  try {
    return Json::parse(in);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": not valid JSON (" + std::string(e.what()) + ")");
  }
}

// A field of report.json, or `fallback` when absent or of another type.
template <typename T>
T Get(const Json& json, const char* key, T fallback) {
  const auto it = json.find(key);
  if (it == json.end() || it->is_null()) return fallback;
  try {
    return it->get<T>();
  } catch (const std::exception&) {
    return fallback;
  }
}

std::string Cell(const std::string& text) { return "<td>" + HtmlEscape(text) + "</td>"; }
std::string Cell(double value) { return "<td>" + FormatNumber(value) + "</td>"; }

// A table cell with the colour and the words of why a pair was rejected.
std::string ReasonCell(EdgeKind kind) {
  return "<td><span class=\"swatch\" style=\"background:" + EdgeKindColor(kind) + "\"></span>" +
         HtmlEscape(EdgeKindLabel(kind)) + "</td>";
}

std::string NumberOrDash(const Json& value) {
  return value.is_number() ? FormatNumber(value.get<double>()) : "-";
}

// The ground truth's camera centres and rotations by image name.
struct TruthPoses {
  SparseModel model;
  std::map<std::string, const Image*> by_name;
};

// One station of a model, as report.json lists it.
struct ReportStation {
  std::string name, image;
  Eigen::Vector3d center;
};

std::vector<ReportStation> StationsOf(const Json& model, const std::string& report_path) {
  std::vector<ReportStation> stations;
  for (const Json& s : model.value("stations", Json::array())) {
    const Json center = s.value("center", Json::array());
    if (!center.is_array() || center.size() != 3 || !center[0].is_number()) {
      throw std::runtime_error(report_path + ": a station of model " +
                               model.value("path", std::string("?")) + " has no centre");
    }
    stations.push_back({s.value("name", std::string()), s.value("image", std::string()),
                        Eigen::Vector3d(center[0].get<double>(), center[1].get<double>(),
                                        center[2].get<double>())});
  }
  return stations;
}

// The model's folder: report.json's path, resolved beside report.json when
// the run was given a relative output path elsewhere.
std::string ModelFolder(const std::string& output_path, const Json& model, size_t k) {
  const std::string listed = model.value("path", std::string());
  const std::string local = output_path + "/" + std::to_string(k);
  if (fs::is_directory(local)) return local;
  return listed;
}

// The coloured cloud as the first station's left camera faces it
// (orthographic, the nearest point of each cell), the points in front of
// that camera only; the stations not behind it drawn where they stand.
std::string FrontView(const SparseModel& sparse, const std::vector<ReportStation>& stations,
                      const PointCloud& cloud) {
  const ReportStation& first = stations.front();
  const Image* camera = nullptr;
  for (const auto& [id, image] : sparse.images) {
    if (image.name == first.image) camera = &image;
  }
  if (camera == nullptr) return "";
  const Eigen::Matrix3d world_from_cam = camera->cam_from_world.rotation.toRotationMatrix().transpose();
  const Eigen::Vector3d center = camera->cam_from_world.Inverse().translation;
  const Eigen::Vector3d forward = world_from_cam.col(2);
  PointCloud in_front;
  for (size_t i = 0; i < cloud.points.size(); ++i) {
    if ((cloud.points[i] - center).dot(forward) < 0.5) continue;
    in_front.points.push_back(cloud.points[i]);
    in_front.colors.push_back(cloud.colors[i]);
    in_front.seen.push_back(cloud.seen[i]);
  }
  TopView view;
  view.up = -forward;                // towards the viewer: the nearest point wins
  view.right = world_from_cam.col(0);
  for (const ReportStation& s : stations) {
    if ((s.center - center).dot(forward) > -0.5) view.stations.push_back({s.name, s.center, -1});
  }
  view.cloud = &in_front;
  std::ostringstream html;
  html << "<figure class=\"front\">" << TopViewSvg(view)
       << "<figcaption>The coloured cloud as station " << HtmlEscape(first.name)
       << "'s left camera faces it (orthographic, the nearest point of each cell; points no image "
          "sees are grey).</figcaption></figure>\n";
  return html.str();
}

// The section of one model: its top view, and with ground truth the
// trajectory over the true one and the stations' errors.
std::string ModelSection(const std::string& output_path, const Json& report, const Json& model,
                         size_t k, const std::optional<TruthPoses>& truth,
                         const std::string& report_path) {
  const std::string folder = ModelFolder(output_path, model, k);
  const SparseModel sparse = ReadSparseModel(folder);
  std::vector<ReportStation> stations = StationsOf(model, report_path);
  std::map<std::string, size_t> index;
  for (size_t i = 0; i < stations.size(); ++i) index[stations[i].name] = i;

  std::vector<Eigen::Matrix3d> rotations;
  for (const auto& [id, image] : sparse.images) {
    rotations.push_back(image.cam_from_world.rotation.toRotationMatrix());
  }
  std::vector<Eigen::Vector3d> centers;
  for (const ReportStation& s : stations) centers.push_back(s.center);

  TopView view;
  for (const ReportStation& s : stations) view.stations.push_back({s.name, s.center, -1});
  ChooseTopViewAxes(rotations, centers, &view.up, &view.right);
  auto add_edge = [&](const std::string& a, const std::string& b, EdgeKind kind,
                      const std::string& title) {
    const auto ia = index.find(a), ib = index.find(b);
    if (ia == index.end() || ib == index.end()) return false;
    view.edges.push_back({ia->second, ib->second, kind, a + "-" + b + ": " + title});
    return true;
  };
  for (const Json& e : model.value("pose_graph_edges", Json::array())) {
    add_edge(e[0].get<std::string>(), e[1].get<std::string>(), EdgeKind::kPoseGraph,
             "in the pose graph");
  }
  size_t num_drawn_rejected = 0;
  for (const Json& e : model.value("pose_graph_edges_left_out", Json::array())) {
    num_drawn_rejected += add_edge(e[0].get<std::string>(), e[1].get<std::string>(),
                                   EdgeKind::kLeftOut, "left out of the pose graph");
  }
  const Json validation = report.value("final_validation", Json::object());
  for (const Json& v : validation.value("rejected_pairs", Json::array())) {
    const std::string by = v.value("by", std::string());
    num_drawn_rejected += add_edge(v.value("station_i", std::string()),
                                   v.value("station_j", std::string()), EdgeKindOfReason(by),
                                   "rejected by the " + by + " check");
  }
  PointCloud cloud;
  const std::string cloud_path = folder + "/lidar_cloud.ply";
  if (fs::exists(cloud_path)) {
    cloud = ReadScan(cloud_path);
    view.cloud = &cloud;
  }

  std::ostringstream html;
  html << "<h2 id=\"model-" << k << "\">Model " << k << "</h2>\n<figure class=\"model\">"
       << TopViewSvg(view) << "<figcaption>Top view of model " << k << " (" << HtmlEscape(folder)
       << "): " << stations.size() << " stations, " << model.value("num_images", 0) << " images, "
       << model.value("num_points3D", 0) << " points, " << cloud.size() << " LiDAR points";
  if (cloud.has_colors()) {
    size_t seen = 0;
    for (uint8_t s : cloud.seen) seen += s;
    html << " (" << seen << " seen by an image and coloured from it, the others grey)";
  }
  html << "; "
       << model.value("pose_graph_edges", Json::array()).size()
       << " station pairs in the pose graph, " << num_drawn_rejected
       << " rejected pairs between its stations.</figcaption></figure>\n";
  if (cloud.has_colors() && !stations.empty()) html << FrontView(sparse, stations, cloud);
  const Json lidar_contradictions = model.value("lidar_contradictions", Json::object());
  const Json image_contradictions = model.value("image_contradictions", Json::object());
  html << "<p>Checks of the finished model: " << lidar_contradictions.value("num_contradicting", 0)
       << " of " << lidar_contradictions.value("num_station_pairs_checked", 0)
       << " nearby station pairs have scans that disagree, "
       << image_contradictions.value("num_contradicting", 0) << " of "
       << image_contradictions.value("num_station_pairs_checked", 0)
       << " fail the image check at the model's poses.</p>\n";

  if (!truth) return html.str();
  const ModelEvaluation e = EvaluateModel(sparse, truth->model, std::nullopt, std::nullopt);
  std::optional<Sim3d> gt_from_model;
  std::string alignment;
  if (e.robust) {
    gt_from_model = e.robust->gt_from_model;
    alignment = "robust similarity (colmap_lidar_eval), " + std::to_string(e.robust->NumWrong()) +
                " images wrong";
  } else if (e.similarity) {
    gt_from_model = e.similarity->gt_from_model;
    alignment = "similarity (colmap_lidar_eval)";
  }
  if (!gt_from_model) {
    html << "<p class=\"attention\">Model " << k << " cannot be aligned to the ground truth: "
         << HtmlEscape(e.alignment_failure) << "</p>\n";
    return html.str();
  }
  TopView trajectory;
  std::vector<Eigen::Matrix3d> true_rotations;
  std::vector<Eigen::Vector3d> true_centers;
  std::ostringstream rows;
  double sum_sq = 0, max_error = 0;
  size_t num = 0;
  for (const ReportStation& s : stations) {
    const auto it = truth->by_name.find(s.image);
    if (it == truth->by_name.end()) continue;
    const Eigen::Vector3d true_center = it->second->cam_from_world.Inverse().translation;
    const Eigen::Vector3d aligned = *gt_from_model * s.center;
    const double error = (aligned - true_center).norm();
    trajectory.stations.push_back({s.name, aligned, error});
    trajectory.reference.push_back(true_center);
    true_rotations.push_back(it->second->cam_from_world.rotation.toRotationMatrix());
    true_centers.push_back(true_center);
    sum_sq += error * error;
    max_error = std::max(max_error, error);
    ++num;
    rows << "<tr>" << Cell(s.name) << Cell(error) << "</tr>";
  }
  if (num == 0) {
    html << "<p class=\"attention\">No station of model " << k
         << " is in the ground truth (matched by image name).</p>\n";
    return html.str();
  }
  ChooseTopViewAxes(true_rotations, true_centers, &trajectory.up, &trajectory.right);
  html << "<figure class=\"trajectory\">" << TopViewSvg(trajectory)
       << "<figcaption>Model " << k << " over the ground truth (dashed) after the " << alignment
       << ": " << num << " stations, position error RMSE "
       << FormatNumber(std::sqrt(sum_sq / static_cast<double>(num))) << " m, max "
       << FormatNumber(max_error) << " m; stations coloured by their error from green (0) to red ("
       << FormatNumber(kErrorColorScaleM) << " m or more), a red segment joins each to its true place"
       << (e.similarity ? "; scale error " + FormatNumber(e.similarity->scale_error) : "")
       << ".</figcaption></figure>\n<details><summary>Error of each station</summary><table>"
       << "<tr><th>station</th><th>position error, m</th></tr>" << rows.str()
       << "</table></details>\n";
  return html.str();
}

// Stage times as bars, in the order they ran.
std::string TimesSection(const Json& report) {
  std::vector<Bar> bars;
  const Json stages = report.value("stages", Json::object());
  for (const auto& [name, stage] : stages.items()) {
    bars.push_back({name, Get<double>(stage, "seconds", 0.0)});
  }
  std::ostringstream html;
  html << "<h2>Time</h2>\n<figure class=\"times\">" << BarChartSvg(bars, "s")
       << "<figcaption>Each stage's time; the whole run took "
       << FormatNumber(Get<double>(report, "total_seconds", 0.0)) << " s.</figcaption></figure>\n";
  return html.str();
}

std::string PoseTable(const Json& params) {
  if (!params.is_array() || params.size() != 7) return "-";
  std::string text = "q (";
  for (size_t i = 0; i < 7; ++i) {
    text += FormatNumber(params[i].get<double>(), 6) + (i == 3 ? "), t (" : i == 6 ? ")" : ", ");
  }
  return text;
}

// The joint adjustment of each model: residual histograms before and after,
// and the extrinsic's change.
std::string AdjustmentSection(const Json& report) {
  std::ostringstream html;
  const Json stages = report.value("stages", Json::object());
  const Json* last = nullptr;
  for (const auto& [name, stage] : stages.items()) {
    if (name.rfind("joint bundle adjustment", 0) == 0) last = &stage;
  }
  if (last == nullptr) return "";
  html << "<h2>Joint bundle adjustment</h2>\n";
  size_t k = 0;
  for (const Json& a : last->value("models", Json::array())) {
    html << "<h3>Model " << k++ << "</h3>\n";
    const Json before = a.value("residuals_before", Json::object());
    const Json after = a.value("residuals_after", Json::object());
    for (const auto& [kind, title, unit] :
         {std::tuple<const char*, const char*, const char*>{"camera_px", "reprojection", "px"},
          {"lidar_m", "LiDAR point-to-plane", "m"},
          {"joint_m", "joint (visual point to LiDAR plane)", "m"}}) {
      const Json b = before.value(kind, Json::object()), f = after.value(kind, Json::object());
      if (!b.contains("histogram") || !f.contains("histogram")) continue;
      html << "<figure class=\"histogram\">"
           << PairedHistogramSvg({std::string(title) + ": " + std::to_string(b.value("count", 0)) +
                                      " before, " + std::to_string(f.value("count", 0)) + " after",
                                  "|residual|, " + std::string(unit) +
                                      " (the bins double every second edge)"},
                                 b["histogram"].value("edges", std::vector<double>()),
                                 b["histogram"].value("counts", std::vector<size_t>()),
                                 f["histogram"].value("counts", std::vector<size_t>()))
           << "<figcaption>RMS " << NumberOrDash(b.value("rms", Json())) << " to "
           << NumberOrDash(f.value("rms", Json())) << " " << unit << ", median "
           << NumberOrDash(b.value("median", Json())) << " to "
           << NumberOrDash(f.value("median", Json())) << " " << unit << ".</figcaption></figure>\n";
    }
    html << "<table><tr><th></th><th>before</th><th>after</th><th>change</th></tr><tr>"
         << Cell("lidar_from_rig") << Cell(PoseTable(a.value("lidar_from_rig_before", Json())))
         << Cell(PoseTable(a.value("lidar_from_rig_after", Json())))
         << Cell(NumberOrDash(a.value("lidar_from_rig_change_m", Json())) + " m, " +
                 NumberOrDash(a.value("lidar_from_rig_change_deg", Json())) + " deg")
         << "</tr><tr>" << Cell("right_from_left")
         << Cell(PoseTable(a.value("right_from_left_before", Json())))
         << Cell(PoseTable(a.value("right_from_left_after", Json())))
         << Cell(NumberOrDash(a.value("right_from_left_change_deg", Json())) + " deg")
         << "</tr></table>\n";
    const Json observability = a.value("lidar_from_rig_observability", Json());
    const Json test = a.value("lidar_from_rig_calibration_test", Json());
    if (observability.is_object()) {
      auto triple = [&](const char* key, double scale) {
        std::string text;
        for (const Json& v : observability.value(key, Json::array())) {
          text += (text.empty() ? "" : ", ") + FormatNumber(v.get<double>() * scale, 2);
        }
        return text;
      };
      // Refined, unless the calibration test gave rig.json's value back.
      const bool given_back = test.is_object() && !test.value("refined_kept", true);
      html << "<p class=\"extrinsic\">lidar_from_rig: " << observability.value("num_directions_observed", 0)
           << (given_back ? " of 6 directions observed (refined, then given back by the "
                            "calibration test below)"
                          : " of 6 directions observed and refined")
           << "; standard deviations: rotation "
           << triple("sigma_rotation_deg", 1) << " deg, translation "
           << triple("sigma_translation_m", 1000) << " mm.";
      for (const Json& h : observability.value("held", Json::array())) {
        html << " Held at the given value: " << HtmlEscape(h.get<std::string>()) << ".";
      }
      for (const Json& p : observability.value("pulled_beyond_the_calibration", Json::array())) {
        html << " <b>The observations pulled it " << FormatNumber(p.value("sigmas", 0.0), 2)
             << " sigmas of the calibration along "
             << HtmlEscape(p.value("direction", std::string())) << "</b>: held there.";
      }
      for (const Json& p : observability.value("residual_kinds_disagree", Json::array())) {
        html << " <b>Along " << HtmlEscape(p.value("direction", std::string()))
             << " the LiDAR-LiDAR residuals put it "
             << FormatNumber(p.value("lidar_lidar_alone_sigmas", 0.0), 2)
             << " sigmas of the calibration away, the joint ones "
             << FormatNumber(p.value("joint_alone_sigmas", 0.0), 2)
             << "</b>: the two kinds disagree beyond their noise and one stands by the "
                "calibration; held there.";
      }
      for (const Json& d : observability.value("holds_released_for_the_images", Json::array())) {
        html << " A hold along " << HtmlEscape(d.get<std::string>())
             << " raised the camera residuals and was released.";
      }
      html << "</p>\n";
    }
    if (test.is_object()) {
      auto medians = [&](const char* which) {
        const Json stats = test.value(which, Json::object());
        auto median = [&](const char* kind) {
          return NumberOrDash(stats.value(kind, Json::object()).value("median", Json()));
        };
        return median("camera_px") + " px, " + median("lidar_m") + " m, " + median("joint_m") +
               " m";
      };
      html << "<p class=\"extrinsic\">The calibration test: solved again with rig.json's "
              "lidar_from_rig held, the medians of the camera, LiDAR-LiDAR and joint residuals "
           << medians("given") << " against " << medians("refined")
           << " with the refined one; the largest fall "
           << FormatNumber(100 * test.value("gain", 0.0), 2) << "%: "
           << (test.value("refined_kept", true)
                   ? "the refined extrinsic fits better and is kept."
                   : "<b>the refined extrinsic fits no better; rig.json's is kept</b>.");
      const int released = a.value("holds_released_after_calibration_test", 0);
      if (released > 0) {
        html << " <b>rig.json's value being wrong, the " << released
             << " direction(s) the pull test and the cross-check had held at it were released "
                "and the rounds ran again</b>.";
      }
      html << "</p>\n";
    }
  }
  return html.str();
}

// Every rejected station pair with its reason and numbers.
std::string RejectedSection(const Json& report) {
  std::ostringstream html;
  const Json validation = report.value("final_validation", Json::object());
  const Json rejected = validation.value("rejected_pairs", Json::array());
  std::vector<std::pair<std::string, std::string>> left_out;
  for (const Json& model : report.value("models", Json::array())) {
    for (const Json& e : model.value("pose_graph_edges_left_out", Json::array())) {
      left_out.emplace_back(e[0].get<std::string>(), e[1].get<std::string>());
    }
  }
  html << "<h2>Rejected station pairs</h2>\n<p>" << validation.value("num_valid", 0)
       << " motions valid; rejected by the grid check " << validation.value("num_rejected_by_grid", 0)
       << ", by the image check " << validation.value("num_rejected_by_image", 0)
       << ", by the cycle check " << validation.value("num_rejected_by_cycles", 0)
       << "; left out of the pose graph " << left_out.size() << ".</p>\n";
  if (rejected.empty() && left_out.empty()) return html.str();
  html << "<table class=\"rejected\"><tr><th>station i</th><th>station j</th><th>reason</th>"
          "<th>r_c ij</th><th>r_c ji</th><th>r_s</th><th>image check</th></tr>";
  for (const Json& v : rejected) {
    const std::string by = v.value("by", std::string());
    html << "<tr data-reason=\"" << HtmlEscape(by) << "\">" << Cell(v.value("station_i", std::string()))
         << Cell(v.value("station_j", std::string())) << ReasonCell(EdgeKindOfReason(by))
         << Cell(NumberOrDash(v.value("rc_ij", Json()))) << Cell(NumberOrDash(v.value("rc_ji", Json())))
         << Cell(NumberOrDash(v.value("success_rate", Json())))
         << Cell(v.value("image_reason", std::string())) << "</tr>";
  }
  for (const auto& [a, b] : left_out) {
    html << "<tr data-reason=\"pose_graph\">" << Cell(a) << Cell(b) << ReasonCell(EdgeKind::kLeftOut)
         << "<td>-</td><td>-</td><td>-</td><td></td></tr>";
  }
  html << "</table>\n";
  return html.str();
}

std::optional<TruthPoses> ReadTruth(const std::string& ground_truth_path) {
  if (ground_truth_path.empty()) return std::nullopt;
  TruthPoses truth;
  truth.model = ReadSparseModel(ground_truth_path);
  for (const auto& [id, image] : truth.model.images) truth.by_name[image.name] = &image;
  return truth;
}

}  // namespace

std::string RenderRunReportHtml(const std::string& output_path,
                                const std::string& ground_truth_path) {
  const std::string report_path = output_path + "/report.json";
  const Json report = ReadJson(report_path);
  std::optional<TruthPoses> truth = ReadTruth(ground_truth_path);
  const Json models = report.value("models", Json::array());
  std::ostringstream html;
  html << Head("colmap-lidar run: " + output_path);
  html << "<p>Database " << HtmlEscape(report.value("database_path", std::string()))
       << ", scans " << HtmlEscape(report.value("lidar_path", std::string())) << ", rig "
       << HtmlEscape(report.value("rig_config_path", std::string()))
       << (truth ? ", ground truth " + HtmlEscape(ground_truth_path) : std::string()) << ".</p>\n";

  // In plain words, first: what the user must know.
  const std::vector<std::string> no_model =
      Get<std::vector<std::string>>(report, "stations_in_no_model", {});
  const std::vector<std::string> warnings = Get<std::vector<std::string>>(report, "warnings", {});
  size_t num_stations = 0;
  for (const Json& m : models) num_stations += m.value("num_stations", size_t{0});
  const bool attention = !no_model.empty() || !warnings.empty() || models.size() != 1;
  html << "<section class=\"" << (attention ? "attention" : "fine") << "\"><p><b>"
       << models.size() << (models.size() == 1 ? " model" : " models") << " with " << num_stations
       << " stations.</b>";
  if (models.size() > 1) {
    html << " The stations fall into separate models: no valid station pair joins them.";
  }
  html << "</p>";
  if (!no_model.empty()) {
    html << "<p class=\"no-model\">" << no_model.size()
         << " stations are in no model (no valid motion joins them to the others): ";
    for (size_t i = 0; i < no_model.size(); ++i) {
      html << (i ? ", " : "") << HtmlEscape(no_model[i]);
    }
    html << ".</p>";
  }
  if (!warnings.empty()) {
    html << "<p>Warnings of the run:</p><ul class=\"warnings\">";
    for (const std::string& w : warnings) html << "<li>" << HtmlEscape(w) << "</li>";
    html << "</ul>";
  }
  html << "</section>\n";

  for (size_t k = 0; k < models.size(); ++k) {
    html << ModelSection(output_path, report, models[k], k, truth, report_path);
  }
  html << RejectedSection(report) << TimesSection(report) << AdjustmentSection(report)
       << "</body></html>\n";
  return html.str();
}

std::string WriteRunReportHtml(const std::string& output_path,
                               const std::string& ground_truth_path) {
  const std::string path = output_path + "/report.html";
  const std::string html = RenderRunReportHtml(output_path, ground_truth_path);
  WriteFileAtomically(path, "the HTML report", [&](std::ostream& out) { out << html; });
  return path;
}

void CheckHtmlReportReplaceable(const std::string& html_path) {
  CheckReplaceable(html_path, "a colmap-lidar HTML report", [](std::istream& in) {
    std::string first, second;
    std::getline(in, first);
    std::getline(in, second);
    return second == kHtmlReportMarker;
  });
}

std::string ValidationReportPathFor(const std::string& csv_path) {
  const std::string ext = ".csv";
  if (csv_path.size() > ext.size() &&
      csv_path.compare(csv_path.size() - ext.size(), ext.size(), ext) == 0) {
    return csv_path.substr(0, csv_path.size() - ext.size()) + ".html";
  }
  return csv_path + ".html";
}

namespace {

// A number of the validation table ("nan" where a check did not run).
double TableNumber(const std::string& text) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  return end != text.c_str() && *end == '\0' ? v : std::nan("");
}

// The station pairs on a circle of the stations (name order), each
// coloured by its verdict.
std::string StationCircleSvg(const std::vector<std::string>& names,
                             const std::vector<std::tuple<size_t, size_t, EdgeKind>>& edges) {
  const double size = 620, r = 260, c = size / 2;
  auto at = [&](size_t i) {
    const double a = 2 * M_PI * static_cast<double>(i) / std::max<size_t>(1, names.size()) - M_PI / 2;
    return Eigen::Vector2d(c + r * std::cos(a), c + r * std::sin(a));
  };
  std::ostringstream svg;  // the figure's body; the header once its height is known
  std::set<EdgeKind> kinds;
  for (int pass = 0; pass < 2; ++pass) {
    for (const auto& [a, b, kind] : edges) {
      if ((kind == EdgeKind::kPoseGraph) != (pass == 0)) continue;
      kinds.insert(kind);
      const Eigen::Vector2d p = at(a), q = at(b);
      svg << "<line x1=\"" << p.x() << "\" y1=\"" << p.y() << "\" x2=\"" << q.x() << "\" y2=\""
          << q.y() << "\" stroke=\"" << EdgeKindColor(kind) << "\" stroke-width=\""
          << (kind == EdgeKind::kPoseGraph ? 1 : 1.6) << "\"><title>" << HtmlEscape(names[a]) << "-"
          << HtmlEscape(names[b]) << ": " << HtmlEscape(EdgeKindLabel(kind)) << "</title></line>";
    }
  }
  const size_t label_every = std::max<size_t>(1, (names.size() + 59) / 60);
  for (size_t i = 0; i < names.size(); ++i) {
    const Eigen::Vector2d p = at(i);
    svg << "<circle cx=\"" << p.x() << "\" cy=\"" << p.y() << "\" r=\"3\" fill=\"#0d47a1\"><title>"
        << HtmlEscape(names[i]) << "</title></circle>";
    if (i % label_every == 0) {
      const Eigen::Vector2d l = Eigen::Vector2d(c, c) + (p - Eigen::Vector2d(c, c)) * 1.08;
      svg << "<text x=\"" << l.x() << "\" y=\"" << l.y() << "\" text-anchor=\"middle\">"
          << HtmlEscape(names[i]) << "</text>";
    }
  }
  std::vector<LegendEntry> legend;
  for (EdgeKind kind : kinds) {
    legend.push_back({kind == EdgeKind::kPoseGraph ? "valid" : EdgeKindLabel(kind),
                      EdgeKindColor(kind)});
  }
  double bottom = 0;
  svg << LegendSvg(legend, size + 2, size, &bottom) << "</svg>";
  return "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + FormatNumber(size, 6) +
         "\" height=\"" + FormatNumber(bottom, 6) + "\" font-family=\"sans-serif\" font-size=\"9\">" +
         svg.str();
}

}  // namespace

std::string RenderValidationReportHtml(const std::string& csv_path) {
  const std::vector<CsvRow> rows =
      ReadCsvTable(csv_path, kPairValidationCsvHeader, "validation table");
  std::map<std::string, size_t> index;
  for (const CsvRow& row : rows) {
    index.emplace(row.fields[0], 0);
    index.emplace(row.fields[1], 0);
  }
  std::vector<std::string> names;
  for (auto& [name, i] : index) {
    i = names.size();
    names.push_back(name);
  }
  std::vector<std::tuple<size_t, size_t, EdgeKind>> edges;
  std::map<std::string, size_t> counts;
  std::vector<double> edges_rc = {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0};
  std::vector<size_t> rc_valid(edges_rc.size(), 0), rc_rejected(edges_rc.size(), 0);
  std::ostringstream table;
  for (const CsvRow& row : rows) {
    const std::string& by = row.fields[11];
    const bool valid = row.fields[7] == "1";
    const EdgeKind kind = valid ? EdgeKind::kPoseGraph : EdgeKindOfReason(by);
    edges.emplace_back(index[row.fields[0]], index[row.fields[1]], kind);
    ++counts[valid ? "valid" : by];
    const double rc = std::min(TableNumber(row.fields[2]), TableNumber(row.fields[3]));
    if (std::isfinite(rc)) {
      const size_t bin = std::min<size_t>(edges_rc.size() - 1, static_cast<size_t>(std::max(0.0, rc) * 10));
      ++(valid ? rc_valid : rc_rejected)[bin];
    }
    if (valid) continue;
    table << "<tr data-reason=\"" << HtmlEscape(by) << "\">" << Cell(row.fields[0])
          << Cell(row.fields[1]) << ReasonCell(kind)
          << Cell(row.fields[2]) << Cell(row.fields[3]) << Cell(row.fields[5])
          << Cell(row.fields[8]) << Cell(row.fields[9]) << "</tr>";
  }
  std::vector<Bar> bars;
  for (const auto& [what, n] : counts) bars.push_back({what, static_cast<double>(n)});
  std::ostringstream html;
  html << Head("colmap-lidar filter_pairs: " + csv_path) << "<section class=\""
       << (counts["valid"] == rows.size() ? "fine" : "attention") << "\"><p><b>" << rows.size()
       << " station pairs validated, " << counts["valid"] << " valid, "
       << rows.size() - counts["valid"] << " rejected</b> (" << names.size()
       << " stations).</p></section>\n"
       << "<h2>Verdicts</h2><figure class=\"verdicts\">" << BarChartSvg(bars, "pairs")
       << "<figcaption>Station pairs by verdict: valid, or the check that rejected them."
       << "</figcaption></figure>\n"
       << "<h2>Station pairs</h2><figure class=\"pairs\">" << StationCircleSvg(names, edges)
       << "<figcaption>The stations on a circle in name order; each validated pair is a line "
          "coloured by its verdict (the table holds no positions).</figcaption></figure>\n"
       << "<h2>Grid check</h2><figure class=\"histogram\">"
       << PairedHistogramSvg({"the smaller r_c of the two directions", "r_c", "rejected", "valid"},
                             edges_rc, rc_rejected, rc_valid)
       << "<figcaption>Grey: rejected pairs, green: valid ones.</figcaption></figure>\n"
       << "<h2>Rejected station pairs</h2>\n<table class=\"rejected\"><tr><th>station i</th>"
          "<th>station j</th><th>reason</th><th>r_c ij</th><th>r_c ji</th><th>r_s</th>"
          "<th>image distinct</th><th>image conflict</th></tr>"
       << table.str() << "</table>\n</body></html>\n";
  return html.str();
}

std::string WriteValidationReportHtml(const std::string& csv_path) {
  const std::string path = ValidationReportPathFor(csv_path);
  const std::string html = RenderValidationReportHtml(csv_path);
  WriteFileAtomically(path, "the HTML report", [&](std::ostream& out) { out << html; });
  return path;
}

}  // namespace colmap_lidar
