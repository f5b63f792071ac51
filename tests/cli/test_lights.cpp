// Real light sources end to end through the caustica binary: the bundled lamp and sun
// examples reach their goals, one object throws a different image for each of two lamps, and
// two parallel lights cannot (docs/solvers.md, "Several lights").
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

nlohmann::json readJson(const std::string& path) { return testing::readJsonFile(path); }

/// Designs `scene` into `out` and returns its metrics.json.
nlohmann::json design(const std::string& scene, const std::string& out) {
  std::string log;
  EXPECT_EQ(runCommand(causticaBinary() + " design " + scene + " -o " + out, &log), 0) << log;
  return readJson(out + "/metrics.json");
}

double stlRelL2(const nlohmann::json& m, size_t pattern) {
  return m["stages"][3]["patterns"][pattern]["rel_l2"].get<double>();
}

// The goal: a single star under a point light 300 mm behind the object, 64^2 cells,
// converged stl rel_l2 at most 0.15. The lamp's rays run outwards through the glass, so the
// sides are black (object.sides "auto"): the light that reaches them is absorbed, not totally
// reflected back into the image, and the traced solid agrees with the solver's model within
// 10% (0.040 against 0.019 with clear sides; 0.0175, and 0.0111 since solver.coarse_weight 16).
TEST(Lights, LampExampleReachesItsGoal) {
  TempDir dir;
  const auto m = testing::designExample("lamp", dir.path());
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m["scene"]["light"]["type"], "point");
  EXPECT_EQ(m["stages"][3]["name"], "stl");
  const double noise = m["stages"][3]["patterns"][0]["noise_floor"].get<double>();
  // The direct light's control variate converges the trace (121 rays a cell: noise 0.0020
  // against an error of 0.0112); the noise is taken out of the traced error (rel_l2^2 ~
  // signal^2 + noise^2) before it is compared with the model: 0.0106 against 0.0098, 8.6%
  // apart, within the fidelity issue's 10% since the solid's height merges follow the model's
  // error (mergePixelsFor; 0.0110, 13% apart, with every beam allowed 0.075 px). (With the rays
  // alone the design stopped at 4096
  // rays, where the split halves read a noise floor of 0.0040, three times the noise two seeds
  // show under a point light's stratified rays; taken out, it put the two within 10%.)
  EXPECT_LE(noise, 0.2 * stlRelL2(m, 0));
  EXPECT_LT(stlRelL2(m, 0), 0.15);
  const double model = m["stages"][0]["patterns"][0]["rel_l2"].get<double>();
  const double signal = std::sqrt(std::pow(stlRelL2(m, 0), 2) - noise * noise);
  EXPECT_LT(std::abs(signal - model), 0.10 * model);
  EXPECT_GT(m["stages"][3]["flux"]["absorbed"].get<double>(), 0.0);
  EXPECT_EQ(readJson(dir.file("out/report.json"))["sides"], "black");
  EXPECT_EQ(m["source_blur"][0]["blur_mm"].get<double>(), 0.0);  // a point: no blur
}

// A lamp over a grid of few cells: the heights' last lift re-aims the facets, which left a
// corner a nanometre under min_thickness, and the design stopped on "object.thickness: 6 mm
// is too thin ... use at least 6.000000 mm". It now designs, its thinnest corner within that
// nanometre of min_thickness.
TEST(Lights, ALampOverFewCellsKeepsItsThickness) {
  TempDir dir;
  std::string log;
  ASSERT_EQ(runCommand(causticaBinary() + " example lamp -o " + dir.file("scene"), &log), 0) << log;
  nlohmann::json scene = readJson(dir.file("scene/scene.json"));
  scene["object"]["cells"] = {2, 2};
  std::ofstream(dir.file("scene/scene.json")) << scene.dump(2);
  const nlohmann::json m = design(dir.file("scene/scene.json"), dir.file("out"));
  ASSERT_TRUE(m.contains("geometry")) << m.dump();
  EXPECT_GE(m["geometry"]["min_corner_z_mm"].get<double>(),
            scene["object"]["min_thickness"].get<double>() - 1e-6);
}

// The sun's disc: the blur at each receiver is reported, the report has its light section,
// and a finer grid than the sun resolves is warned about.
TEST(Lights, SunExampleReportsTheBlurAndWarnsWhereCellsAreTooFine) {
  TempDir dir;
  const auto m = testing::designExample("sun", dir.path());
  ASSERT_FALSE(m.empty());
  const double blur = m["source_blur"][0]["blur_mm"].get<double>();
  EXPECT_NEAR(blur, 0.53 * M_PI / 180 * 150, 1e-6);  // angular diameter x distance
  EXPECT_LT(stlRelL2(m, 0), 0.15);
  for (const auto& w : m["warnings"])
    EXPECT_EQ(w.get<std::string>().find("wider than a cell"), std::string::npos) << w;
  std::ifstream html(dir.file("out/report.html"));
  const std::string text((std::istreambuf_iterator<char>(html)), {});
  EXPECT_NE(text.find("<h2>Light</h2>"), std::string::npos);
  EXPECT_NE(text.find("source 0.53° wide"), std::string::npos);

  // Four times the cells: each is finer than the sun's image, and the design says so.
  auto scene = readJson(dir.file("scene/scene.json"));
  scene["object"]["cells"] = {96, 96};
  std::ofstream(dir.file("scene/fine.json")) << scene.dump(2);
  const auto fine = design(dir.file("scene/fine.json"), dir.file("fine"));
  bool warned = false;
  for (const auto& w : fine["warnings"])
    warned |= w.get<std::string>().find("wider than a cell's beam") != std::string::npos;
  EXPECT_TRUE(warned) << fine["warnings"].dump();
}

/// Two lights, a ring for the first and a star for the second, on one screen 200 mm away.
std::string twoLightScene(const TempDir& dir, const nlohmann::json& lights,
                          const nlohmann::json& ring_size, const nlohmann::json& star_size,
                          const nlohmann::json& star_centre) {
  std::string log;
  EXPECT_EQ(runCommand(causticaBinary() + " example default -o " + dir.file("images"), &log), 0);
  auto scene = readJson(dir.file("images/scene.json"));
  scene.erase("light");
  scene["object"]["cells"] = {32, 32};
  scene["lights"] = lights;
  scene["patterns"] = {{{"name", "ring"},
                        {"image", "ring.png"},
                        {"distance", 200},
                        {"size", ring_size},
                        {"resolution", {32, 32}},
                        {"light", lights[0]["name"]}},
                       {{"name", "star"},
                        {"image", "star.png"},
                        {"distance", 200},
                        {"size", star_size},
                        {"center", star_centre},
                        {"resolution", {32, 32}},
                        {"light", lights[1]["name"]}}};
  const std::string path = dir.file("images/two_lights.json");
  std::ofstream(path) << scene.dump(2);
  return path;
}

// A lamp near and a lamp far: every cell's beam moves by its position on the object times the
// difference of the two magnifications, as between receivers at two distances, so the two
// lamps throw two different images onto one screen.
TEST(Lights, ANearAndAFarLampThrowTwoImagesOntoOneScreen) {
  TempDir dir;
  const nlohmann::json lamps = {{{"name", "near"}, {"type", "point"}, {"position", {0, 0, -150}}},
                                {{"name", "far"}, {"type", "point"}, {"position", {0, 0, -600}}}};
  const auto m = design(twoLightScene(dir, lamps, {80, 80}, {50, 50}, {0, 0}), dir.file("out"));
  EXPECT_LT(stlRelL2(m, 0), 0.25);
  EXPECT_LT(stlRelL2(m, 1), 0.25);
  EXPECT_EQ(m["stages"][3]["flux_per_light"].size(), 2u);
}

// Two parallel lights from different directions: through thin prisms the deviation hardly
// depends on the incoming direction, so the two images are shifted copies of each other and a
// ring for one and a star for the other cannot both be made.
TEST(Lights, TwoParallelLightsCannotThrowTwoDifferentImages) {
  TempDir dir;
  const nlohmann::json suns = {{{"name", "a"}, {"direction", {0, 0, 1}}},
                               {{"name", "b"}, {"direction", {0.2, 0, 1}}}};
  const auto m = design(twoLightScene(dir, suns, {40, 40}, {40, 40}, {40, 0}), dir.file("out"));
  EXPECT_GT(stlRelL2(m, 0) + stlRelL2(m, 1), 0.6);
}

}  // namespace
}  // namespace caustica
