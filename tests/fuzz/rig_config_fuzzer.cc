// Fuzz target: ParseRigConfig on any text, and the config it accepts written
// back and read again to the same cameras.
#include "colmap_ext/rig_config.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace colmap_lidar;
  const std::string text(reinterpret_cast<const char*>(data), size);
  const std::string source = "fuzz/rig.json";
  fuzz::ExpectNamedErrorOnly(source, [&] {
    const RigConfig config = ParseRigConfig(text, source);
    config.RefCamera();
    const std::string path = fuzz::ScratchFolder() + "/rig.json";
    WriteRigConfig(config, path);
    const RigConfig again = ReadRigConfig(path);
    if (again.cameras.size() != config.cameras.size() ||
        again.lidar_from_rig.has_value() != config.lidar_from_rig.has_value()) {
      std::fprintf(stderr, "fuzz: the rig written back reads differently\n");
      std::abort();
    }
  });
  return 0;
}
