// report.html of a run and of filter_pairs, on output folders made by hand
// (report.json, models and clouds as the mapper writes them): well-formed
// self-contained HTML, one top view per model, every rejected pair with its
// reason, the trajectories against ground truth, a size bound.
#include "report/run_report.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <tuple>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "colmap_ext/sparse_model.h"
#include "lidar/scan_io.h"
#include "report/report_commands.h"
#include "sfm/pair_validation.h"
#include "tests/test_support.h"

namespace colmap_lidar {
namespace {

using ::testing::HasSubstr;
using ::testing::Not;
using Json = nlohmann::ordered_json;
namespace fs = std::filesystem;

std::string StationName(size_t i) {
  char name[16];
  std::snprintf(name, sizeof(name), "%06zu", i);
  return name;
}

// Every element closed in order (void elements excepted), a doctype first,
// nothing fetched: no src, no href, no url() and no address but SVG's
// namespace. Returns what is wrong, empty when nothing is.
std::string HtmlProblems(const std::string& html) {
  if (html.rfind("<!DOCTYPE html>", 0) != 0) return "no doctype first";
  static const std::vector<std::string> kVoid = {"meta", "br", "hr", "img", "input", "link",
                                                "rect", "line", "circle", "path", "polyline"};
  std::vector<std::string> open;
  const std::regex tag("<(/?)([a-zA-Z][a-zA-Z0-9]*)([^<>]*?)(/?)>");
  for (auto it = std::sregex_iterator(html.begin(), html.end(), tag); it != std::sregex_iterator();
       ++it) {
    const std::smatch& m = *it;
    const std::string name = m[2];
    const bool closing = m[1] == "/", self_closing = m[4] == "/";
    if (closing) {
      if (open.empty() || open.back() != name) {
        return "</" + name + "> closes " + (open.empty() ? std::string("nothing") : "<" + open.back() + ">");
      }
      open.pop_back();
    } else if (!self_closing &&
               std::find(kVoid.begin(), kVoid.end(), name) == kVoid.end()) {
      open.push_back(name);
    } else if (!self_closing && name != "meta") {
      // rect, line, ... with content (a <title>) are closed by their end tag.
      open.push_back(name);
    }
  }
  if (!open.empty()) return "<" + open.back() + "> never closed";
  for (const char* fetch : {" src=", " href=", "url(", "@import"}) {
    if (html.find(fetch) != std::string::npos) return std::string("fetches: ") + fetch;
  }
  std::string without_namespace = std::regex_replace(html, std::regex("http://www.w3.org/2000/svg"), "");
  if (without_namespace.find("http") != std::string::npos) return "an address";
  return "";
}

size_t Count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t at = text.find(what); at != std::string::npos; at = text.find(what, at + 1)) ++n;
  return n;
}

// A model of `stations` (left and right image each) along an arc, written
// into OUT/k with a cloud of `cloud_points` points around it; returns the
// stations' report.json entry.
Json WriteModel(const std::string& folder, const std::vector<size_t>& stations,
                size_t cloud_points, SparseModel* written = nullptr) {
  SparseModel model;
  for (uint32_t id : {1u, 2u}) {
    Camera camera;
    camera.camera_id = id;
    camera.width = 640;
    camera.height = 480;
    camera.params = {500, 500, 320, 240};
    model.cameras[id] = camera;
  }
  Json list = Json::array();
  for (size_t s : stations) {
    // Level cameras (image y down = world -z) looking along +y, on an arc.
    const double a = 0.05 * static_cast<double>(s);
    const Eigen::Vector3d center(30 * std::sin(a), 30 * (1 - std::cos(a)), 1.5);
    Eigen::Matrix3d world_from_cam;
    world_from_cam << 1, 0, 0, 0, 0, 1, 0, -1, 0;
    for (uint32_t side : {0u, 1u}) {
      Image image;
      image.image_id = static_cast<uint32_t>(2 * s + side + 1);
      image.camera_id = side + 1;
      image.name = (side == 0 ? "left/" : "right/") + StationName(s) + ".png";
      const Eigen::Vector3d c = center + Eigen::Vector3d(0.4 * side, 0, 0);
      image.cam_from_world.rotation = Eigen::Quaterniond(world_from_cam.transpose());
      image.cam_from_world.translation = -(world_from_cam.transpose() * c);
      model.images[image.image_id] = image;
    }
    list.push_back({{"name", StationName(s)},
                    {"image", "left/" + StationName(s) + ".png"},
                    {"center", {center.x(), center.y(), center.z()}}});
  }
  WriteSparseModel(model, folder);
  if (cloud_points > 0) {
    PointCloud cloud;
    for (size_t i = 0; i < cloud_points; ++i) {
      const double a = 0.05 * static_cast<double>(stations.front()) +
                       0.05 * static_cast<double>(stations.back() - stations.front()) *
                           static_cast<double>(i) / static_cast<double>(cloud_points);
      cloud.points.emplace_back(36 * std::sin(a), 30 - 24 * std::cos(a), 0.01 * static_cast<double>(i % 300));
      cloud.intensities.push_back(static_cast<float>(i % 100));
      cloud.colors.emplace_back(static_cast<uint8_t>(i % 256), 90, 200);
      cloud.seen.push_back(i % 3 == 0 ? 0 : 1);
    }
    WritePly(folder + "/lidar_cloud.ply", cloud);
  }
  if (written) *written = model;
  return list;
}

Json Histogram(double unit, size_t scale) {
  std::vector<double> edges = {0};
  for (int k = 0; k <= 20; ++k) edges.push_back(unit * std::pow(2.0, k / 2.0));
  std::vector<size_t> counts(edges.size());
  for (size_t k = 0; k < counts.size(); ++k) counts[k] = scale * (k < 10 ? k : 20 - k);
  return {{"edges", edges}, {"counts", counts}};
}

// report.json of a run with the models given (stations each), the
// rejected pairs, the pose graph's left-out pairs, warnings and stations in
// no model, as the mapper writes it; the models into OUT/k.
struct FakeRun {
  std::vector<std::vector<size_t>> models;
  std::vector<std::tuple<size_t, size_t, std::string>> rejected;  // station, station, by
  std::vector<std::pair<size_t, size_t>> left_out;                // in model 0
  std::vector<std::string> warnings, no_model;
  size_t cloud_points = 2000;
  // > 0: model 0's calibration test kept the refined extrinsic (rig.json's
  // value wrong) and released this many holds.
  int holds_released_after_test = 0;
};

void WriteFakeRun(const std::string& out, const FakeRun& run) {
  Json report = {{"database_path", "db.db"}, {"lidar_path", "lidar"}, {"rig_config_path", "rig.json"}};
  Json stages = Json::object();
  stages["stations and relative motions"] = {{"seconds", 1.5}};
  stages["pair validation"] = {{"seconds", 4.0}};
  Json adjustment = Json::array();
  Json models = Json::array();
  for (size_t k = 0; k < run.models.size(); ++k) {
    const std::vector<size_t>& stations = run.models[k];
    Json model = {{"path", out + "/" + std::to_string(k)},
                  {"num_stations", stations.size()},
                  {"num_images", 2 * stations.size()},
                  {"num_points3D", 100}};
    model["stations"] = WriteModel(out + "/" + std::to_string(k), stations, run.cloud_points);
    Json edges = Json::array();
    for (size_t i = 0; i + 1 < stations.size(); ++i) {
      edges.push_back({StationName(stations[i]), StationName(stations[i + 1])});
      if (i + 2 < stations.size()) edges.push_back({StationName(stations[i]), StationName(stations[i + 2])});
    }
    model["pose_graph_edges"] = edges;
    Json left_out = Json::array();
    if (k == 0) {
      for (const auto& [a, b] : run.left_out) left_out.push_back({StationName(a), StationName(b)});
    }
    model["pose_graph_edges_left_out"] = left_out;
    models.push_back(model);
    adjustment.push_back({{"residuals_before", {{"camera_px", {{"count", 1000}, {"rms", 2.0}, {"median", 1.0}, {"histogram", Histogram(0.05, 30)}}},
                                                {"lidar_m", {{"count", 500}, {"rms", 0.05}, {"median", 0.02}, {"histogram", Histogram(0.001, 10)}}}}},
                          {"residuals_after", {{"camera_px", {{"count", 990}, {"rms", 0.5}, {"median", 0.3}, {"histogram", Histogram(0.05, 33)}}},
                                               {"lidar_m", {{"count", 495}, {"rms", 0.01}, {"median", 0.005}, {"histogram", Histogram(0.001, 12)}}}}},
                          {"lidar_from_rig_before", {1, 0, 0, 0, 0.1, 0, 0}},
                          {"lidar_from_rig_after", {1, 0, 0, 0, 0.11, 0, 0}},
                          {"lidar_from_rig_change_m", 0.01},
                          {"lidar_from_rig_change_deg", 0.0}});
    if (k == 0) {
      // What the mapper writes of the extrinsic's observability.
      adjustment.back()["lidar_from_rig_observability"] = {
          {"sigma_rotation_deg", {0.01, 0.02, 0.03}},
          {"sigma_translation_m", {0.004, 0.005, 0.006}},
          {"num_directions_observed", 3},
          {"held", {"translation along -x", "rotation about -y", "rotation about x"}},
          {"pulled_beyond_the_calibration", {{{"direction", "translation along -x"}, {"sigmas", 4.54}}}},
          {"residual_kinds_disagree",
           {{{"direction", "rotation about -y"}, {"change_sigmas", 0.21},
             {"lidar_lidar_alone_sigmas", 1.2}, {"joint_alone_sigmas", -0.02},
             {"lidar_lidar_alone_sigma", 0.06}, {"joint_alone_sigma", 0.03},
             {"sigma_of_difference", 0.07}}}},
          {"holds_released_for_the_images", {"translation along z"}}};
      // And of the calibration test after the rounds.
      adjustment.back()["lidar_from_rig_calibration_test"] = {
          {"refined", {{"camera_px", {{"count", 990}, {"rms", 0.5}, {"median", 0.3}}},
                       {"lidar_m", {{"count", 495}, {"rms", 0.01}, {"median", 0.0104}}},
                       {"joint_m", {{"count", 90}, {"rms", 0.01}, {"median", 0.0054}}}}},
          {"given", {{"camera_px", {{"count", 990}, {"rms", 0.5}, {"median", 0.301}}},
                     {"lidar_m", {{"count", 495}, {"rms", 0.01}, {"median", 0.0105}}},
                     {"joint_m", {{"count", 90}, {"rms", 0.01}, {"median", 0.0055}}}}},
          {"gain", run.holds_released_after_test > 0 ? 0.85 : 0.018},
          {"refined_kept", run.holds_released_after_test > 0},
          {"solve_seconds", 1.0}};
      adjustment.back()["holds_released_after_calibration_test"] = run.holds_released_after_test;
    }
  }
  stages["joint bundle adjustment (camera, LiDAR and joint residuals)"] = {{"seconds", 9.0}, {"models", adjustment}};
  report["stages"] = stages;
  report["models"] = models;
  Json rejected = Json::array();
  for (const auto& [a, b, by] : run.rejected) {
    rejected.push_back({{"station_i", StationName(a)}, {"station_j", StationName(b)}, {"by", by},
                        {"rc_ij", 0.3}, {"rc_ji", 0.7}, {"success_rate", nullptr}});
  }
  report["final_validation"] = {{"num_valid", 40}, {"num_rejected_by_grid", 1}, {"rejected_pairs", rejected}};
  report["stations_in_no_model"] = run.no_model;
  report["warnings"] = run.warnings;
  report["total_seconds"] = 20.5;
  std::ofstream(out + "/report.json") << report.dump(2);
}

// Two models, rejected pairs of every reason, one pair left out of the pose
// graph, warnings and stations in no model: all of them in the report, the
// warnings before the first figure.
TEST(RunReport, WellFormedWithOneFigurePerModelAndEveryRejectedPairWithItsReason) {
  test::TempDir dir;
  const std::string out = dir.File("out");
  fs::create_directories(out);
  FakeRun run;
  run.models = {{0, 1, 2, 3, 4, 5, 6, 7}, {10, 11, 12, 13}};
  run.rejected = {{0, 3, "grid"}, {2, 6, "image"}, {1, 5, "cycle"}, {7, 10, "grid"},
                  {3, 5, "backbone"}};
  run.left_out = {{4, 7}};
  run.warnings = {"station 000009: no LiDAR scan", "model 0 contradicts its own LiDAR: <2 pairs>"};
  run.no_model = {"000008", "000009"};
  WriteFakeRun(out, run);

  std::ostringstream log, err;
  ASSERT_EQ(RunReport(out, "", log, err), 0) << err.str();
  const std::string html = test::ReadFileToString(out + "/report.html");
  EXPECT_EQ(HtmlProblems(html), "");
  EXPECT_EQ(Count(html, "<figure class=\"model\">"), 2u);
  EXPECT_EQ(Count(html, "<figure class=\"trajectory\">"), 0u);
  for (const auto& [a, b, by] : run.rejected) {
    const std::regex row("<tr data-reason=\"" + by + "\"><td>" + StationName(a) + "</td><td>" +
                         StationName(b) + "</td><td>[^<]*<span[^>]*></span>rejected: [^<]*" +
                         (by == "backbone" ? std::string("LiDAR backbone[^<]*prediction")
                                           : by + " check") +
                         "</td>");
    EXPECT_TRUE(std::regex_search(html, row)) << by << " " << StationName(a);
  }
  EXPECT_THAT(html, HasSubstr("<tr data-reason=\"pose_graph\"><td>000004</td><td>000007</td>"));
  const size_t first_figure = html.find("<figure");
  for (const std::string& w : {std::string("station 000009: no LiDAR scan"),
                               std::string("model 0 contradicts its own LiDAR: &lt;2 pairs&gt;"),
                               std::string("000008, 000009")}) {
    const size_t at = html.find(w);
    ASSERT_NE(at, std::string::npos) << w;
    EXPECT_LT(at, first_figure) << w;
  }
  // Rejected pairs inside a model are drawn in its top view, coloured by
  // reason (model 0: grid, image, cycle and the left-out pair; 7-10 joins
  // the two models and is only in the table).
  EXPECT_THAT(html, HasSubstr("000000-000003: rejected by the grid check"));
  EXPECT_THAT(html, HasSubstr("000004-000007: left out of the pose graph"));
  EXPECT_THAT(html, Not(HasSubstr("000007-000010: rejected")));
  EXPECT_THAT(html, HasSubstr("000003-000005: rejected by the backbone check"));
  EXPECT_THAT(html, HasSubstr("rejected: the LiDAR backbone"));  // its legend line
  EXPECT_THAT(html, HasSubstr("5 rejected pairs between its stations"));
  // The extrinsic: what was observed, held, and why.
  EXPECT_THAT(html, HasSubstr("lidar_from_rig: 3 of 6 directions observed (refined, then given "
                              "back by the calibration test below); standard deviations: "
                              "rotation 0.01, 0.02, 0.03 deg, translation 4, 5, 6 mm."));
  EXPECT_THAT(html, HasSubstr("<b>The observations pulled it 4.5 sigmas of the calibration along "
                              "translation along -x</b>"));
  EXPECT_THAT(html, HasSubstr("A hold along translation along z raised the camera residuals "
                              "and was released."));
  EXPECT_THAT(html, HasSubstr("<b>Along rotation about -y the LiDAR-LiDAR residuals put it 1.2 "
                              "sigmas of the calibration away, the joint ones -0.02</b>"));
  EXPECT_THAT(html, HasSubstr("The calibration test: solved again with rig.json's lidar_from_rig "
                              "held, the medians of the camera, LiDAR-LiDAR and joint residuals "
                              "0.301 px, 0.0105 m, 0.0055 m against 0.3 px, 0.0104 m, 0.0054 m "
                              "with the refined one; the largest fall 1.8%: <b>the refined "
                              "extrinsic fits no better; rig.json's is kept</b>."));
  EXPECT_EQ(Count(html, "The calibration test"), 1u);  // model 1 has none
  // Histograms before and after, stage times.
  EXPECT_EQ(Count(html, "<figure class=\"histogram\">"), 4u);
  EXPECT_EQ(Count(html, "<figure class=\"times\">"), 1u);
  // A file of the user's at report.html is kept, not replaced.
  test::WriteStringToFile(out + "/report.html", "<html>my notes</html>\n");
  EXPECT_EQ(RunReport(out, "", log, err), 1);
  EXPECT_THAT(err.str(), HasSubstr(out + "/report.html: exists and is not a colmap-lidar HTML report"));
  EXPECT_EQ(test::ReadFileToString(out + "/report.html"), "<html>my notes</html>\n");
}

// With ground truth: the trajectory figure, each station's error after the
// robust alignment (one station 1.5 m off, the others exact), under a
// similarity of the model.
// The calibration test found rig.json's value wrong and the holds made at
// it were released: the report says so, in bold; without a release it says
// nothing of it.
TEST(RunReport, SaysWhenHoldsAtAWrongCalibrationWereReleased) {
  for (int released : {0, 2}) {
    SCOPED_TRACE(released);
    test::TempDir dir;
    const std::string out = dir.File("out");
    fs::create_directories(out);
    FakeRun run;
    run.models = {{0, 1, 2, 3, 4, 5}};
    run.holds_released_after_test = released;
    WriteFakeRun(out, run);
    std::ostringstream log, err;
    ASSERT_EQ(RunReport(out, "", log, err), 0) << err.str();
    const std::string html = test::ReadFileToString(out + "/report.html");
    EXPECT_EQ(HtmlProblems(html), "");
    const std::string sentence =
        "<b>rig.json's value being wrong, the 2 direction(s) the pull test and the cross-check "
        "had held at it were released and the rounds ran again</b>.";
    if (released > 0) {
      EXPECT_THAT(html, HasSubstr("the largest fall 85%: the refined extrinsic fits better and "
                                  "is kept. " + sentence));
    } else {
      EXPECT_THAT(html, Not(HasSubstr("were released and the rounds ran again")));
    }
  }
}

TEST(RunReport, GroundTruthGivesTheTrajectoryAndEachStationsError) {
  test::TempDir dir;
  const std::string out = dir.File("out");
  fs::create_directories(out);
  FakeRun run;
  run.models = {{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}};
  WriteFakeRun(out, run);
  SparseModel truth;
  WriteModel(dir.File("scratch"), run.models[0], 0, &truth);
  Sim3d gt_from_model;
  gt_from_model.scale = 1.0;
  gt_from_model.rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.7, Eigen::Vector3d::UnitZ()));
  gt_from_model.translation = Eigen::Vector3d(100, -20, 3);
  for (auto& [id, image] : truth.images) {
    Eigen::Vector3d c = gt_from_model * image.cam_from_world.Inverse().translation;
    if (image.name.find("000006") != std::string::npos) c += Eigen::Vector3d(0, 1.5, 0);
    const Eigen::Quaterniond world_from_cam = gt_from_model.rotation * image.cam_from_world.rotation.inverse();
    image.cam_from_world.rotation = world_from_cam.inverse();
    image.cam_from_world.translation = -(world_from_cam.inverse() * c);
  }
  WriteSparseModel(truth, dir.File("ground_truth"), ModelFormat::kText);

  std::ostringstream log, err;
  ASSERT_EQ(RunReport(out, dir.File("ground_truth"), log, err), 0) << err.str();
  const std::string html = test::ReadFileToString(out + "/report.html");
  EXPECT_EQ(HtmlProblems(html), "");
  EXPECT_EQ(Count(html, "<figure class=\"trajectory\">"), 1u);
  for (size_t s = 0; s < 10; ++s) {
    std::smatch m;
    ASSERT_TRUE(std::regex_search(html, m, std::regex("<tr><td>" + StationName(s) +
                                                      "</td><td>([^<]+)</td></tr>")))
        << s;
    const double error = std::stod(m[1]);
    if (s == 6) {
      EXPECT_NEAR(error, 1.5, 1e-3);
    } else {
      EXPECT_LT(error, 1e-6) << s;
    }
  }
  EXPECT_THAT(html, HasSubstr("images wrong"));
  // A ground truth that cannot be read stops the command before it writes.
  fs::remove(out + "/report.html");
  EXPECT_EQ(RunReport(out, dir.File("nothing"), log, err), 1);
  EXPECT_THAT(err.str(), HasSubstr(dir.File("nothing")));
  EXPECT_FALSE(fs::exists(out + "/report.html"));
}

// 300 stations, a cloud of a million points, 600 pose-graph pairs and 200
// rejected ones: the report stays under 5 MB.
TEST(RunReport, StaysUnderFiveMegabytesAtThreeHundredStations) {
  test::TempDir dir;
  const std::string out = dir.File("out");
  fs::create_directories(out);
  FakeRun run;
  run.models.emplace_back();
  for (size_t s = 0; s < 300; ++s) run.models[0].push_back(s);
  for (size_t s = 0; s + 5 < 300; s += 3) run.rejected.emplace_back(s, s + 5, s % 2 ? "grid" : "cycle");
  run.cloud_points = 1000000;
  WriteFakeRun(out, run);
  std::ostringstream log, err;
  ASSERT_EQ(RunReport(out, "", log, err), 0) << err.str();
  const std::string html = test::ReadFileToString(out + "/report.html");
  std::cout << "report.html at 300 stations: " << html.size() << " bytes\n";
  EXPECT_LT(html.size(), 5u * 1000 * 1000);
  EXPECT_EQ(HtmlProblems(html), "");
  EXPECT_EQ(Count(html, "<tr data-reason="), run.rejected.size());
}

// filter_pairs' report: every rejected pair with its reason, the verdict
// counts; VALIDATION.csv -> VALIDATION.html.
TEST(ValidationReport, EveryRejectedPairWithItsReason) {
  test::TempDir dir;
  const std::string csv = dir.File("validation.csv");
  std::string table = std::string(kPairValidationCsvHeader) + "\n";
  const std::vector<std::tuple<std::string, std::string, std::string>> rows = {
      {"000000", "000001", ""}, {"000001", "000002", ""}, {"000000", "000002", "grid"},
      {"000002", "000005", "image"}, {"000003", "000004", "cycle"}, {"000004", "000005", ""}};
  for (const auto& [a, b, by] : rows) {
    const bool valid = by.empty();
    table += a + "," + b + "," + (by == "grid" ? "0.31" : "0.92") + ",0.88," +
             (by == "grid" ? "0" : "1") + "," + (by == "cycle" ? "0.2" : "nan") + "," +
             (by == "cycle" ? "0" : "1") + "," + (valid ? "1" : "0") + ",nan,nan," +
             (by == "image" ? "0" : "1") + "," + by + "," + (by.empty() ? "cycle" : by) +
             ",nan,\n";
  }
  test::WriteStringToFile(csv, table);
  EXPECT_EQ(ValidationReportPathFor(csv), dir.File("validation.html"));
  EXPECT_EQ(ValidationReportPathFor(dir.File("table")), dir.File("table.html"));
  EXPECT_EQ(WriteValidationReportHtml(csv), dir.File("validation.html"));
  const std::string html = test::ReadFileToString(dir.File("validation.html"));
  EXPECT_EQ(HtmlProblems(html), "");
  EXPECT_THAT(html, HasSubstr("6 station pairs validated, 3 valid, 3 rejected"));
  for (const auto& [a, b, by] : rows) {
    const std::string row = "<tr data-reason=\"" + by + "\"><td>" + a + "</td><td>" + b + "</td>";
    EXPECT_EQ(Count(html, row), by.empty() ? 0u : 1u) << a << "-" << b;
  }
  EXPECT_EQ(Count(html, "<figure"), 3u);
}

}  // namespace
}  // namespace colmap_lidar
