#include "base/recording_stream.h"

#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace colmap_lidar {
namespace {

// Everything reaches the target as written; the warnings are kept, without
// their prefix, in the order they were finished; unfinished lines are not.
TEST(RecordingStream, PassesEverythingOnAndKeepsTheWarnings) {
  std::ostringstream target;
  RecordingStream stream(target, "warning: ");
  stream << "warning: station " << 7 << ": no LiDAR scan\n"
         << "error: not kept\n"
         << "  warning: not at the start\n"
         << "warning: second\n"
         << "warning: unfinished";
  EXPECT_EQ(target.str(),
            "warning: station 7: no LiDAR scan\nerror: not kept\n  warning: not at the start\n"
            "warning: second\nwarning: unfinished");
  EXPECT_EQ(stream.lines(), (std::vector<std::string>{"station 7: no LiDAR scan", "second"}));
}

// Lines written whole from several threads are each kept once.
TEST(RecordingStream, LinesFromSeveralThreadsAreKeptWhole) {
  std::ostringstream target;
  RecordingStream stream(target, "warning: ");
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&stream, t] {
      for (int i = 0; i < 100; ++i) {
        const std::string line = "warning: thread " + std::to_string(t) + " line " +
                                 std::to_string(i) + "\n";
        stream.write(line.data(), static_cast<std::streamsize>(line.size()));
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  const std::vector<std::string> lines = stream.lines();
  ASSERT_EQ(lines.size(), 400u);
  for (const std::string& line : lines) EXPECT_EQ(line.rfind("thread ", 0), 0u) << line;
}

}  // namespace
}  // namespace colmap_lidar
