# report: what people look at after a run: report.html of the mapper (top
# views of the models over their LiDAR clouds, rejected station pairs by
# reason, trajectories against ground truth, stage times, residual
# histograms) and of filter_pairs, as inline SVG in one offline file; and
# the commands that end in it.
add_library(report
  report_commands.cc
  run_report.cc
  svg_charts.cc
)
target_include_directories(report PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(report PUBLIC eval sfm lidar colmap_ext base nlohmann_json::nlohmann_json)
