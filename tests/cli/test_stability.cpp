// Numerical stability, end to end through the CLI with both solvers: facets near the critical
// angle and grazing light, receivers 1 mm and 10 m away, a 1 m object and 0.05 mm cells (in
// float32), isolated bright pixels, targets dark over most of their area, and patterns the light
// cannot reach. Each gives a valid mesh with finite metrics, or a clear message and no mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_util.h"

namespace caustica {
namespace {

using nlohmann::json;
using testing::TempDir;

struct Case {
  std::string name;
  double width, thickness, max_tilt;
  int cells;
  std::vector<double> light;  // direction
  struct Pat {
    double distance, size, cx, cy;
    Image image;  // empty: uniform
  };
  std::vector<Pat> patterns;
  double height = 0;  // mm; 0: width (a square object)
  int cells_y = 0;    // 0: cells
};

// Test logs name the case instead of dumping its bytes.
void PrintTo(const Case& c, std::ostream* os) { *os << c.name; }

Image dots(int n, int every) {
  Image img(n, n, 0.f);
  for (int r = every / 2; r < n; r += every)
    for (int c = every / 2; c < n; c += every) img.at(c, r) = 1.f;
  return img;
}

Image mostlyDark(int n) {
  Image img(n, n, 0.f);
  img.at(n / 3, n / 2) = 1.f;
  img.at(n / 3 + 1, n / 2) = 1.f;
  return img;
}

/// Writes the case's scene (solver `solver`) into dir; returns its path.
std::string writeCase(const Case& c, const std::string& dir, const std::string& solver) {
  std::filesystem::create_directories(dir);
  json j;
  j["object"] = {{"width", c.width},
                 {"height", c.height > 0 ? c.height : c.width},
                 {"cells", {c.cells, c.cells_y > 0 ? c.cells_y : c.cells}},
                 {"thickness", c.thickness},
                 {"min_thickness", 0.1 * c.thickness},
                 {"max_tilt_deg", c.max_tilt}};
  j["light"] = {{"direction", c.light}};
  j["patterns"] = json::array();
  for (size_t k = 0; k < c.patterns.size(); ++k) {
    const auto& p = c.patterns[k];
    const std::string img = "p" + std::to_string(k) + ".png";
    Image image = p.image.width > 0 ? p.image : Image(16, 16, 1.f);
    writeGreyPng(dir + "/" + img, image);
    j["patterns"].push_back({{"name", "p" + std::to_string(k)},
                             {"image", img},
                             {"distance", p.distance},
                             {"size", {p.size, p.size}},
                             {"center", {p.cx, p.cy}}});
  }
  j["trace"] = {{"rays_per_cell", 4}};
  j["solver"] = {{"name", solver}};
  std::ofstream(dir + "/scene.json") << j.dump(2);
  return dir + "/scene.json";
}

class Stability : public ::testing::TestWithParam<std::tuple<Case, std::string>> {};

TEST_P(Stability, ValidMeshAndFiniteMetrics) {
  const auto& [c, solver] = GetParam();
  TempDir dir;
  const std::string scene = writeCase(c, dir.file("scene"), solver);
  std::string log;
  const int rc = testing::runCommand(
      testing::causticaBinary() + " design " + scene + " -o " + dir.file("out"), &log);
  if (rc == 2) {
    // Refused: the message names the pattern, and nothing was written.
    EXPECT_NE(log.find("error: "), std::string::npos) << log;
    EXPECT_NE(log.find("'p0'"), std::string::npos) << log;
    EXPECT_FALSE(std::filesystem::exists(dir.file("out/object.stl")));
    return;
  }
  ASSERT_EQ(rc, 0) << log;
  json m;
  std::ifstream(dir.file("out/metrics.json")) >> m;
  const json& mesh = m["mesh"];
  EXPECT_TRUE(mesh["closed"].get<bool>() && mesh["manifold"].get<bool>() &&
              mesh["outward"].get<bool>() && mesh["self_intersections"] == 0 &&
              mesh["degenerate_faces"] == 0 && mesh["components"] == 1)
      << mesh.dump();
  for (const json& s : m["stages"])
    for (const json& p : s["patterns"])
      for (const char* key : {"rel_l2", "ssim", "efficiency", "rmse"})
        EXPECT_TRUE(p[key].is_number() && std::isfinite(p[key].get<double>()))
            << s["name"] << " " << key << " " << p[key];
  EXPECT_LE(m["geometry"]["max_tilt_deg"].get<double>(), c.max_tilt + 1e-6);
  // The surface accuracy: finite sensitivities, and a form-error study (every case is at most
  // 64 x 64 cells) whose rows stay within the largest error it tries, even where a tilted
  // sheet would reach a near receiver.
  // The milling study (run unasked on every case, whose cells it can resolve a tool on): a
  // finite answer for every tool it traced.
  if (m.contains("milling_study") && m["milling_study"].contains("rows"))
    for (const json& row : m["milling_study"]["rows"])
      EXPECT_TRUE(std::isfinite(row["increase"].get<double>())) << row.dump();
  const json& acc = m["surface_accuracy"];
  for (const json& p : acc["patterns"])
    EXPECT_TRUE(std::isfinite(p["beam_shift_px_per_um"].get<double>())) << acc.dump();
  const json& st = acc["form_error_study"];
  if (st.contains("rows")) {
    for (const json& row : st["rows"])
      EXPECT_LE(row["sigma_nm"].get<double>(), st["largest_tried_nm"].get<double>() * (1 + 1e-12))
          << st.dump();
  }
  std::string check;
  EXPECT_EQ(testing::runCommand(testing::causticaBinary() + " check " + dir.file("out/object.stl"),
                                &check),
            0)
      << check;
}

const std::vector<Case> kCases = {
    // Facets near the critical angle (PMMA: 42.2 degrees) throwing light far to the side.
    {"near_critical", 20, 6, 41.5, 12, {0, 0, 1}, {{60, 20, 40, 0, {}}}},
    // Grazing light: 55 degrees off the axis inside the air.
    {"grazing_light", 20, 6, 30, 12, {1.43, 0, 1}, {{100, 30, 143, 0, {}}}},
    {"receiver_1mm", 20, 6, 30, 12, {0, 0, 1}, {{1, 20, 0, 0, dots(16, 4)}}},
    {"receiver_10m", 20, 6, 30, 12, {0, 0, 1}, {{10000, 400, 0, 0, dots(16, 4)}}},
    {"object_1m", 1000, 30, 30, 16, {0, 0, 1}, {{3000, 1000, 0, 0, dots(16, 4)}}},
    {"cells_0.05mm", 0.8, 0.5, 30, 16, {0, 0, 1}, {{5, 0.8, 0, 0, dots(16, 4)}}},
    {"isolated_bright_pixels",
     20,
     6,
     30,
     16,
     {0, 0, 1},
     {{150, 20, 0, 0, dots(16, 7)}, {300, 20, 0, 0, {}}}},
    {"mostly_dark", 20, 6, 30, 16, {0, 0, 1}, {{150, 20, 0, 0, mostlyDark(16)}}},
    // Half of the rectangle lies beyond the reach of a 10 degree facet: a warning, not an error.
    {"partly_unreachable", 20, 6, 10, 12, {0, 0, 1}, {{100, 40, 20, 0, {}}}},
    // Cells twice as wide as they are tall (20 x 10 mm in 12 x 12 cells): the milling study
    // sampled both axes at the shorter side's pitch and failed an internal check.
    {"non_square_cells", 20, 6, 30, 12, {0, 0, 1}, {{150, 20, 0, 0, {}}}, 10, 12},
    // Cells five times as long as they are wide (30 x 10 mm in 9 x 15 cells): split finely
    // enough for a small ball along their long side, the short side's sub-facets were too
    // narrow for the solid's builder in float32.
    {"elongated_cells", 30, 6, 30, 9, {0, 0, 1}, {{150, 30, 0, 0, {}}}, 10, 15},
    // A rectangular grid of square cells, 16 x 8.
    {"rectangular_grid", 20, 6, 30, 16, {0, 0, 1}, {{150, 20, 0, 0, {}}}, 10, 8},
};

std::string caseName(const ::testing::TestParamInfo<std::tuple<Case, std::string>>& info) {
  std::string n = std::get<0>(info.param).name + "_" + std::get<1>(info.param);
  for (char& ch : n)
    if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
  return n;
}

INSTANTIATE_TEST_SUITE_P(HardCases, Stability,
                         ::testing::Combine(::testing::ValuesIn(kCases),
                                            ::testing::Values("joint-pmf", "lbfgs")),
                         caseName);

TEST(StabilityMessages, UnreachablePatternIsAClearErrorNamingIt) {
  for (const std::string solver : {"joint-pmf", "lbfgs"}) {
    TempDir dir;
    const Case c{
        "unreachable", 20, 6, 5, 12, {0, 0, 1}, {{100, 20, 0, 0, {}}, {100, 20, 300, 0, {}}}};
    const std::string scene = writeCase(c, dir.file("scene"), solver);
    std::string log;
    EXPECT_EQ(testing::runCommand(
                  testing::causticaBinary() + " design " + scene + " -o " + dir.file("out"), &log),
              2);
    EXPECT_NE(log.find("patterns[1] ('p1'): no facet tilted at most object.max_tilt_deg"),
              std::string::npos)
        << log;
    EXPECT_FALSE(std::filesystem::exists(dir.file("out/object.stl")));
  }
}

// A screen closer than the front rises: the error names the pattern's distance and the
// distance to use, and nothing is written (the tracer refused it naming no field).
TEST(StabilityMessages, AScreenInsideTheObjectIsAClearErrorNamingItsDistance) {
  TempDir dir;
  const Case c{"inside", 20, 6, 30, 12, {0, 0, 1}, {{0.01, 20, 0, 0, dots(16, 4)}}};
  const std::string scene = writeCase(c, dir.file("scene"), "lbfgs");
  std::string log;
  EXPECT_EQ(testing::runCommand(
                testing::causticaBinary() + " design " + scene + " -o " + dir.file("out"), &log),
            2);
  EXPECT_NE(log.find("patterns[0] ('p0').distance: its screen at z = "), std::string::npos) << log;
  EXPECT_NE(log.find("lies inside the object"), std::string::npos) << log;
  EXPECT_NE(log.find("use more than"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(dir.file("out/object.stl")));
}

TEST(StabilityMessages, PartlyUnreachablePatternIsAWarningInMetrics) {
  TempDir dir;
  const Case c{"partly", 20, 6, 10, 12, {0, 0, 1}, {{100, 40, 20, 0, {}}}};
  const std::string scene = writeCase(c, dir.file("scene"), "lbfgs");
  std::string log;
  ASSERT_EQ(testing::runCommand(
                testing::causticaBinary() + " design " + scene + " -o " + dir.file("out"), &log),
            0)
      << log;
  EXPECT_NE(log.find("warning: patterns[0] ('p0'): only"), std::string::npos) << log;
  json m;
  std::ifstream(dir.file("out/metrics.json")) >> m;
  ASSERT_EQ(m["warnings"].size(), 1u);
}

}  // namespace
}  // namespace caustica
