// Target images: formats, linearisation, alpha, resampling, and the errors for bad files.
#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <png.h>

#include <algorithm>
#include <cstdio>
#include <cstring>
#include <fstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/rng.h"
#include "image/codec.h"
#include "image/image.h"
#include "image/image_library.h"
#include "image/outline_mask.h"
#include "image/targets.h"
#include "scene/scene.h"
#include "solver/registry.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::TempDir;

void writeRaw(const std::string& path, int w, int h, int nc, OIIO::TypeDesc type,
              const std::vector<float>& data) {
  auto out = OIIO::ImageOutput::create(path);
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(w, h, nc, type);
  ASSERT_TRUE(out->open(path, spec));
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, data.data()));
  out->close();
}

TEST(Images, EightBitPngIsLinearised) {
  TempDir dir;
  writeRaw(dir.file("g.png"), 2, 1, 1, OIIO::TypeDesc::UINT8, {0.5f, 1.0f});
  const Image img = loadLuminance(dir.file("g.png"));
  EXPECT_NEAR(img.at(0, 0), srgbToLinear(128.f / 255.f), 1e-6);  // 0.5 stored as 128
  EXPECT_NEAR(img.at(1, 0), 1.0, 1e-6);
}

TEST(Images, ColourBecomesLuminanceAndAlphaMultiplies) {
  TempDir dir;
  writeRaw(dir.file("c.exr"), 2, 1, 4, OIIO::TypeDesc::FLOAT, {1, 0, 0, 1, /**/ 0, 1, 0, 0.5f});
  const Image img = loadLuminance(dir.file("c.exr"));
  EXPECT_NEAR(img.at(0, 0), 0.2126, 1e-6);  // EXR is linear: no transfer function
  EXPECT_NEAR(img.at(1, 0), 0.7152 * 0.5, 1e-6);
}

TEST(Images, SixteenBitPngReads) {
  TempDir dir;
  writeRaw(dir.file("g16.png"), 1, 1, 1, OIIO::TypeDesc::UINT16, {1.0f});
  EXPECT_NEAR(loadLuminance(dir.file("g16.png")).at(0, 0), 1.0, 1e-6);
}

TEST(Images, TiffAndJpegRead) {
  TempDir dir;
  writeRaw(dir.file("t.tif"), 4, 4, 1, OIIO::TypeDesc::UINT8, std::vector<float>(16, 1.f));
  writeRaw(dir.file("j.jpg"), 4, 4, 3, OIIO::TypeDesc::UINT8, std::vector<float>(48, 1.f));
  EXPECT_NEAR(loadLuminance(dir.file("t.tif")).sum(), 16, 1e-3);
  EXPECT_NEAR(loadLuminance(dir.file("j.jpg")).sum(), 16, 0.2);
}

TEST(Images, ResamplingKeepsFluxWhereItWas) {
  Image src(8, 8, 0.f);
  src.at(6, 1) = 1.f;
  src.at(7, 1) = 1.f;
  Image dst = resample(src, 4, 4);
  float best = 0;
  int bx = -1, by = -1;
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x)
      if (dst.at(x, y) > best) best = dst.at(x, y), bx = x, by = y;
  EXPECT_EQ(bx, 3);
  EXPECT_EQ(by, 0);
  for (float v : dst.pixels) EXPECT_GE(v, 0.f);
}

// Every output pixel is the mean of the input area it covers. 120 -> 40 px: each output the
// mean of 3 x 3 inputs, so an edge on a multiple of 3 stays sharp (a box filter as wide as 3
// output pixels turned it into 0.33 / 0.67 ramps two pixels each side).
TEST(Images, ResamplingIsExactAreaAveraging) {
  Image src(120, 120, 0.f);
  for (int y = 0; y < 120; ++y)
    for (int x = 0; x < 60; ++x) src.at(x, y) = 1.f;
  const Image dst = resample(src, 40, 40);
  for (int y = 0; y < 40; ++y)
    for (int x = 0; x < 40; ++x) ASSERT_EQ(dst.at(x, y), x < 20 ? 1.f : 0.f) << x << ", " << y;

  // A ratio that is not an integer: 5 -> 2 px, output 0 covers inputs 0, 1 and half of 2.
  Image row(5, 1, 0.f);
  const float in[5] = {1, 2, 4, 8, 16};
  for (int x = 0; x < 5; ++x) row.at(x, 0) = in[x];
  const Image two = resample(row, 2, 1);
  EXPECT_FLOAT_EQ(two.at(0, 0), (1 + 2 + 0.5f * 4) / 2.5f);
  EXPECT_FLOAT_EQ(two.at(1, 0), (0.5f * 4 + 8 + 16) / 2.5f);
}

// Property: over seeded random images and sizes, down or up, the flux is kept (the sum scales
// by the pixel-count ratio) and each output lies within the range of the inputs it covers.
TEST(Images, ResamplingKeepsFluxOnRandomImages) {
  for (uint64_t seed = 0; seed < 200; ++seed) {
    Rng rng(seed, 13);
    const int sw = 1 + int(rng.below(40)), sh = 1 + int(rng.below(40));
    const int dw = 1 + int(rng.below(40)), dh = 1 + int(rng.below(40));
    Image src(sw, sh, 0.f);
    double sum = 0, lo = 1e30, hi = -1e30;
    for (float& v : src.pixels) {
      v = float(rng.uniform());
      sum += v;
      lo = std::min(lo, double(v));
      hi = std::max(hi, double(v));
    }
    const std::vector<double> out = areaResample(src, dw, dh);
    double out_sum = 0;
    for (double v : out) {
      out_sum += v;
      EXPECT_GE(v, lo - 1e-9) << seed;
      EXPECT_LE(v, hi + 1e-9) << seed;
    }
    EXPECT_NEAR(out_sum, sum * double(dw) * dh / (double(sw) * sh), 1e-9 * sum * dw * dh) << seed;
  }
}

TEST(Images, BadFilesAreClearErrors) {
  TempDir dir;
  EXPECT_THROW(loadLuminance(dir.file("missing.png")), InputError);
  { std::ofstream(dir.file("empty.png")); }
  EXPECT_THROW(loadLuminance(dir.file("empty.png")), InputError);
  { std::ofstream(dir.file("text.png")) << "this is not an image at all"; }
  EXPECT_THROW(loadLuminance(dir.file("text.png")), InputError);
  writeRaw(dir.file("nan.exr"), 2, 1, 1, OIIO::TypeDesc::FLOAT, {1.f, NAN});
  try {
    loadLuminance(dir.file("nan.exr"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("not finite"), std::string::npos);
  }
  writeRaw(dir.file("big.exr"), 64, 64, 1, OIIO::TypeDesc::FLOAT, std::vector<float>(64 * 64, 1.f));
  ImageLoadOptions small;
  small.max_pixels = 1000;
  EXPECT_THROW(loadLuminance(dir.file("big.exr"), small), InputError);
}

// One PNG written with libpng itself: `type` and `depth` as the file stores them, random
// samples, and the chunks asked for (each one the reader must decline or may take).
struct PngKind {
  int type = PNG_COLOR_TYPE_GRAY, depth = 8;
  bool interlaced = false, srgb = false, gamma = false, transparency = false, sbit = false;
};

void writePng(const std::string& path, int w, int h, const PngKind& k, Rng& rng) {
  FILE* f = std::fopen(path.c_str(), "wb");
  ASSERT_TRUE(f);
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  png_infop info = png_create_info_struct(png);
  png_init_io(png, f);
  png_set_IHDR(png, info, png_uint_32(w), png_uint_32(h), k.depth, k.type,
               k.interlaced ? PNG_INTERLACE_ADAM7 : PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  const int channels = png_get_channels(png, info);
  if (k.type == PNG_COLOR_TYPE_PALETTE) {
    std::vector<png_color> palette(size_t(1) << k.depth);
    for (png_color& c : palette)
      c = {png_byte(rng.below(256)), png_byte(rng.below(256)), png_byte(rng.below(256))};
    png_set_PLTE(png, info, palette.data(), int(palette.size()));
  }
  if (k.srgb) png_set_sRGB(png, info, PNG_sRGB_INTENT_PERCEPTUAL);
  if (k.gamma) png_set_gAMA(png, info, 1.0);
  if (k.transparency) {
    png_byte alpha[1] = {0};
    png_color_16 grey{};
    png_set_tRNS(png, info, alpha, 1, &grey);
  }
  if (k.sbit) {
    png_color_8 bits{};
    bits.gray = bits.red = bits.green = bits.blue = png_byte(std::max(1, k.depth - 1));
    bits.alpha = png_byte(k.depth);
    png_set_sBIT(png, info, &bits);
  }
  png_write_info(png, info);
  const size_t row_bytes = (size_t(w) * size_t(channels) * size_t(k.depth) + 7) / 8;
  std::vector<png_byte> bytes(row_bytes * size_t(h));
  for (png_byte& b : bytes) b = png_byte(rng.below(256));
  std::vector<png_bytep> rows(static_cast<size_t>(h));
  for (int y = 0; y < h; ++y) rows[size_t(y)] = bytes.data() + size_t(y) * row_bytes;
  png_write_image(png, rows.data());
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  std::fclose(f);
}

// Every kind of PNG the libpng reader takes, random sizes and samples: the same samples, to the
// bit, and the same description as OpenImageIO's (the codec module) gives, so a target reads
// the same whichever reads it.
TEST(ImageCodec, PlainPngsReadTheSameByLibpngAsByTheCodec) {
  TempDir dir;
  Rng rng(2026);
  std::vector<PngKind> kinds;
  for (int depth : {1, 2, 4, 8, 16}) kinds.push_back({PNG_COLOR_TYPE_GRAY, depth});
  for (int depth : {8, 16}) kinds.push_back({PNG_COLOR_TYPE_RGB, depth});
  for (int depth : {1, 2, 4, 8}) kinds.push_back({PNG_COLOR_TYPE_PALETTE, depth});
  const size_t plain = kinds.size();
  for (size_t i = 0; i < plain; ++i) {
    PngKind k = kinds[i];
    k.interlaced = true;
    kinds.push_back(k);
    k.interlaced = false;
    k.srgb = true;
    kinds.push_back(k);
  }
  int files = 0;
  for (const PngKind& k : kinds)
    for (int rep = 0; rep < 4; ++rep) {
      const int w = 1 + int(rng.below(40)), h = 1 + int(rng.below(30));
      const std::string path = dir.file("p" + std::to_string(files++) + ".png");
      writePng(path, w, h, k, rng);
      DecodedImage fast, codec;
      ASSERT_TRUE(decodePlainPng(path, 1L << 27, fast))
          << "type " << k.type << " depth " << k.depth;
      ASSERT_EQ(imageCodec().decode(path, 1L << 27, codec), "");
      SCOPED_TRACE("type " + std::to_string(k.type) + " depth " + std::to_string(k.depth) +
                   (k.interlaced ? " interlaced" : "") + (k.srgb ? " sRGB" : ""));
      EXPECT_EQ(fast.width, codec.width);
      EXPECT_EQ(fast.height, codec.height);
      EXPECT_EQ(fast.channels, codec.channels);
      EXPECT_EQ(fast.is_float, codec.is_float);
      EXPECT_EQ(fast.sample_bytes, codec.sample_bytes);
      EXPECT_EQ(fast.colour_space, codec.colour_space);
      EXPECT_EQ(fast.alpha_channel, codec.alpha_channel);
      ASSERT_EQ(fast.samples.size(), codec.samples.size());
      EXPECT_EQ(std::memcmp(fast.samples.data(), codec.samples.data(),
                            fast.samples.size() * sizeof(float)),
                0);
    }
  EXPECT_EQ(files, int(kinds.size()) * 4);
  // What caustica writes itself (the bundled scenes' targets) is plain too.
  const std::string own = dir.file("own.png");
  writePngRgb(own, 3, 2, std::vector<float>(18, 0.25f));
  DecodedImage d;
  EXPECT_TRUE(decodePlainPng(own, 1L << 27, d));
}

// Transparency, alpha channels, a stated gamma or significant bits, a file that is not a PNG or
// is cut short, one over the pixel limit: the libpng reader declines them all, and
// loadLuminance reads or refuses them through the codec as before.
TEST(ImageCodec, TheLibpngReaderLeavesEveryOtherFileToTheCodec) {
  TempDir dir;
  Rng rng(7);
  const std::vector<PngKind> others = {{PNG_COLOR_TYPE_GRAY_ALPHA, 8},
                                       {PNG_COLOR_TYPE_RGB_ALPHA, 8},
                                       {PNG_COLOR_TYPE_RGB_ALPHA, 16},
                                       {PNG_COLOR_TYPE_GRAY, 8, false, false, true},
                                       {PNG_COLOR_TYPE_RGB, 16, false, false, true},
                                       {PNG_COLOR_TYPE_PALETTE, 8, false, false, false, true},
                                       {PNG_COLOR_TYPE_GRAY, 16, false, false, false, false, true}};
  for (size_t i = 0; i < others.size(); ++i) {
    const std::string path = dir.file(std::to_string(i) + "-other.png");
    writePng(path, 9, 7, others[i], rng);
    DecodedImage d;
    EXPECT_FALSE(decodePlainPng(path, 1L << 27, d)) << i;
    const Image img = loadLuminance(path);
    EXPECT_EQ(img.width, 9);
    EXPECT_EQ(img.height, 7);
  }
  const std::string whole = dir.file("whole.png"), cut = dir.file("cut.png");
  writePng(whole, 64, 64, {}, rng);
  DecodedImage d;
  EXPECT_FALSE(decodePlainPng(whole, 1000, d));  // over the limit: the codec's message
  ImageLoadOptions small;
  small.max_pixels = 1000;
  EXPECT_THROW(loadLuminance(whole, small), InputError);
  const std::string bytes = readFileBytes(whole);
  { std::ofstream(cut, std::ios::binary) << bytes.substr(0, bytes.size() / 2); }
  EXPECT_FALSE(decodePlainPng(cut, 1L << 27, d));
  EXPECT_THROW(loadLuminance(cut), InputError);
  EXPECT_FALSE(decodePlainPng(dir.file("missing.png"), 1L << 27, d));
}

// A mask's contour: a lit square with a hole gives its outside and the hole, counter-clockwise,
// enclosing the lit pixels' area (the corners cut at 45 degrees through the pixel centres'
// lattice); diagonal neighbours stay apart, so two of them are two pieces.
TEST(OutlineMask, RingsBoundTheLitPixels) {
  Image frame(8, 8, 0.f);
  for (int y = 1; y < 7; ++y)
    for (int x = 1; x < 7; ++x) frame.at(x, y) = (x >= 3 && x < 5 && y >= 3 && y < 5) ? 0.f : 1.f;
  const auto rings = maskRings(frame, 8, 8, "mask");  // 1 mm pixels
  ASSERT_EQ(rings.size(), 2u);
  for (const auto& r : rings) EXPECT_GT(Outline::signedArea(r), 0);
  // The outside: the 6 x 6 block with its four corners cut (half a pixel each way): 36 - 0.5.
  EXPECT_NEAR(Outline::signedArea(rings[0]), 36 - 4 * 0.125, 1e-9);
  // The hole: the 2 x 2 gap, its corners cut the same way.
  EXPECT_NEAR(Outline::signedArea(rings[1]), 4 - 4 * 0.125, 1e-9);
  Outline o;
  o.kind = Outline::Kind::Mask;
  o.rings = rings;
  EXPECT_TRUE(o.contains(-2.5, 2.5, 8, 8));  // pixel (1, 1): lit, near the top left
  EXPECT_FALSE(o.contains(0, 0, 8, 8));      // the hole's centre
  EXPECT_FALSE(o.contains(3.8, 3.8, 8, 8));  // outside the block

  Image diagonal(4, 4, 0.f);
  diagonal.at(1, 1) = diagonal.at(2, 2) = 1.f;
  EXPECT_THROW(
      {
        try {
          maskRings(diagonal, 4, 4, "scene.json: object.outline.image");
        } catch (const InputError& e) {
          EXPECT_NE(std::string(e.what()).find("2 separate pieces"), std::string::npos) << e.what();
          throw;
        }
      },
      InputError);
  EXPECT_THROW(maskRings(Image(4, 4, 0.2f), 4, 4, "mask"), InputError);  // nothing lit
}

TEST(Targets, AllBlackImageNamesThePattern) {
  TempDir dir;
  writeRaw(dir.file("black.png"), 4, 4, 1, OIIO::TypeDesc::UINT8, std::vector<float>(16, 0.f));
  const Scene s =
      parseScene(R"({"object": {"width": 10, "height": 10, "cells": [4, 4], "thickness": 3},
     "patterns": [{"name": "dark", "image": "black.png", "distance": 50, "size": [10, 10]}]})",
                 "s.json", dir.path(), solverCatalog());
  try {
    loadTargets(s);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("patterns[0].image"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("black everywhere"), std::string::npos) << e.what();
  }
}

TEST(Targets, NormalisedOnTheWorkingGrid) {
  TempDir dir;
  writeRaw(dir.file("w.png"), 30, 20, 1, OIIO::TypeDesc::UINT8, std::vector<float>(600, 1.f));
  const Scene s =
      parseScene(R"({"object": {"width": 10, "height": 10, "cells": [8, 6], "thickness": 3},
     "patterns": [{"name": "w", "image": "w.png", "distance": 50, "size": [10, 10]}]})",
                 "s.json", dir.path(), solverCatalog());
  const auto t = loadTargets(s);
  EXPECT_EQ(t[0].pmf.width, 8);
  EXPECT_EQ(t[0].pmf.height, 6);
  EXPECT_NEAR(t[0].pmf.sum(), 1.0, 1e-5);
}

TEST(Targets, FinerTargetsComeFromTheSourceImage) {
  // An 80 x 40 image lit from column 25 on: the 8 x 4 receiver's pixel 2 (columns 20-30) is
  // half lit, the 16 x 8 grid made finer from the source keeps the edge sharp (its column 4,
  // 20-25, dark; column 5, 25-30, lit), which splitting the receiver's pixels would not.
  TempDir dir;
  std::vector<float> px(3200, 0.f);
  for (int y = 0; y < 40; ++y)
    for (int x = 25; x < 80; ++x) px[size_t(y) * 80 + x] = 1.f;
  writeRaw(dir.file("e.png"), 80, 40, 1, OIIO::TypeDesc::UINT8, px);
  const Scene s =
      parseScene(R"({"object": {"width": 10, "height": 5, "cells": [8, 4], "thickness": 3},
     "patterns": [{"name": "e", "image": "e.png", "distance": 50, "size": [10, 5]}]})",
                 "s.json", dir.path(), solverCatalog());
  const std::vector<Target> t = loadTargets(s);
  ASSERT_TRUE(t[0].source);
  EXPECT_NEAR(t[0].pmf.at(2, 0), 0.5 * t[0].pmf.at(3, 0), 1e-6);
  const std::vector<Target> f = finerTargets(t, 2);
  ASSERT_EQ(f[0].pmf.width, 16);
  ASSERT_EQ(f[0].pmf.height, 8);
  EXPECT_EQ(f[0].receiver.res_x, 16);
  EXPECT_EQ(f[0].receiver.w, t[0].receiver.w);
  EXPECT_NEAR(f[0].pmf.sum(), 1.0, 1e-5);
  for (int y = 0; y < 8; ++y) {
    EXPECT_NEAR(f[0].pmf.at(4, y), 0.0, 1e-7);
    EXPECT_NEAR(f[0].pmf.at(5, y), 1.0 / 88, 1e-6);  // 11 lit columns of 8 rows
  }
  // Summed back over 2 x 2 blocks the finer pmf is the receiver's.
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 8; ++x) {
      const double sum = f[0].pmf.at(2 * x, 2 * y) + f[0].pmf.at(2 * x + 1, 2 * y) +
                         f[0].pmf.at(2 * x, 2 * y + 1) + f[0].pmf.at(2 * x + 1, 2 * y + 1);
      EXPECT_NEAR(sum, t[0].pmf.at(x, y), 1e-6) << x << ", " << y;
    }
}

TEST(Targets, FinerTargetsWithoutASourceSplitEveryPixel) {
  Target t;
  t.receiver.res_x = 3;
  t.receiver.res_y = 2;
  t.pmf = Image(3, 2);
  for (int i = 0; i < 6; ++i) t.pmf.pixels[size_t(i)] = float(i) / 15.f;  // sums to 1
  const std::vector<Target> f = finerTargets({t}, 3);
  ASSERT_EQ(f[0].pmf.width, 9);
  ASSERT_EQ(f[0].pmf.height, 6);
  for (int y = 0; y < 6; ++y)
    for (int x = 0; x < 9; ++x) EXPECT_NEAR(f[0].pmf.at(x, y), t.pmf.at(x / 3, y / 3) / 9.0, 1e-7);
  EXPECT_EQ(finerTargets({t}, 1)[0].pmf.width, 3);
}

}  // namespace
}  // namespace caustica
