// What two patterns thrown by the same cells demand of each other (solver/pattern_pairs.h):
// the spreads of known apertures and images, a lens that meets the bound with equality, and
// traced light from random facets that always obeys it.
#include <gtest/gtest.h>

#include <cmath>

#include "core/rng.h"
#include "geometry/facets.h"
#include "image/targets.h"
#include "pipeline/outputs.h"
#include "scene/illumination.h"
#include "solver/pattern_pairs.h"
#include "solver/registry.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::TempDir;

/// A scene of `w` x `h` mm and `n` x `n` cells with uniform patterns at `d_near` and `d_far`
/// over `size` mm squares, each seen at `res` pixels.
Scene twoScreens(const TempDir& dir, double w, double h, int n, double d_near, double d_far,
                 double size, int res) {
  const std::string path =
      testing::writeTestScene(dir.path(), w, h, n, n, 6,
                              {{"near", d_near, size, size, {}}, {"far", d_far, size, size, {}}});
  Scene scene = loadScene(path, solverCatalog());
  for (PatternSpec& p : scene.patterns) p.res_x = p.res_y = res;
  return scene;
}

std::vector<Illumination> lightsOf(const Scene& scene) {
  std::vector<Illumination> out;
  for (const Light& l : scene.lights) out.push_back(illuminate(scene.object, l));
  return out;
}

TEST(PatternPairs, SpreadsOfARectangleAnEllipseAndUniformImages) {
  TempDir dir;
  Scene scene = twoScreens(dir, 40, 30, 16, 100, 250, 20, 16);
  const std::vector<Target> targets = loadTargets(scene);
  std::vector<PatternPair> pairs = patternPairs(scene, lightsOf(scene), targets);
  ASSERT_EQ(pairs.size(), 1u);
  const PatternPair& p = pairs[0];
  EXPECT_EQ(p.near, 0u);
  EXPECT_EQ(p.far, 1u);
  EXPECT_DOUBLE_EQ(p.lambda, 0.4);
  // A uniform rectangle a x b about its centre: sqrt((a^2 + b^2) / 12).
  EXPECT_NEAR(p.object_mm, std::sqrt((40.0 * 40 + 30 * 30) / 12), 1e-9);
  EXPECT_NEAR(p.near_mm, std::sqrt(2 * 20.0 * 20 / 12), 1e-6);
  EXPECT_NEAR(p.far_mm, p.near_mm, 1e-9);
  EXPECT_NEAR(p.near_max_mm, 0.6 * p.object_mm + 0.4 * p.far_mm, 1e-9);
  EXPECT_NEAR(p.near_min_mm, 0.6 * p.object_mm - 0.4 * p.far_mm, 1e-9);
  EXPECT_NEAR(p.centroid_offset_mm, 0, 1e-9);
  EXPECT_EQ(p.shortfall(), 0);  // 8.16 mm within [6.39, 11.93]
  EXPECT_TRUE(pairWarning(scene, p).empty());

  // The inscribed ellipse (semi-axes 20 and 15): sqrt((a^2 + b^2) / 4) = 12.5 mm, sampled.
  scene.object.outline.kind = Outline::Kind::Circle;
  pairs = patternPairs(scene, lightsOf(scene), targets);
  EXPECT_NEAR(pairs[0].object_mm, 12.5, 0.02);
}

TEST(PatternPairs, ATooSmallObjectCannotSpreadTheNearImageAndSaysSo) {
  TempDir dir;
  // A 10 mm object, a 40 mm image at 100 mm and a 10 mm one at 200 mm: the near image can
  // spread at most 0.5 * 4.08 + 0.5 * 4.08 mm, its own spread is 16.3 mm.
  const Scene scene = [&] {
    const std::string path = testing::writeTestScene(
        dir.path(), 10, 10, 8, 8, 6, {{"wide", 100, 40, 40, {}}, {"small", 200, 10, 10, {}}});
    return loadScene(path, solverCatalog());
  }();
  const std::vector<PatternPair> pairs = patternPairs(scene, lightsOf(scene), loadTargets(scene));
  ASSERT_EQ(pairs.size(), 1u);
  const PatternPair& p = pairs[0];
  EXPECT_NEAR(p.near_max_mm, std::sqrt(200.0 / 12), 1e-6);
  EXPECT_NEAR(p.shortfall(), 1 - p.near_max_mm / p.near_mm, 1e-12);
  EXPECT_NEAR(p.objectNeededMinMm(), 2 * p.near_mm - p.far_mm, 1e-9);
  const std::string w = pairWarning(scene, p);
  EXPECT_NE(w.find("patterns[0] ('wide') and patterns[1] ('small') cannot both be thrown"),
            std::string::npos)
      << w;
  EXPECT_NE(w.find("75% smaller"), std::string::npos) << w;
}

/// Traces the open facet sheet of per-cell directions (u, v) = slopes and returns its images as
/// targets on the same receivers (what the light did).
std::vector<Target> tracedImages(const Scene& scene, const std::vector<Target>& screens,
                                 const std::vector<Vec2>& slopes) {
  const Illumination light = illuminate(scene.object, scene.designLight());
  std::vector<Vec3> dirs;
  for (const Vec2& t : slopes) dirs.push_back(normalize(Vec3{t.x, t.y, 1}));
  const FacetField f = facetsFromDirections(scene.object, light, dirs, scene.referenceZ());
  const StageResult s = traceStage("traced", facetSheet(f), scene, screens, {true});
  std::vector<Target> out = screens;
  for (size_t k = 0; k < out.size(); ++k) {
    out[k].pmf = s.renders[k];
    normalizeToUnitSum(out[k].pmf);
  }
  return out;
}

std::vector<Vec2> cellCentres(const ObjectSpec& o) {
  std::vector<Vec2> c;
  for (int j = 0; j < o.ny; ++j)
    for (int i = 0; i < o.nx; ++i)
      c.push_back({-0.5 * o.width + (i + 0.5) * o.cellWidth(),
                   -0.5 * o.height + (j + 0.5) * o.cellHeight()});
  return c;
}

TEST(PatternPairs, ALensMeetsTheBoundWithEquality) {
  TempDir dir;
  // Slopes -k x: every landing a scaled copy of its exit point, (1 - 100 k) and (1 - 200 k),
  // so the near spread is the bound's upper end (up to the cells' own width).
  const Scene scene = twoScreens(dir, 30, 30, 32, 100, 200, 40, 160);
  const std::vector<Target> screens = loadTargets(scene);
  std::vector<Vec2> slopes;
  for (const Vec2& c : cellCentres(scene.object)) slopes.push_back({-0.003 * c.x, -0.003 * c.y});
  const std::vector<PatternPair> pairs =
      patternPairs(scene, lightsOf(scene), tracedImages(scene, screens, slopes));
  ASSERT_EQ(pairs.size(), 1u);
  const PatternPair& p = pairs[0];
  EXPECT_NEAR(p.near_mm, 0.7 * p.object_mm, 0.01 * p.near_mm);
  EXPECT_NEAR(p.far_mm, 0.4 * p.object_mm, 0.01 * p.far_mm);
  EXPECT_NEAR(p.near_mm, p.near_max_mm, 0.005 * p.near_mm);
  EXPECT_LT(p.centroid_offset_mm, 0.01);
}

TEST(PatternPairs, TracedLightFromRandomFacetsObeysTheBound) {
  TempDir dir;
  Scene scene = twoScreens(dir, 24, 24, 16, 80, 200, 110, 220);
  // Screens off the axis and not on one line from the object: a mirrored or shifted frame
  // would move the centroids apart.
  scene.patterns[0].center_x = 3;
  scene.patterns[0].center_y = -2;
  scene.patterns[1].center_x = -4;
  scene.patterns[1].center_y = 6;
  const std::vector<Target> screens = loadTargets(scene);
  const std::vector<Vec2> centres = cellCentres(scene.object);
  for (uint64_t seed = 1; seed <= 12; ++seed) {
    Rng rng(seed);
    // A drift, a lens of random power and random scatter: correlated and uncorrelated light.
    const Vec2 drift{0.0375 + 0.04 * (rng.uniform() - 0.5), -0.025 + 0.04 * (rng.uniform() - 0.5)};
    const double k = 0.012 * (rng.uniform() - 0.5), scatter = 0.06 * rng.uniform();
    std::vector<Vec2> slopes;
    for (const Vec2& c : centres)
      slopes.push_back({drift.x + k * c.x + scatter * (rng.uniform() - 0.5),
                        drift.y + k * c.y + scatter * (rng.uniform() - 0.5)});
    const std::vector<PatternPair> pairs =
        patternPairs(scene, lightsOf(scene), tracedImages(scene, screens, slopes));
    ASSERT_EQ(pairs.size(), 1u);
    const PatternPair& p = pairs[0];
    // The pixels (0.5 mm) and the facets' exit heights blur the moments by a few 0.1%.
    EXPECT_LE(p.near_mm, p.near_max_mm * 1.005) << "seed " << seed;
    EXPECT_GE(p.near_mm, p.near_min_mm * 0.995) << "seed " << seed;
    EXPECT_LT(p.centroid_offset_mm, 0.01 + 0.01 * p.near_mm) << "seed " << seed;
  }
}

}  // namespace
}  // namespace caustica
