// The one convention every colmap-lidar program follows for its command line.
#pragma once

#include <optional>

#include <CLI/CLI.hpp>

namespace colmap_lidar {

// Parses the command line. Returns nullopt when the program should go on,
// else the exit status to return at once: 0 after --help, 2 for a usage
// error (CLI11 has printed the message).
inline std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv) {
  try {
    app.parse(argc, argv);
    return std::nullopt;
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;
  }
}

}  // namespace colmap_lidar
