// report.html: what a user looks at after a run. One self-contained file
// (inline SVG, no script, font or image fetched from anywhere), readable
// offline, rendered from what the run wrote:
//   - the mapper's OUT/report.json, OUT/k (model, lidar_cloud.ply): at the
//     top the stations in no model and the run's warnings in plain words;
//     per model a top view (the merged cloud, the stations with their names,
//     the pose graph's station pairs, and the rejected ones coloured by what
//     rejected them: grid, image or cycle check, left out of the pose
//     graph); with ground truth the trajectory over the true one after
//     colmap_lidar_eval's robust alignment, with each station's error; the
//     stages' times; the residual histograms before and after the joint
//     adjustment; the extrinsic's change;
//   - filter_pairs' validation table: what each check rejected, the station
//     pairs drawn on a circle of the stations coloured by verdict, the r_c
//     histogram, the table of rejected pairs.
#pragma once

#include <string>

namespace colmap_lidar {

// A comment on the second line of every report, by which CheckReplaceable
// knows a report.html it may replace.
inline constexpr const char* kHtmlReportMarker = "<!-- colmap-lidar report -->";

// The mapper's report of the run in `output_path` (OUT/report.json and the
// models it lists); with `ground_truth_path` (DATASET/ground_truth: images.txt
// of the true poses) the trajectories against the truth. Throws
// std::runtime_error naming the file that cannot be read.
std::string RenderRunReportHtml(const std::string& output_path,
                                const std::string& ground_truth_path = "");
// RenderRunReportHtml into OUT/report.html (through a temporary file renamed
// into place); returns its path.
std::string WriteRunReportHtml(const std::string& output_path,
                               const std::string& ground_truth_path = "");

// filter_pairs' report of its validation table (the CSV of
// sfm/pair_validation.h) and its path: VALIDATION.csv -> VALIDATION.html
// (".html" appended when the table's name does not end in .csv).
std::string ValidationReportPathFor(const std::string& csv_path);
std::string RenderValidationReportHtml(const std::string& csv_path);
std::string WriteValidationReportHtml(const std::string& csv_path);

// Before the work: an existing file at `html_path` that is not a report of
// ours is refused (std::runtime_error naming it), not replaced.
void CheckHtmlReportReplaceable(const std::string& html_path);

}  // namespace colmap_lidar
