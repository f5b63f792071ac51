// Metrics with known values.
#include <gtest/gtest.h>

#include <cmath>

#include "metrics/metrics.h"

namespace caustica {
namespace {

TEST(Metrics, IdenticalImagesArePerfect) {
  Image t(16, 16);
  for (int i = 0; i < 256; ++i) t.pixels[i] = float(i % 7);
  Image e = t;
  for (float& v : e.pixels) v *= 3.f;  // brightness does not matter: both are normalised
  const PatternMetrics m = compareImages(e, t, e.sum() * 2);
  EXPECT_NEAR(m.rel_l2, 0.0, 1e-6);
  EXPECT_NEAR(m.ssim, 1.0, 1e-6);
  EXPECT_NEAR(m.rmse, 0.0, 1e-6);
  EXPECT_DOUBLE_EQ(m.psnr, 100.0);
  EXPECT_NEAR(m.efficiency, 0.5, 1e-9);
}

TEST(Metrics, RelL2OfKnownDifference) {
  // T = [1, 1], E = [2, 0]: normalised T = [.5, .5], E = [1, 0]; ||E - T|| / ||T|| = 1.
  Image t(2, 1, 1.f), e(2, 1, 0.f);
  e.pixels[0] = 2.f;
  EXPECT_NEAR(compareImages(e, t, 2).rel_l2, 1.0, 1e-12);
  EXPECT_NEAR(compareImages(e, t, 2).rmse, 1.0, 1e-6);  // display scale: [2, 0] vs [1, 1]
}

TEST(Metrics, SsimFallsWithNoise) {
  Image t(32, 32);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) t.at(x, y) = (x / 8 + y / 8) % 2 ? 1.f : 0.f;
  Image a = t, b = t;
  for (int i = 0; i < 1024; ++i) {
    a.pixels[i] += 0.05f * float((i * 7919) % 13) / 13.f;
    b.pixels[i] += 0.4f * float((i * 7919) % 13) / 13.f;
  }
  const double sa = ssim(a, t), sb = ssim(b, t);
  EXPECT_LT(sa, 1.0);
  EXPECT_LT(sb, sa);
}

TEST(Metrics, BlackRenderHasRelL2One) {
  Image t(4, 4, 1.f), e(4, 4, 0.f);
  const PatternMetrics m = compareImages(e, t, 1);
  EXPECT_NEAR(m.rel_l2, 1.0, 1e-12);
  EXPECT_TRUE(std::isfinite(m.ssim));
  EXPECT_EQ(m.efficiency, 0.0);
}

// Leak: the share of the render's light where the target is under 2% of its max; dark_to_lit
// the mean there over the mean where it is lit.
TEST(Metrics, LeakIntoDarkPixels) {
  Image t(4, 1, 0.f), e(4, 1, 0.f);
  t.pixels = {1, 1, 0.01f, 0};  // the last two are dark (under 0.02)
  e.pixels = {3, 3, 1, 1};
  const PatternMetrics m = compareImages(e, t, 8);
  EXPECT_NEAR(m.leak, 2.0 / 8.0, 1e-12);
  EXPECT_NEAR(m.dark_to_lit, (2.0 / 2) / (6.0 / 2), 1e-12);
  const PatternMetrics perfect = compareImages(t, t, 2);
  EXPECT_NEAR(perfect.leak, 0.01 / 2.01, 1e-7);  // the 0.01 pixel is dark but lit a little
  const Image all_lit(4, 1, 1.f);
  EXPECT_EQ(compareImages(all_lit, all_lit, 4).leak, 0.0);
  EXPECT_EQ(compareImages(all_lit, all_lit, 4).dark_to_lit, 0.0);
}

// The noise floor of two halves: identical halves have none; halves that differ by a known
// pattern give half the norm of their normalised difference.
TEST(Metrics, NoiseFloorOfKnownHalves) {
  Image t(2, 1, 1.f), render(2, 1, 0.f), half(2, 1, 0.f);
  render.pixels = {2, 2};
  half.pixels = {1, 1};
  EXPECT_NEAR(noiseFloor(render, half, t), 0.0, 1e-12);
  // A = [2, 0] -> [1, 0], B = [0, 2] -> [0, 1]: ||A - B|| = sqrt 2, ||T|| = sqrt(0.5): 1.
  render.pixels = {2, 2};
  half.pixels = {0, 2};
  EXPECT_NEAR(noiseFloor(render, half, t), 0.5 * std::sqrt(2.0) / std::sqrt(0.5), 1e-12);
  half.pixels = {0, 0};  // an empty half: no estimate
  EXPECT_TRUE(std::isnan(noiseFloor(render, half, t)));
}

}  // namespace
}  // namespace caustica
