// The PNGs a design's targets usually are, read with libpng itself, so that a design need not
// wait for the image codec module (codec.h) before its solve. Only files whose samples
// OpenImageIO decodes the same way and calls sRGB are taken; test_images holds the two readers
// to the same bits on every kind taken.
#include <png.h>

#include <csetjmp>
#include <cstdio>
#include <vector>

#include "image/codec.h"

namespace caustica {
namespace {

// Quiet: a file this reader declines, the codec reads and judges.
void declineError(png_structp png, png_const_charp) { png_longjmp(png, 1); }
void ignoreWarning(png_structp, png_const_charp) {}

// libpng reports errors by longjmp: these two hold no C++ object that the jump could skip.

bool readHeader(png_structp png, png_infop info, FILE* file) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_init_io(png, file);
  png_read_info(png, info);
  return true;
}

bool readRows(png_structp png, png_infop info, png_bytep* rows) {
  if (setjmp(png_jmpbuf(png))) return false;
  png_read_image(png, rows);
  png_read_end(png, info);
  return true;
}

/// Grey, RGB or palette, with no transparency and none of the chunks that would make
/// OpenImageIO name another colour space or scale the samples (gAMA, iCCP, cHRM, sBIT).
bool plain(png_structp png, png_infop info) {
  const int type = png_get_color_type(png, info);
  if (type != PNG_COLOR_TYPE_GRAY && type != PNG_COLOR_TYPE_RGB && type != PNG_COLOR_TYPE_PALETTE)
    return false;
  if (png_get_valid(png, info, PNG_INFO_tRNS | PNG_INFO_iCCP | PNG_INFO_sBIT)) return false;
  // libpng gives an sRGB file the gAMA and cHRM of sRGB too; OpenImageIO calls it sRGB.
  return png_get_valid(png, info, PNG_INFO_sRGB) ||
         !png_get_valid(png, info, PNG_INFO_gAMA | PNG_INFO_cHRM);
}

}  // namespace

bool decodePlainPng(const std::string& path, long max_pixels, DecodedImage& out) {
  FILE* file = std::fopen(path.c_str(), "rb");
  if (!file) return false;
  png_byte signature[8];
  const bool is_png = std::fread(signature, 1, 8, file) == 8 && png_sig_cmp(signature, 0, 8) == 0;
  std::rewind(file);
  png_structp png =
      is_png ? png_create_read_struct(PNG_LIBPNG_VER_STRING, nullptr, declineError, ignoreWarning)
             : nullptr;
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  bool ok = info && readHeader(png, info, file) && plain(png, info);
  if (ok) {
    const long w = long(png_get_image_width(png, info)), h = long(png_get_image_height(png, info));
    ok = w > 0 && h > 0 && w * h <= max_pixels;
    if (ok) {
      png_set_expand(png);  // palette to RGB, grey under 8 bits to 8 (as OpenImageIO does)
      const bool wide = png_get_bit_depth(png, info) == 16;
      if (wide) png_set_swap(png);  // to the machine's order
      png_set_interlace_handling(png);
      png_read_update_info(png, info);
      const size_t row_bytes = png_get_rowbytes(png, info);
      std::vector<png_byte> bytes(row_bytes * size_t(h));
      std::vector<png_bytep> rows(static_cast<size_t>(h));
      for (long y = 0; y < h; ++y) rows[size_t(y)] = bytes.data() + size_t(y) * row_bytes;
      ok = readRows(png, info, rows.data());
      if (ok) {
        out.width = int(w);
        out.height = int(h);
        out.channels = png_get_channels(png, info);
        out.is_float = false;
        out.sample_bytes = wide ? 2 : 1;
        out.colour_space = "sRGB";
        out.alpha_channel = -1;
        const size_t n = size_t(w) * size_t(h) * size_t(out.channels);
        out.samples.resize(n);
        // The scaling OpenImageIO's conversion to float uses, to the bit.
        if (wide) {
          const auto* v = reinterpret_cast<const png_uint_16*>(bytes.data());
          for (size_t k = 0; k < n; ++k) out.samples[k] = float(v[k]) * (1.f / 65535.f);
        } else {
          for (size_t k = 0; k < n; ++k) out.samples[k] = float(bytes[k]) * (1.f / 255.f);
        }
      }
    }
  }
  png_destroy_read_struct(png ? &png : nullptr, info ? &info : nullptr, nullptr);
  std::fclose(file);
  return ok;
}

}  // namespace caustica
