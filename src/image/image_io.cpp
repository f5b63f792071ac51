// Image files (through the codec module, codec.h, or libpng for plain PNGs), resampling,
// tone maps.

#include <algorithm>
#include <cmath>
#include <filesystem>

#include "core/atomic_file.h"
#include "core/error.h"
#include "image/codec.h"
#include "image/image.h"
#include "image/image_library.h"

namespace caustica {

double Image::sum() const {
  double s = 0;
  for (float v : pixels) s += v;
  return s;
}

float Image::maxValue() const {
  float m = 0;
  for (float v : pixels) m = std::max(m, v);
  return m;
}

double normalizeToUnitSum(Image& img) {
  double s = img.sum();
  if (s > 0)
    for (float& v : img.pixels) v = static_cast<float>(v / s);
  return s;
}

float srgbToLinear(float v) {
  v = std::clamp(v, 0.f, 1.f);
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

float linearToSrgb(float v) {
  v = std::clamp(v, 0.f, 1.f);
  return v <= 0.0031308f ? 12.92f * v : 1.055f * std::pow(v, 1.f / 2.4f) - 0.055f;
}

Image loadLuminance(const std::string& path, const ImageLoadOptions& opts) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (!fs::exists(path, ec)) throw InputError(path + ": image file does not exist");
  if (fs::is_directory(path, ec)) throw InputError(path + ": is a folder, not an image");
  if (fs::file_size(path, ec) == 0) throw InputError(path + ": image file is empty (0 bytes)");

  DecodedImage d;
  if (!decodePlainPng(path, opts.max_pixels, d)) {
    d = {};
    const std::string why = imageCodec().decode(path, opts.max_pixels, d);
    if (!why.empty()) throw InputError(path + ": " + why);
  }
  const int w = d.width, h = d.height, nc = d.channels;
  const std::vector<float>& data = d.samples;

  // 8-bit files are sRGB-encoded; other integer files only when tagged so; float is linear.
  std::string cs = d.colour_space;
  std::transform(cs.begin(), cs.end(), cs.begin(), ::tolower);
  bool srgb = !d.is_float && (d.sample_bytes == 1 || cs == "srgb");
  if (cs == "linear" || cs == "scene_linear") srgb = false;

  const int alpha = d.alpha_channel >= 0 ? d.alpha_channel : (nc == 2 || nc == 4 ? nc - 1 : -1);
  Image img(w, h);
  for (size_t i = 0; i < size_t(w) * h; ++i) {
    const float* px = &data[i * nc];
    auto lin = [&](int c) {
      float v = px[c];
      if (!std::isfinite(v))
        throw InputError(path + ": pixel " + std::to_string(i % w) + "," + std::to_string(i / w) +
                         " is not finite (NaN or Inf)");
      return srgb ? srgbToLinear(v) : v;
    };
    float y;
    int colour = nc - (alpha >= 0 ? 1 : 0);
    if (colour >= 3)
      y = 0.2126f * lin(0) + 0.7152f * lin(1) + 0.0722f * lin(2);
    else
      y = lin(0);
    if (alpha >= 0) {
      float a = px[alpha];
      if (!std::isfinite(a)) throw InputError(path + ": alpha is not finite (NaN or Inf)");
      y *= std::clamp(a, 0.f, 1.f);
    }
    if (y < 0)
      throw InputError(path + ": pixel " + std::to_string(i % w) + "," + std::to_string(i / w) +
                       " is negative (" + std::to_string(y) + "); light cannot be negative");
    img.pixels[i] = y;
  }
  return img;
}

std::vector<double> areaResample(const Image& src, int w, int h) {
  auto weights = [](int n_in, int n_out) {
    // Per output pixel: (input pixel, weight) pairs, weights summing to 1.
    std::vector<std::vector<std::pair<int, double>>> wt(n_out);
    const double scale = double(n_in) / n_out;
    for (int o = 0; o < n_out; ++o) {
      const double lo = o * scale, hi = (o + 1) * scale;
      for (int i = int(std::floor(lo)); i < int(std::ceil(hi)) && i < n_in; ++i) {
        const double a = std::max(lo, double(i)), b = std::min(hi, i + 1.0);
        if (b > a) wt[o].push_back({i, (b - a) / scale});
      }
    }
    return wt;
  };
  const auto wx = weights(src.width, w), wy = weights(src.height, h);
  std::vector<double> rows(size_t(src.height) * w, 0.0), out(size_t(w) * h, 0.0);
  for (int y = 0; y < src.height; ++y)
    for (int x = 0; x < w; ++x)
      for (const auto& [i, a] : wx[x]) rows[size_t(y) * w + x] += a * src.at(i, y);
  for (int y = 0; y < h; ++y)
    for (const auto& [j, b] : wy[y])
      for (int x = 0; x < w; ++x) out[size_t(y) * w + x] += b * rows[size_t(j) * w + x];
  return out;
}

Image resample(const Image& src, int w, int h) {
  if (src.width == w && src.height == h) return src;
  CAUSTICA_CHECK(w > 0 && h > 0 && src.width > 0 && src.height > 0, "resampling an empty image");
  const std::vector<double> v = areaResample(src, w, h);
  Image dst(w, h);
  for (size_t i = 0; i < v.size(); ++i) dst.pixels[i] = float(std::max(v[i], 0.0));
  return dst;
}

namespace {
/// One image through the codec, atomically.
void encodeAtomically(const std::string& path, EncodeRequest request) {
  TemporaryFile tmp(path);
  request.format_path = path;
  request.write_path = tmp.path();
  const std::string why = imageCodec().encode(request);
  if (!why.empty()) throw IoError(path + ": " + why);
  tmp.commit();
}
}  // namespace

void writeExr(const std::string& path, const Image& img) {
  EncodeRequest r;
  r.width = img.width;
  r.height = img.height;
  r.channels = 1;
  r.type = SampleType::kFloat;
  r.channel_names = {"Y"};
  r.colour_space = "Linear";
  r.data = img.pixels.data();
  encodeAtomically(path, r);
}

void writePngRgb(const std::string& path, int width, int height, const std::vector<float>& rgb) {
  EncodeRequest r;
  r.width = width;
  r.height = height;
  r.channels = 3;
  r.type = SampleType::kUint8;
  r.data = rgb.data();
  encodeAtomically(path, r);
}

void writePngGrey16(const std::string& path, int width, int height,
                    const std::vector<float>& grey) {
  EncodeRequest r;
  r.width = width;
  r.height = height;
  r.channels = 1;
  r.type = SampleType::kUint16;
  r.colour_space = "Linear";
  r.data = grey.data();
  encodeAtomically(path, r);
}

std::vector<float> toneMap(const Image& img, float white) {
  if (!(white > 0)) {
    std::vector<float> nz;
    for (float v : img.pixels)
      if (v > 0) nz.push_back(v);
    if (!nz.empty()) {
      size_t k = std::min(nz.size() - 1, size_t(0.995 * double(nz.size())));
      std::nth_element(nz.begin(), nz.begin() + k, nz.end());
      white = nz[k];
    }
  }
  std::vector<float> rgb(img.pixels.size() * 3, 0.f);
  if (!(white > 0)) return rgb;
  for (size_t i = 0; i < img.pixels.size(); ++i) {
    float v = linearToSrgb(img.pixels[i] / white);
    rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = v;
  }
  return rgb;
}

std::vector<float> divergingMap(const Image& e, float scale) {
  if (!(scale > 0))
    for (float v : e.pixels) scale = std::max(scale, std::abs(v));
  std::vector<float> rgb(e.pixels.size() * 3, 1.f);
  if (!(scale > 0)) return rgb;
  for (size_t i = 0; i < e.pixels.size(); ++i) {
    float t = std::clamp(e.pixels[i] / scale, -1.f, 1.f);
    // Positive (too bright) towards red, negative (too dark) towards blue, zero white.
    float r = t >= 0 ? 1.f : 1.f + t, b = t <= 0 ? 1.f : 1.f - t, g = 1.f - std::abs(t);
    rgb[3 * i] = r;
    rgb[3 * i + 1] = g;
    rgb[3 * i + 2] = b;
  }
  return rgb;
}

}  // namespace caustica
