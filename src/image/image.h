// A single-channel float image, row-major, row 0 at the top (as image files store it).
#pragma once

#include <string>
#include <vector>

namespace caustica {

struct Image {
  int width = 0, height = 0;
  std::vector<float> pixels;  ///< width*height values

  Image() = default;
  Image(int w, int h, float fill = 0.f) : width(w), height(h), pixels(size_t(w) * h, fill) {}
  float& at(int x, int y) { return pixels[size_t(y) * width + x]; }
  float at(int x, int y) const { return pixels[size_t(y) * width + x]; }
  double sum() const;
  float maxValue() const;
};

/// Scales `img` to unit sum; returns the sum it had.
double normalizeToUnitSum(Image& img);

/// The linear value of an sRGB-encoded value in [0, 1] (IEC 61966-2-1).
float srgbToLinear(float v);
/// The sRGB encoding of a linear value in [0, 1].
float linearToSrgb(float v);

struct ImageLoadOptions {
  long max_pixels = 1L << 27;  ///< refuse images whose header claims more pixels than this
};

/// Reads any image OpenImageIO can (PNG 8/16-bit, JPEG, TIFF, EXR...) as linear luminance:
/// 8-bit and sRGB-tagged files are linearised, colour becomes Rec.709 luminance, alpha
/// multiplies. Throws InputError for missing, unreadable, empty, oversized or non-finite images.
Image loadLuminance(const std::string& path, const ImageLoadOptions& opts = {});

/// Exact area resampling of `src` to `w` x `h`: every output pixel is the mean of the input
/// area it covers (pixels as squares; an input pixel split between two outputs shares its
/// value by area), separable, in double precision. Flux is kept: the sum scales by
/// (w h) / (src.width src.height). Values are taken as linear light.
std::vector<double> areaResample(const Image& src, int w, int h);

/// areaResample as an image (float), negative values (none for non-negative input) clamped.
Image resample(const Image& src, int w, int h);

/// Writes a float EXR (linear values), atomically.
void writeExr(const std::string& path, const Image& img);

/// Writes an 8-bit RGB PNG, atomically. `rgb` holds width*height*3 values in [0, 1], already
/// display-encoded.
void writePngRgb(const std::string& path, int width, int height, const std::vector<float>& rgb);

/// Writes a 16-bit grey PNG of values in [0, 1] (stored as they are, no transfer function).
void writePngGrey16(const std::string& path, int width, int height, const std::vector<float>& grey);

/// Tone-maps linear flux for display: scaled so the 99.5th percentile of non-zero pixels is
/// white (or by `white` when > 0), sRGB-encoded, grey.
std::vector<float> toneMap(const Image& img, float white = 0.f);

/// Signed difference in a blue-white-red diverging map, symmetric around zero.
std::vector<float> divergingMap(const Image& signed_values, float scale = 0.f);

}  // namespace caustica
