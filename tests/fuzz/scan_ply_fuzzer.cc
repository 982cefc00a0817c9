// Fuzz target: ReadPly (through ReadScan) on any bytes.
#include "tests/fuzz/scan_fuzzer.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  return colmap_lidar::fuzz::ScanTargetOneInput("scan.ply", data, size);
}
