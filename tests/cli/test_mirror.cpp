// Mirror caustics end to end through the caustica binary: the bundled mirror example reaches
// its goal, two patterns at two distances work as they do in refraction, the design is the
// same for any thread count, and the report names the face to polish.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "geometry/validate.h"
#include "meshio/mesh_io.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

nlohmann::json readJson(const std::string& path) { return testing::readJsonFile(path); }

std::string readText(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

double stlRelL2(const nlohmann::json& m, size_t pattern) {
  EXPECT_EQ(m["stages"][3]["name"], "stl");
  return m["stages"][3]["patterns"][pattern]["rel_l2"].get<double>();
}

// The goal: one star at 250 mm, 64^2 cells, converged stl rel_l2 at most 0.15.
TEST(Mirror, ExampleReachesItsGoalAndNamesTheMirrorFace) {
  TempDir dir;
  const auto m = testing::designExample("mirror", dir.path());
  ASSERT_FALSE(m.empty());
  EXPECT_EQ(m["scene"]["object"]["mode"], "mirror");
  EXPECT_LT(stlRelL2(m, 0), 0.15);
  // Its light meets the facets aslant (0.3 off the axis), so a facet tilted towards it catches
  // more: with that in the solver (Illumination::catchAt) the star reads 0.0099, 0.0131
  // without; the model, which has it too, reads 0.0085 (0.0104 without, 25% from the trace).
  EXPECT_LT(stlRelL2(m, 0), 0.012);
  const double model = m["stages"][0]["patterns"][0]["rel_l2"].get<double>();
  const double noise = m["stages"][3]["patterns"][0]["noise_floor"].get<double>();
  EXPECT_LT(std::sqrt(std::pow(stlRelL2(m, 0), 2) - noise * noise), 1.2 * model);
  // 4096 rays a cell, the most the design raises to, leave a noise floor of 0.0036 against
  // an error of 0.0139 (0.0216 before solver.coarse_weight 16): 0.3 of it, not 0.2.
  EXPECT_LE(m["stages"][3]["patterns"][0]["noise_floor"].get<double>(), 0.3 * stlRelL2(m, 0));
  const MeshCheck c = checkMesh(readMesh(dir.file("out/object.stl")));
  EXPECT_TRUE(c.validSolid()) << c.problem();
  EXPECT_NE(readText(dir.file("out/report.html")).find("is the mirror. Polish"), std::string::npos);
}

// The default scene's ring at 150 mm and star at 300 mm, as a mirror lit 17 degrees off the
// axis: each screen where its reflection lands.
TEST(Mirror, TwoPatternsAtTwoDistancesAndTheSameMeshForAnyThreadCount) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example default -o " + dir.file("s")), 0);
  auto scene = readJson(dir.file("s/scene.json"));
  scene["object"]["mode"] = "mirror";
  scene["object"]["cells"] = {48, 48};
  scene["light"] = {{"direction", {0.3, 0, -1}}};
  for (auto& p : scene["patterns"]) p["center"] = {0.3 * p["distance"].get<double>(), 0};
  std::ofstream(dir.file("s/mirror.json")) << scene.dump(2);
  for (int t : {1, 2}) {
    std::string log;
    ASSERT_EQ(runCommand(causticaBinary() + " design " + dir.file("s/mirror.json") + " -o " +
                             dir.file("o" + std::to_string(t)) + " --threads " + std::to_string(t),
                         &log),
              0)
        << log;
  }
  const auto m = readJson(dir.file("o1/metrics.json"));
  EXPECT_LT(stlRelL2(m, 0), 0.2);
  EXPECT_LT(stlRelL2(m, 1), 0.2);
  const std::string a = readText(dir.file("o1/object.stl")),
                    b = readText(dir.file("o2/object.stl"));
  EXPECT_FALSE(a.empty());
  EXPECT_EQ(a, b);
}

}  // namespace
}  // namespace caustica
