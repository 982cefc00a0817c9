#include "base/atomic_file.h"

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <system_error>

namespace colmap_lidar {

namespace fs = std::filesystem;

void CheckNotAnInput(const std::string& output_path, const std::vector<std::string>& input_paths) {
  std::error_code ec;
  const bool output_exists = fs::exists(output_path, ec);
  for (const std::string& input : input_paths) {
    if (input.empty()) continue;
    bool same = false;
    if (output_exists && fs::exists(input, ec)) {
      same = fs::equivalent(output_path, input, ec) && !ec;
    } else {
      same = fs::absolute(output_path, ec).lexically_normal() ==
             fs::absolute(input, ec).lexically_normal();
    }
    if (same) {
      throw std::runtime_error(output_path + ": is an input of this run (" + input +
                               "); give another output path, nothing was written");
    }
  }
}

void CheckReplaceable(const std::string& path, const std::string& what,
                      const std::function<bool(std::istream&)>& is_ours) {
  std::error_code ec;
  if (!fs::is_regular_file(path, ec) || fs::file_size(path, ec) == 0 || ec) return;
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path + ": exists and cannot be read; it is kept");
  if (!is_ours(in)) {
    throw std::runtime_error(path + ": exists and is not " + what +
                             " that colmap-lidar wrote; it is kept: remove it or give another "
                             "output path");
  }
}

void CheckCanWrite(const std::string& path, const std::string& what) {
  const fs::path target(path);
  std::error_code ec;
  if (fs::is_directory(target, ec)) {
    throw std::runtime_error(path + ": cannot write " + what + " (it is a folder)");
  }
  if (target.has_parent_path()) {
    fs::create_directories(target.parent_path(), ec);
    if (ec) {
      throw std::runtime_error(path + ": cannot write " + what + " (" + ec.message() + ")");
    }
  }
  const std::string temp = path + ".tmp";
  const bool existed = fs::exists(temp, ec);
  {
    std::ofstream out(temp, std::ios::binary | std::ios::app);
    if (!out) throw std::runtime_error(path + ": cannot write " + what);
  }
  if (!existed) fs::remove(temp, ec);
}

void WriteFileAtomically(const std::string& path, const std::string& what,
                         const std::function<void(std::ostream&)>& write_body,
                         const std::vector<std::string>& input_paths) {
  CheckNotAnInput(path, input_paths);
  const fs::path target(path);
  std::error_code ec;
  if (target.has_parent_path()) fs::create_directories(target.parent_path(), ec);
  const std::string temp = path + ".tmp";
  {
    std::ofstream out(temp, std::ios::binary);
    if (!out) throw std::runtime_error(path + ": cannot write " + what);
    write_body(out);
    out.close();
    if (!out) {
      fs::remove(temp, ec);
      throw std::runtime_error(path + ": cannot write " + what + " (disk full?)");
    }
  }
  fs::rename(temp, target, ec);
  if (ec) {
    const std::string reason = ec.message();
    std::error_code ignored;
    fs::remove(temp, ignored);
    throw std::runtime_error(path + ": cannot write " + what + " (" + reason + ")");
  }
}

}  // namespace colmap_lidar
