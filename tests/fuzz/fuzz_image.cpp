// libFuzzer target: the target-image loader (libpng for plain PNGs, else OpenImageIO) on
// arbitrary files.
#include "core/error.h"
#include "fuzz_file.h"
#include "image/image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path =
      fuzzFile(data, size, {".png", ".jpg", ".exr", ".tif", ".bmp", ".hdr", ".tga", ".pnm"});
  try {
    caustica::ImageLoadOptions opts;
    opts.max_pixels = 1 << 20;  // keep each input cheap
    caustica::Image img = caustica::loadLuminance(path, opts);
    caustica::resample(img, 7, 5);
  } catch (const caustica::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
