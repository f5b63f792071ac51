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
  std::string log;
  ASSERT_EQ(
      runCommand(causticaBinary() + " design " + dir.file("s/mask.json") + " -o " + dir.file("out"),
                 &log),
      0)
      << log;
  const TriMesh stl = readMesh(dir.file("out/object.stl"));
  const MeshCheck c = checkMesh(stl);
  EXPECT_TRUE(c.validSolid()) << c.problem();
  EXPECT_EQ(c.components, 1u);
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

}  // namespace
}  // namespace caustica
