#include "tests/test_support.h"

#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace colmap_lidar::test {

namespace fs = std::filesystem;

TempDir::TempDir(const std::string& prefix) {
  std::string templ = (fs::temp_directory_path() / (prefix + "_XXXXXX")).string();
  if (mkdtemp(templ.data()) == nullptr) {
    throw std::runtime_error("cannot create a temporary folder " + templ);
  }
  path_ = templ;
}

TempDir::~TempDir() {
  if (std::getenv("COLMAP_LIDAR_KEEP_TMP") == nullptr) {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
}

std::string TempDir::File(const std::string& name) const {
  return path_ + "/" + name;
}

std::string ReadFileToString(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteStringToFile(const std::string& path, const std::string& data) {
  std::ofstream out(path, std::ios::binary);
  if (!out) throw std::runtime_error("cannot write " + path);
  out << data;
}

CommandResult RunCommand(const std::string& command) {
  TempDir dir("colmap_lidar_cmd");
  const std::string out_file = dir.File("out");
  const std::string err_file = dir.File("err");
  const std::string full =
      "( " + command + " ) >'" + out_file + "' 2>'" + err_file + "' </dev/null";
  const int status = std::system(full.c_str());
  CommandResult result;
  if (status == -1) {
    result.exit_code = -1;
  } else if (WIFEXITED(status)) {
    result.exit_code = WEXITSTATUS(status);
  } else if (WIFSIGNALED(status)) {
    result.exit_code = 128 + WTERMSIG(status);
  }
  result.out = ReadFileToString(out_file);
  result.err = ReadFileToString(err_file);
  return result;
}

std::string ColmapExecutable() {
  if (const char* env = std::getenv("COLMAP_EXE"); env != nullptr && *env) {
    return access(env, X_OK) == 0 ? std::string(env) : std::string();
  }
  const CommandResult which = RunCommand("command -v colmap");
  if (which.exit_code != 0) return "";
  std::string path = which.out;
  while (!path.empty() && (path.back() == '\n' || path.back() == '\r')) {
    path.pop_back();
  }
  return path;
}

}  // namespace colmap_lidar::test
