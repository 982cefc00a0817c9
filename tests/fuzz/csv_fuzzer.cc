// Fuzz target: the project's CSV tables: ReadRelativeMotionsCsv (motions.csv)
// and the generic ReadCsvTable + CsvNumber under it, on any bytes.
#include "base/csv.h"
#include "sfm/relative_motions.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace colmap_lidar;
  const std::string path = fuzz::WriteScratchFile("motions.csv", data, size);
  fuzz::ExpectNamedErrorOnly(path, [&] {
    for (const RelativeMotionRecord& r : ReadRelativeMotionsCsv(path)) {
      if (r.station_i == r.station_j || !r.left_j_from_left_i.translation.allFinite()) {
        std::fprintf(stderr, "fuzz: a motion row the reader should refuse\n");
        std::abort();
      }
    }
  });
  fuzz::ExpectNamedErrorOnly(path, [&] {
    for (const CsvRow& row : ReadCsvTable(path, "a,b", "two-column table")) {
      if (row.fields.size() != 2) std::abort();
      CsvNumber(path, row, 1);
    }
  });
  return 0;
}
