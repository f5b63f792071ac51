// Dark stays dark where it matters most: both QR codes of `caustica example qr` decode with a
// real decoder (libzbar) from the converged STL renders at 128 x 128 and 256 x 256 cells.
#include <gtest/gtest.h>
#include <zbar.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "image/image.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

/// What a phone sees of a caustic QR code: the render binarised at half the mean light on the
/// code's lit modules (lit = module), the quiet zone added, 8x nearest-neighbour, read by zbar.
std::string decode(const Image& render, const Image& target) {
  double lit = 0;
  size_t n = 0;
  const float tmax = target.maxValue();
  for (size_t i = 0; i < render.pixels.size(); ++i)
    if (target.pixels[i] > 0.5f * tmax) lit += render.pixels[i], ++n;
  const double threshold = 0.5 * lit / double(std::max<size_t>(n, 1));
  const int scale = 8, border = 8 * scale, w = render.width * scale + 2 * border,
            h = render.height * scale + 2 * border;
  std::vector<uint8_t> grey(size_t(w) * h, 255);  // white paper, black modules
  for (int y = 0; y < render.height * scale; ++y)
    for (int x = 0; x < render.width * scale; ++x)
      if (render.at(x / scale, y / scale) > threshold)
        grey[size_t(y + border) * w + x + border] = 0;
  zbar::ImageScanner scanner;
  scanner.set_config(zbar::ZBAR_NONE, zbar::ZBAR_CFG_ENABLE, 0);
  scanner.set_config(zbar::ZBAR_QRCODE, zbar::ZBAR_CFG_ENABLE, 1);
  zbar::Image image(unsigned(w), unsigned(h), "Y800", grey.data(), grey.size());
  if (scanner.scan(image) <= 0) return "";
  return image.symbol_begin()->get_data();
}

/// Designs the QR example at cells x cells (no STEP, no milling study: neither is read here).
void expectBothCodesDecode(int cells) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example qr -o " + dir.file("ex")), 0);
  nlohmann::json scene = testing::readJsonFile(dir.file("ex/scene.json"));
  scene["object"]["cells"] = {cells, cells};
  std::ofstream(dir.file("ex/qr.json")) << scene.dump(2);
  std::string out;
  ASSERT_EQ(runCommand(causticaBinary() + " design " + dir.file("ex/qr.json") + " -o " +
                           dir.file("o") + " --step off --milling off",
                       &out),
            0)
      << out;
  const nlohmann::json m = testing::readJsonFile(dir.file("o/metrics.json"));
  for (const auto& [name, text] : {std::pair{"qr_caustica", "caustica"}, {"qr_2026", "2026"}}) {
    const Image render = loadLuminance(dir.file(std::string("o/stl/") + name + "_render.exr"));
    const Image target = loadLuminance(dir.file(std::string("o/targets/") + name + "_target.png"));
    // The target decodes (the test's own reading is sound), then the caustic does.
    EXPECT_EQ(decode(target, target), text) << name;
    EXPECT_EQ(decode(render, target), text) << name << "\n" << out;
  }
  for (const auto& p : m["stages"].back()["patterns"])
    EXPECT_LE(p["noise_floor"].get<double>(), 0.25 * p["rel_l2"].get<double>()) << p.dump();
}

TEST(Qr, BothCodesDecodeFromTheConvergedStlAt128Cells) { expectBothCodesDecode(128); }

TEST(Qr, BothCodesDecodeFromTheConvergedStlAt256Cells) { expectBothCodesDecode(256); }

}  // namespace
}  // namespace caustica
