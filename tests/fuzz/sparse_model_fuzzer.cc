// Fuzz target: the sparse-model readers. Byte 0 picks one: the single-file
// readers of cameras, images and points3D, binary and text (0-5) on the rest
// of the input, or a whole model folder, binary or text (6, 7), whose three
// files are the rest of the input cut at two uint16 lengths; a model read
// whole is also checked for consistency (which may refuse it, with any
// std::runtime_error).
#include "colmap_ext/sparse_model.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace colmap_lidar;
  fuzz::InputCursor in(data, size);
  const uint8_t which = in.Take<uint8_t>() % 8;
  static const char* const kNames[] = {"cameras.bin", "images.bin", "points3D.bin",
                                       "cameras.txt", "images.txt", "points3D.txt"};
  if (which < 6) {
    const std::string path = fuzz::WriteScratchFile(kNames[which], in.data(), in.size());
    fuzz::ExpectNamedErrorOnly(path, [&] {
      switch (which) {
        case 0: ReadCamerasBinary(path); break;
        case 1: ReadImagesBinary(path); break;
        case 2: ReadPoints3DBinary(path); break;
        case 3: ReadCamerasText(path); break;
        case 4: ReadImagesText(path); break;
        case 5: ReadPoints3DText(path); break;
      }
    });
    return 0;
  }
  const bool binary = which == 6;
  const std::string folder = fuzz::ScratchFolder() + (binary ? "/model_bin" : "/model_txt");
  std::string command = "mkdir -p '" + folder + "'";
  if (std::system(command.c_str()) != 0) std::abort();
  const size_t length0 = in.Take<uint16_t>();
  const size_t length1 = in.Take<uint16_t>();
  const std::string files[3] = {in.TakeBytes(length0), in.TakeBytes(length1),
                                in.TakeBytes(in.size())};
  for (int k = 0; k < 3; ++k) {
    const std::string name = std::string(binary ? "model_bin/" : "model_txt/") +
                             kNames[k + (binary ? 0 : 3)];
    fuzz::WriteScratchFile(name, reinterpret_cast<const uint8_t*>(files[k].data()),
                           files[k].size());
  }
  SparseModel model;
  bool read = false;
  fuzz::ExpectNamedErrorOnly(folder, [&] {
    model = binary ? ReadSparseModelBinary(folder) : ReadSparseModelText(folder);
    read = true;
  });
  if (!read) return 0;
  try {  // a model has no path; its callers name the folder
    model.CheckConsistency();
  } catch (const std::runtime_error&) {
  }
  return 0;
}
