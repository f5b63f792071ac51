// The image codec: OpenImageIO behind a narrow interface, in a module of its own
// (caustica-oiio.so beside the program) that image_library.cpp loads on first use or ahead of
// it, on a thread of its own. Debian's OpenImageIO links 261 shared libraries; a program that
// links it pays about 0.2-0.3 s before its first line runs (docs/architecture.md), which a
// design now spends beside its solve. Only image_io.cpp and the module include this header.
#pragma once

#include <string>
#include <vector>

namespace caustica {

/// One image file's samples as its codec decodes them, converted to float (an integer sample
/// v of n bits is v / (2^n - 1)), with what the file says about them.
struct DecodedImage {
  int width = 0, height = 0, channels = 0;
  std::vector<float> samples;  ///< width * height * channels, rows from the top
  bool is_float = false;       ///< the file stores floating-point samples
  int sample_bytes = 1;        ///< bytes per stored sample (1: 8-bit)
  std::string colour_space;    ///< OpenImageIO's "oiio:ColorSpace" ("sRGB", "linear", ...)
  int alpha_channel = -1;      ///< the channel the file names alpha, or -1
};

enum class SampleType { kUint8, kUint16, kFloat };

/// What one written image is: `channels` values per pixel in `data`, stored as `type`.
struct EncodeRequest {
  std::string format_path;  ///< the path whose extension chooses the format
  std::string write_path;   ///< where the bytes go (a temporary beside it)
  int width = 0, height = 0, channels = 0;
  SampleType type = SampleType::kUint8;
  std::vector<std::string> channel_names;  ///< empty: the format's defaults
  std::string colour_space;                ///< empty: none stated
  const float* data = nullptr;
};

/// The codec's calls. Failures come back as messages (empty on success), never as exceptions:
/// the module and the program each have their own copy of caustica's error types.
class ImageCodec {
 public:
  virtual ~ImageCodec() = default;
  /// Reads `path`: an empty string, or why it cannot be read (a sentence for the user, without
  /// the path). Refuses volumes and images of more than `max_pixels` before reading pixels.
  virtual std::string decode(const std::string& path, long max_pixels, DecodedImage& out) const = 0;
  /// Writes one image: an empty string, or why it could not be written.
  virtual std::string encode(const EncodeRequest& request) const = 0;
};

}  // namespace caustica

/// The module's one exported symbol.
extern "C" const caustica::ImageCodec* caustica_image_codec();

namespace caustica {

/// Reads `path` with libpng when it is a PNG that the codec would decode to the same samples and
/// call sRGB (grey, RGB or palette, any bit depth, without transparency, gAMA, iCCP, cHRM or
/// sBIT) and of at most `max_pixels`. False otherwise, or on any libpng error: the codec then
/// reads the file, and says what is wrong with it.
bool decodePlainPng(const std::string& path, long max_pixels, DecodedImage& out);

}  // namespace caustica
