// An output stream that passes everything on to another one and keeps the
// lines that start with a prefix: the mapper's warnings go to the user's
// error stream as they happen and into the report once the run is over.
#pragma once

#include <mutex>
#include <ostream>
#include <streambuf>
#include <string>
#include <vector>

namespace colmap_lidar {

class RecordingStream : public std::ostream {
 public:
  // Lines starting with `prefix` are kept, without it and without their
  // line break. Safe to write from several threads.
  RecordingStream(std::ostream& target, std::string prefix);
  // The kept lines, in the order they were finished.
  std::vector<std::string> lines() const;

 private:
  class Buffer : public std::streambuf {
   public:
    Buffer(std::ostream& target, std::string prefix)
        : target_(target), prefix_(std::move(prefix)) {}
    std::vector<std::string> lines() const;

   protected:
    int_type overflow(int_type c) override;
    std::streamsize xsputn(const char* s, std::streamsize n) override;
    int sync() override;

   private:
    void Put(char c);  // with mutex_ held
    std::ostream& target_;
    std::string prefix_;
    std::string line_;
    std::vector<std::string> lines_;
    mutable std::mutex mutex_;
  };
  Buffer buffer_;
};

}  // namespace colmap_lidar
