// The image codec module (caustica-oiio.so): every image format OpenImageIO reads and writes.
// It is the only file that includes OpenImageIO; image_library.cpp loads it.
#include <OpenImageIO/imageio.h>

#include "image/codec.h"

namespace caustica {
namespace {

OIIO::TypeDesc typeOf(SampleType t) {
  switch (t) {
    case SampleType::kUint8:
      return OIIO::TypeDesc::UINT8;
    case SampleType::kUint16:
      return OIIO::TypeDesc::UINT16;
    case SampleType::kFloat:
      break;
  }
  return OIIO::TypeDesc::FLOAT;
}

class OiioCodec final : public ImageCodec {
 public:
  std::string decode(const std::string& path, long max_pixels, DecodedImage& out) const override {
    auto in = OIIO::ImageInput::open(path);
    if (!in) {
      std::string err = OIIO::geterror();
      return "not a readable image (" + (err.empty() ? "unknown format" : err) + ")";
    }
    const OIIO::ImageSpec& spec = in->spec();
    const int w = spec.width, h = spec.height, nc = spec.nchannels;
    if (w <= 0 || h <= 0 || nc <= 0)
      return "image has no pixels (" + std::to_string(w) + "x" + std::to_string(h) + ")";
    if (spec.depth > 1) return "volume images are not supported";
    if (static_cast<long>(w) * h > max_pixels)
      return "image is " + std::to_string(w) + "x" + std::to_string(h) + " pixels, more than the " +
             std::to_string(max_pixels) + " allowed";
    out.width = w;
    out.height = h;
    out.channels = nc;
    out.samples.assign(size_t(w) * h * nc, 0.f);
    if (!in->read_image(0, 0, 0, nc, OIIO::TypeDesc::FLOAT, out.samples.data()))
      return "image data cannot be read (" + in->geterror() + ")";
    in->close();
    out.is_float = spec.format.is_floating_point();
    out.sample_bytes = int(spec.format.size());
    out.colour_space = spec.get_string_attribute("oiio:ColorSpace");
    out.alpha_channel = spec.alpha_channel;
    return {};
  }

  std::string encode(const EncodeRequest& r) const override {
    OIIO::ImageSpec spec(r.width, r.height, r.channels, typeOf(r.type));
    if (!r.channel_names.empty()) spec.channelnames = r.channel_names;
    spec.attribute("Software", "caustica");
    if (!r.colour_space.empty()) spec.attribute("oiio:ColorSpace", r.colour_space);
    auto out = OIIO::ImageOutput::create(r.format_path);
    if (!out) return "no image writer for this file type";
    const bool ok = out->open(r.write_path, spec) &&
                    out->write_image(OIIO::TypeDesc::FLOAT, r.data) && out->close();
    if (!ok) return "cannot write image (" + out->geterror() + ")";
    return {};
  }
};

}  // namespace
}  // namespace caustica

extern "C" __attribute__((visibility("default"))) const caustica::ImageCodec*
caustica_image_codec() {
  static const caustica::OiioCodec codec;
  return &codec;
}
