// The commands that end in report.html: the mapper (and `automatic`) and
// filter_pairs as the user runs them, and `report` to render one again.
// Each checks the report's path and the ground truth before the work, runs
// the command of sfm/mapper_commands.h, then writes the HTML.
#pragma once

#include <iosfwd>
#include <string>

#include "sfm/lidar_mapper.h"
#include "sfm/mapper_commands.h"

namespace colmap_lidar {

// RunLidarMapper, then OUT/report.html (with the trajectories against
// `ground_truth_path` when given). A report that cannot be written after
// the models were is an error (exit 1) that says the models are complete.
int RunMapperWithReport(const LidarMapperPaths& paths, const LidarMapperOptions& options,
                        const std::string& ground_truth_path, std::ostream& out,
                        std::ostream& err);
int RunAutomaticWithReport(const std::string& dataset_path, const std::string& output_path,
                           const ExtractAndMatchOptions& matching,
                           const LidarMapperOptions& mapper, const std::string& ground_truth_path,
                           std::ostream& out, std::ostream& err);
// RunFilterPairs, then VALIDATION.html beside the table.
int RunFilterPairsWithReport(const FilterPairsPaths& paths, const FilterPairsOptions& options,
                             std::ostream& out, std::ostream& err);
// report --output_path OUT [--ground_truth_path GT]: OUT/report.html again
// from OUT/report.json and the models.
int RunReport(const std::string& output_path, const std::string& ground_truth_path,
              std::ostream& out, std::ostream& err);

}  // namespace colmap_lidar
