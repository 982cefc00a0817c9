// Helpers shared by the tests: temporary folders and running programs.
#pragma once

#include <string>

namespace colmap_lidar::test {

// A fresh folder under the system's temporary directory, removed with all its
// contents when the object goes out of scope (kept if COLMAP_LIDAR_KEEP_TMP
// is set, for debugging).
class TempDir {
 public:
  explicit TempDir(const std::string& prefix = "colmap_lidar_test");
  ~TempDir();
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;

  const std::string& path() const { return path_; }
  // path() + "/" + name.
  std::string File(const std::string& name) const;

 private:
  std::string path_;
};

struct CommandResult {
  int exit_code = -1;   // the program's exit status; 128 + N if killed by N
  std::string out;      // standard output
  std::string err;      // standard error
};

// Runs `command` with /bin/sh, capturing standard output and error.
CommandResult RunCommand(const std::string& command);

// Path of the `colmap` program (the COLMAP_EXE environment variable, else the
// one on PATH), or "" where it is absent.
std::string ColmapExecutable();

// The environment prefix that makes COLMAP run headless.
inline const char* kColmapEnv = "QT_QPA_PLATFORM=offscreen ";

// Reads a whole file; throws std::runtime_error if it cannot.
std::string ReadFileToString(const std::string& path);
void WriteStringToFile(const std::string& path, const std::string& data);

}  // namespace colmap_lidar::test
