#include "base/recording_stream.h"

namespace colmap_lidar {

RecordingStream::RecordingStream(std::ostream& target, std::string prefix)
    : std::ostream(nullptr), buffer_(target, std::move(prefix)) {
  rdbuf(&buffer_);
}

std::vector<std::string> RecordingStream::lines() const { return buffer_.lines(); }

std::vector<std::string> RecordingStream::Buffer::lines() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return lines_;
}

void RecordingStream::Buffer::Put(char c) {
  target_.put(c);
  if (c != '\n') {
    line_.push_back(c);
    return;
  }
  if (line_.compare(0, prefix_.size(), prefix_) == 0) lines_.push_back(line_.substr(prefix_.size()));
  line_.clear();
}

RecordingStream::Buffer::int_type RecordingStream::Buffer::overflow(int_type c) {
  if (traits_type::eq_int_type(c, traits_type::eof())) return traits_type::not_eof(c);
  std::lock_guard<std::mutex> lock(mutex_);
  Put(traits_type::to_char_type(c));
  return c;
}

std::streamsize RecordingStream::Buffer::xsputn(const char* s, std::streamsize n) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (std::streamsize i = 0; i < n; ++i) Put(s[i]);
  return n;
}

int RecordingStream::Buffer::sync() {
  std::lock_guard<std::mutex> lock(mutex_);
  target_.flush();
  return target_ ? 0 : -1;
}

}  // namespace colmap_lidar
