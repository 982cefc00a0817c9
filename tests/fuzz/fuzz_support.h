// Shared pieces of the fuzz targets (tests/fuzz/*_fuzzer.cc).
//
// Each target defines LLVMFuzzerTestOneInput. Built with clang and
// -fsanitize=fuzzer (scripts/fuzz.sh) it is a libFuzzer binary; built
// otherwise it is linked with replay_main.cc and replays its seed corpus
// (the ctest tests Fuzz.*).
//
// What a target checks beyond the sanitizers: a reader given any bytes either
// returns or throws std::runtime_error whose message names the file (or the
// source the caller gave); any other exception (std::out_of_range from a bare
// vector::at, std::bad_alloc, std::length_error) escapes the target, and a
// message that does not name the file aborts it. Either is a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <functional>
#include <stdexcept>
#include <string>

namespace colmap_lidar::fuzz {

// A folder for this process's scratch files: /dev/shm where it exists (no
// disk traffic), else /tmp. Created on first use, named by the process id.
inline const std::string& ScratchFolder() {
  static const std::string folder = [] {
    const char* base = access("/dev/shm", W_OK) == 0 ? "/dev/shm" : "/tmp";
    std::string path = std::string(base) + "/colmap_lidar_fuzz_" + std::to_string(getpid());
    std::string command = "mkdir -p '" + path + "'";
    if (std::system(command.c_str()) != 0) {
      std::fprintf(stderr, "fuzz: cannot create %s\n", path.c_str());
      std::abort();
    }
    return path;
  }();
  return folder;
}

// Writes `size` bytes to ScratchFolder()/NAME and returns the path.
inline std::string WriteScratchFile(const std::string& name, const uint8_t* data, size_t size) {
  const std::string path = ScratchFolder() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::fprintf(stderr, "fuzz: cannot write %s\n", path.c_str());
    std::abort();
  }
  return path;
}

// Runs `read`; a std::runtime_error must name `expected_in_message` (a path
// or source name), else the target aborts with the message.
inline void ExpectNamedErrorOnly(const std::string& expected_in_message,
                                 const std::function<void()>& read) {
  try {
    read();
  } catch (const std::runtime_error& e) {
    const std::string message = e.what();
    if (message.find(expected_in_message) == std::string::npos) {
      std::fprintf(stderr, "fuzz: the error does not name '%s': %s\n",
                   expected_in_message.c_str(), message.c_str());
      std::abort();
    }
  }
}

// Reads little-endian integers off the front of a fuzz input.
class InputCursor {
 public:
  InputCursor(const uint8_t* data, size_t size) : data_(data), size_(size) {}
  template <typename T>
  T Take() {
    T value{};
    const size_t n = std::min(sizeof(T), size_);
    std::memcpy(&value, data_, n);
    data_ += n;
    size_ -= n;
    return value;
  }
  // The next min(n, remaining) bytes.
  std::string TakeBytes(size_t n) {
    n = std::min(n, size_);
    std::string bytes(reinterpret_cast<const char*>(data_), n);
    data_ += n;
    size_ -= n;
    return bytes;
  }
  const uint8_t* data() const { return data_; }
  size_t size() const { return size_; }

 private:
  const uint8_t* data_;
  size_t size_;
};

}  // namespace colmap_lidar::fuzz
