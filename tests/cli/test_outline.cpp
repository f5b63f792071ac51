// Shaped outlines end to end through the caustica binary: the bundled disc (the default ring
// and star from a round object) keeps every vertex within its circle, its side follows the
// circle, its patterns reach their goal, its heightmap carries the outline's mask, and admesh
// reads it without a repair.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "examples/examples.h"
#include "geometry/validate.h"
#include "meshio/mesh_io.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

/// `caustica design` on dir's `scene` (with `options`) into dir/out; its STL into `stl`, checked
/// by CGAL as one valid closed solid. False (with the failures said) when it is not.
bool designOneValidSolid(const TempDir& dir, const std::string& scene, const std::string& options,
                         TriMesh& stl) {
  std::string log;
  const int rc = runCommand(
      causticaBinary() + " design " + dir.file(scene) + " -o " + dir.file("out") + options, &log);
  EXPECT_EQ(rc, 0) << log;
  if (rc != 0) return false;
  stl = readMesh(dir.file("out/object.stl"));
  const MeshCheck c = checkMesh(stl);
  EXPECT_TRUE(c.validSolid()) << c.problem();
  EXPECT_EQ(c.components, 1u);
  return c.validSolid() && c.components == 1;
}

TEST(Outline, DiscExampleStaysInItsCircleAndReachesItsGoal) {
  TempDir dir;
  const auto m = testing::designExample("disc", dir.path());
  ASSERT_FALSE(m.empty());
  const TriMesh stl = readMesh(dir.file("out/object.stl"));
  const MeshCheck c = checkMesh(stl);
  EXPECT_TRUE(c.validSolid()) << c.problem();
  double worst = 0, widest = 0;
  for (const Vec3& v : stl.vertices) {
    worst = std::max(worst, std::hypot(v.x, v.y) - 20.0);
    widest = std::max(widest, std::hypot(v.x, v.y));
  }
  EXPECT_LT(worst, 0.01);    // within the circle (+0.01 mm)
  EXPECT_GT(widest, 19.99);  // and reaching it: the side follows the circle
  // The disc's volume: pi r^2 times the mean height (6 mm, lifted where min_thickness asks).
  EXPECT_GT(c.volume_mm3, M_PI * 400 * 6 * 0.99);
  EXPECT_LT(c.volume_mm3, M_PI * 400 * 6 * 1.05);
  EXPECT_EQ(m["scene"]["object"]["outline"]["type"], "circle");
  for (size_t k = 0; k < 2; ++k)
    EXPECT_LT(m["stages"][3]["patterns"][k]["rel_l2"].get<double>(), 0.2) << k;
  EXPECT_TRUE(std::filesystem::exists(dir.file("out/heightmap_mask.png")));
  // The ring needs the object's light to spread 15.6 mm, the disc spreads 14.1: a little short
  // (solver/pattern_pairs.h), said in a warning, and the goal is met all the same.
  ASSERT_EQ(m["pattern_pairs"].size(), 1u);
  EXPECT_NEAR(m["pattern_pairs"][0]["object_spread_mm"].get<double>(), 20 / std::sqrt(2.0), 0.02);
  EXPECT_NEAR(m["pattern_pairs"][0]["shortfall"].get<double>(), 0.058, 0.005);

  // An independent reader of STL (admesh, .ci/debian-packages) finds nothing to repair.
  std::string report;
  ASSERT_EQ(runCommand("admesh " + dir.file("out/object.stl"), &report), 0)
      << "admesh (installed by .ci/debian-packages) failed:\n"
      << report;
  for (const char* clean : {"Degenerate facets     :     0", "Edges fixed           :     0",
                            "Facets removed        :     0", "Facets added          :     0",
                            "Backwards edges       :     0", "Normals fixed         :     0",
                            "Number of parts       :     1"})
    EXPECT_NE(report.find(clean), std::string::npos) << clean << " in\n" << report;
}

// The disc example at 256^2 cells: CGAL's cut to the circle left needles shorter than float32
// resolves, and rounding them failed the solid's check on every outline offset tried (an
// internal error, nothing written). Now one closed, valid solid in its circle.
TEST(Outline, DiscExampleAt256CellsIsAValidSolid) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example disc -o " + dir.file("s")), 0);
  auto scene = testing::readJsonFile(dir.file("s/scene.json"));
  scene["object"]["cells"] = {256, 256};
  std::ofstream(dir.file("s/disc256.json")) << scene.dump(2);
  TriMesh stl;
  ASSERT_TRUE(designOneValidSolid(dir, "s/disc256.json", " --step off --milling off", stl));
  double worst = 0;
  for (const Vec3& v : stl.vertices) worst = std::max(worst, std::hypot(v.x, v.y) - 20.0);
  EXPECT_LT(worst, 0.01);
}

// A mask outline with a hole (an annulus drawn at 64 x 64 over the 40 mm object): the solid
// is one closed piece with a hole through it, every vertex inside the traced contour or on it,
// and the star is still thrown.
TEST(Outline, MaskWithAHoleGivesOneValidSolid) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("s")), 0);
  const Image annulus = drawShape(64, [](double x, double y) {
    const double r = std::hypot(x, y);
    return r < 0.95 && r > 0.35;
  });
  writeGreyPng(dir.file("s/annulus.png"), annulus);
  auto scene = testing::readJsonFile(dir.file("s/scene.json"));
  scene["object"]["cells"] = {48, 48};
  scene["object"]["outline"] = {{"type", "mask"}, {"image", "annulus.png"}};
  std::ofstream(dir.file("s/mask.json")) << scene.dump(2);
  TriMesh stl;
  ASSERT_TRUE(designOneValidSolid(dir, "s/mask.json", "", stl));
  double inner = 1e9, outer = 0;
  for (const Vec3& v : stl.vertices) {
    inner = std::min(inner, std::hypot(v.x, v.y));
    outer = std::max(outer, std::hypot(v.x, v.y));
  }
  // The hole (radius 0.35 x 20 = 7 mm) and the outside (19 mm), to within a mask pixel.
  EXPECT_NEAR(inner, 7.0, 0.7);
  EXPECT_NEAR(outer, 19.0, 0.7);
  const auto m = testing::readJsonFile(dir.file("out/metrics.json"));
  EXPECT_EQ(m["scene"]["object"]["outline"]["type"], "mask");
  EXPECT_LT(m["stages"][3]["patterns"][0]["rel_l2"].get<double>(), 0.3);
}

/// A five-pointed star polygon of outer radius `r` mm (inner radius 0.382 r), one tip up.
nlohmann::json starPoints(double r) {
  nlohmann::json pts = nlohmann::json::array();
  for (int k = 0; k < 10; ++k) {
    const double rad = k % 2 ? 0.382 * r : r, a = M_PI / 2 + k * M_PI / 5;
    pts.push_back({rad * std::cos(a), rad * std::sin(a)});
  }
  return pts;
}

// The default ring and star from a star-shaped object. Cut from the 40 mm square the star's
// light spreads 9.8 mm where the ring (at half the star's distance) needs 15.6 mm: the pair is
// out of reach, and the design says so before it solves. A star of 36 mm outer radius spreads
// 17.7 mm: no warning, a valid solid within its outline, each pattern within rel_l2 0.2.
TEST(Outline, StarOutlineSaysWhenThePatternsAreOutOfReachAndMeetsThemWhenTheyAreNot) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example default -o " + dir.file("s")), 0);
  auto scene = testing::readJsonFile(dir.file("s/scene.json"));
  const auto design = [&](double radius, const std::string& name, std::string& log) {
    scene["object"]["width"] = scene["object"]["height"] = std::max(40.0, 2 * radius);
    scene["object"]["outline"] = {{"type", "polygon"}, {"points", starPoints(radius)}};
    std::ofstream(dir.file("s/" + name + ".json")) << scene.dump(2);
    return runCommand(causticaBinary() + " design " + dir.file("s/" + name + ".json") + " -o " +
                          dir.file(name) + " --step off --milling off",
                      &log);
  };
  std::string log;
  ASSERT_EQ(design(20, "small", log), 0) << log;
  EXPECT_NE(log.find("warning: patterns[0] ('ring') and patterns[1] ('star') cannot both be "
                     "thrown"),
            std::string::npos)
      << log;
  const auto small = testing::readJsonFile(dir.file("small/metrics.json"));
  EXPECT_NEAR(small["pattern_pairs"][0]["shortfall"].get<double>(), 0.23, 0.01);
  EXPECT_NEAR(small["pattern_pairs"][0]["object_spread_needed_mm"][0].get<double>(), 15.57, 0.05);

  ASSERT_EQ(design(36, "large", log), 0) << log;
  EXPECT_EQ(log.find("cannot both be thrown"), std::string::npos) << log;
  const auto large = testing::readJsonFile(dir.file("large/metrics.json"));
  EXPECT_EQ(large["pattern_pairs"][0]["shortfall"].get<double>(), 0);
  for (size_t k = 0; k < 2; ++k) {
    const auto& p = large["stages"][3]["patterns"][k];
    EXPECT_LT(p["rel_l2"].get<double>(), 0.2) << k;
    EXPECT_LT(p["noise_floor"].get<double>(), 0.2 * p["rel_l2"].get<double>()) << k;
  }
  const TriMesh stl = readMesh(dir.file("large/object.stl"));
  EXPECT_TRUE(checkMesh(stl).validSolid());
  double widest = 0;
  for (const Vec3& v : stl.vertices) widest = std::max(widest, std::hypot(v.x, v.y));
  EXPECT_NEAR(widest, 36.0, 0.01);  // the tips, and nothing beyond them
}

}  // namespace
}  // namespace caustica
