#include "report/report_commands.h"

#include <ostream>
#include <stdexcept>

#include "base/atomic_file.h"
#include "colmap_ext/sparse_model.h"
#include "report/run_report.h"

namespace colmap_lidar {
namespace {

// Before the work: the ground truth can be read and the report's path
// takes a report. False (message on `err`) otherwise.
bool ReportCanBeWritten(const std::string& html_path, const std::string& ground_truth_path,
                        std::ostream& err) {
  try {
    if (!ground_truth_path.empty()) ReadSparseModel(ground_truth_path);
    CheckHtmlReportReplaceable(html_path);
    CheckCanWrite(html_path, "the HTML report");
    return true;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return false;
  }
}

int WriteMapperReport(const std::string& output_path, const std::string& ground_truth_path,
                      std::ostream& out, std::ostream& err) {
  try {
    out << "report: " << WriteRunReportHtml(output_path, ground_truth_path) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: the models in " << output_path
        << " are complete, but the HTML report failed: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace

int RunMapperWithReport(const LidarMapperPaths& paths, const LidarMapperOptions& options,
                        const std::string& ground_truth_path, std::ostream& out,
                        std::ostream& err) {
  if (!paths.output_path.empty() &&
      !ReportCanBeWritten(paths.output_path + "/report.html", ground_truth_path, err)) {
    return 1;
  }
  const int status = RunLidarMapper(paths, options, out, err);
  if (status != 0) return status;
  return WriteMapperReport(paths.output_path, ground_truth_path, out, err);
}

int RunAutomaticWithReport(const std::string& dataset_path, const std::string& output_path,
                           const ExtractAndMatchOptions& matching,
                           const LidarMapperOptions& mapper, const std::string& ground_truth_path,
                           std::ostream& out, std::ostream& err) {
  const std::string output = output_path.empty() ? dataset_path + "/sparse" : output_path;
  if (!ReportCanBeWritten(output + "/report.html", ground_truth_path, err)) return 1;
  const int status = RunAutomatic(dataset_path, output_path, matching, mapper, out, err);
  if (status != 0) return status;
  return WriteMapperReport(output, ground_truth_path, out, err);
}

int RunFilterPairsWithReport(const FilterPairsPaths& paths, const FilterPairsOptions& options,
                             std::ostream& out, std::ostream& err) {
  const std::string html_path = ValidationReportPathFor(paths.output_path);
  try {
    // The table first: the path the user gave is the one a message names.
    CheckCanWrite(paths.output_path, "the validation table");
    CheckNotAnInput(html_path, {paths.database_path, paths.rig_config_path, paths.motions_path});
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
  if (!ReportCanBeWritten(html_path, "", err)) return 1;
  const int status = RunFilterPairs(paths, options, out, err);
  if (status != 0) return status;
  try {
    out << "report: " << WriteValidationReportHtml(paths.output_path) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: the database and " << paths.output_path
        << " are complete, but the HTML report failed: " << e.what() << "\n";
    return 1;
  }
}

int RunReport(const std::string& output_path, const std::string& ground_truth_path,
              std::ostream& out, std::ostream& err) {
  if (!ReportCanBeWritten(output_path + "/report.html", ground_truth_path, err)) return 1;
  try {
    out << "report: " << WriteRunReportHtml(output_path, ground_truth_path) << "\n";
    return 0;
  } catch (const std::exception& e) {
    err << "error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace colmap_lidar
