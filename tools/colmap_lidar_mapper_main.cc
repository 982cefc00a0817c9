// colmap_lidar_mapper: the command line of colmap-lidar. Thin: each
// subcommand parses its flags and calls a Run... function (mapper_commands.h).
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "tools/mapper_commands.h"

int main(int argc, char** argv) {
  CLI::App app{
      "colmap_lidar_mapper: LiDAR-enhanced Structure-from-Motion on COLMAP "
      "databases (stereo stations + LiDAR scans -> metric COLMAP model)"};
  app.require_subcommand(1);

  std::string database_path, model_path;

  CLI::App* info = app.add_subcommand(
      "database_info",
      "Print, as JSON, the numbers of cameras, images, keypoints, matched "
      "pairs, verified pairs by config and inlier matches of a COLMAP database");
  info->add_option("--database_path", database_path, "COLMAP database (SQLite)")
      ->required();

  CLI::App* model_info = app.add_subcommand(
      "model_info",
      "Print, as JSON, the numbers of cameras, images, points and observations "
      "of a COLMAP sparse model (binary or text)");
  model_info->add_option("--input_path", model_path, "folder of a COLMAP sparse model")
      ->required();

  CLI::App* restore = app.add_subcommand(
      "restore_two_view_geometries",
      "Put back the two_view_geometries rows that colmap-lidar saved before "
      "changing them, and drop the saved copy");
  restore->add_option("--database_path", database_path, "COLMAP database (SQLite)")
      ->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }

  if (info->parsed()) {
    return colmap_lidar::RunDatabaseInfo(database_path, std::cout, std::cerr);
  }
  if (model_info->parsed()) {
    return colmap_lidar::RunModelInfo(model_path, std::cout, std::cerr);
  }
  if (restore->parsed()) {
    return colmap_lidar::RunRestoreTwoViewGeometries(database_path, std::cout, std::cerr);
  }
  return 2;
}
