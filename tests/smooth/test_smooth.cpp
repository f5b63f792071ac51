// Smoothing: the OpenSubdiv limit-surface solid is valid for every amount, its facets stay
// planar away from their edges, and design keeps the strongest amount within the fidelity
// tolerance.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "core/rng.h"
#include "geometry/validate.h"
#include "smooth/smooth.h"
#include "test_util.h"

namespace caustica {
namespace {

TEST(Smooth, LimitSurfaceSolidIsValidForEveryAmount) {
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    FacetField f;
    f.nx = 3 + int(seed);
    f.ny = 2 + int(seed % 3);
    f.width = 12;
    f.height = 9;
    Rng rng(seed);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0.push_back(4 + rng.uniform());
      f.a.push_back(0.5 * rng.uniform() - 0.25);
      f.b.push_back(0.5 * rng.uniform() - 0.25);
    }
    for (double amount : {0.0, 0.5, 1.0}) {
      SmoothOptions so;
      so.amount = amount;
      TriMesh m = smoothSolid(f, so);
      roundToFloat(m);
      weldExact(m);
      const MeshCheck c = checkMesh(m);
      EXPECT_TRUE(c.validSolid()) << "seed " << seed << " amount " << amount << ": " << c.problem();
      EXPECT_GT(smoothMaxSlopeDeg(m), 0.0);
    }
  }
  // A wider blend, gentler ramps: the steepest slope does not grow with the amount on a stepped
  // field.
  FacetField steps;
  steps.nx = 6;
  steps.ny = 1;
  steps.width = 12;
  steps.height = 2;
  for (int i = 0; i < 6; ++i)
    steps.z0.push_back(3 + 0.4 * (i % 2)), steps.a.push_back(0), steps.b.push_back(0);
  SmoothOptions sharp, smooth;
  sharp.amount = 0;
  smooth.amount = 1;
  EXPECT_LE(smoothMaxSlopeDeg(smoothSolid(steps, smooth)),
            smoothMaxSlopeDeg(smoothSolid(steps, sharp)) + 1e-9);
}

// The blend is local: over the middle [b, 1 - b] of every cell (b = blendWidth(amount)) the
// limit surface is the facet's plane exactly (all the control points it depends on lie on it),
// and only nearer the cell edges does it leave the facet to meet the neighbours.
TEST(Smooth, FacetsStayExactlyPlanarAwayFromTheirEdges) {
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    FacetField f;
    f.nx = 5;
    f.ny = 4;
    f.width = 10;
    f.height = 8;
    Rng rng(seed);
    for (size_t c = 0; c < f.cells(); ++c) {
      f.z0.push_back(4 + rng.uniform());
      f.a.push_back(0.4 * rng.uniform() - 0.2);
      f.b.push_back(0.4 * rng.uniform() - 0.2);
    }
    for (double amount : {1.0, 0.25, 0.0625}) {
      SmoothOptions so;
      so.amount = amount;
      const double b = blendWidth(amount);
      const TriMesh m = smoothSolid(f, so);
      size_t inside = 0;
      double edge_departure = 0;
      for (const Vec3& p : m.vertices) {
        if (p.z <= 0) continue;  // the back
        const double u = (p.x + 0.5 * f.width) / f.dx(), v = (p.y + 0.5 * f.height) / f.dy();
        const int i = std::min(f.nx - 1, int(u)), j = std::min(f.ny - 1, int(v));
        const double fu = u - i, fv = v - j;
        const double off = std::abs(p.z - f.zAt(size_t(j) * f.nx + i, p.x, p.y));
        if (fu > b + 1e-9 && fu < 1 - b - 1e-9 && fv > b + 1e-9 && fv < 1 - b - 1e-9) {
          EXPECT_LT(off, 1e-9) << "seed " << seed << " amount " << amount << " at " << p.x << ", "
                               << p.y;
          ++inside;
        } else {
          edge_departure = std::max(edge_departure, off);
        }
      }
      EXPECT_GT(inside, f.cells()) << "amount " << amount;     // every cell has a planar middle
      EXPECT_GT(edge_departure, 1e-3) << "amount " << amount;  // and blends at its edges
    }
  }
}

TEST(Smooth, DesignKeepsTheStrongestSmoothingWithinTolerance) {
  testing::TempDir dir;
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " example single -o " + dir.file("s")),
            0);
  std::ifstream in(dir.file("s/scene.json"));
  auto scene = nlohmann::json::parse(in);
  scene["object"]["cells"] = {24, 24};
  scene["mesh"] = {{"smooth", true}, {"smooth_tolerance", 0.1}};
  std::ofstream(dir.file("s/smooth.json")) << scene.dump(2);
  std::string out;
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design " + dir.file("s/smooth.json") +
                                    " -o " + dir.file("o"),
                                &out),
            0)
      << out;
  std::ifstream mj(dir.file("o/metrics.json"));
  const auto m = nlohmann::json::parse(mj);
  const auto& sm = m["smoothing"];
  ASSERT_EQ(sm["table"].size(), 7u);
  double faceted = 0, faceted_ssim = 0;
  for (const auto& s : m["stages"])
    if (s["name"] == "stl")
      faceted = s["patterns"][0]["rel_l2"], faceted_ssim = s["patterns"][0]["ssim"];
  bool any = false;
  for (const auto& row : sm["table"]) {
    const bool ok = row["rel_l2"]["star"].get<double>() <= 1.1 * faceted &&
                    row["ssim"]["star"].get<double>() >= 0.9 * faceted_ssim;
    EXPECT_EQ(row["within_tolerance"].get<bool>(), ok);
    any = any || ok;
  }
  if (any) {
    // The chosen amount is the strongest within tolerance, and the smoothed stage was traced.
    double strongest = -1;
    for (const auto& row : sm["table"])
      if (row["within_tolerance"].get<bool>())
        strongest = std::max(strongest, row["amount"].get<double>());
    EXPECT_EQ(sm["chosen_amount"].get<double>(), strongest);
    EXPECT_TRUE(std::filesystem::exists(dir.file("o/object_smooth.stl")));
    EXPECT_EQ(m["stages"].back()["name"], "smoothed");
    EXPECT_LE(m["stages"].back()["patterns"][0]["rel_l2"].get<double>(),
              1.1 * faceted * 1.02);  // tracer noise
  } else {
    EXPECT_TRUE(sm["chosen_amount"].is_null());
    EXPECT_FALSE(std::filesystem::exists(dir.file("o/object_smooth.stl")));
  }
  EXPECT_TRUE(std::filesystem::exists(dir.file("o/object.stl")));  // the faceted object is kept
  EXPECT_TRUE(std::filesystem::exists(dir.file("o/smoothing.svg")));
}

TEST(Smooth, AFlatDesignIsKeptAtFullSmoothing) {
  // A uniform target over the unrefracted aperture, solved for the mode: flat facets, which
  // smoothing cannot change, so the strongest amount passes and the smoothed stage is written.
  testing::TempDir dir;
  const std::string path =
      testing::writeTestScene(dir.path(), 20, 20, 12, 12, 5, {{"flat", 100, 20, 20, {}}}, 16, 20);
  std::ifstream in(path);
  auto scene = nlohmann::json::parse(in);
  scene["solver"] = {{"name", "joint-pmf"}, {"mode", "mode"}};
  scene["mesh"] = {{"smooth", true}};
  std::ofstream(dir.file("flat.json")) << scene.dump(2);
  std::string out;
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design " + dir.file("flat.json") +
                                    " -o " + dir.file("o"),
                                &out),
            0)
      << out;
  std::ifstream mj(dir.file("o/metrics.json"));
  const auto m = nlohmann::json::parse(mj);
  EXPECT_EQ(m["smoothing"]["chosen_amount"].get<double>(), 1.0);
  EXPECT_TRUE(std::filesystem::exists(dir.file("o/object_smooth.stl")));
  EXPECT_EQ(m["stages"].back()["name"], "smoothed");
  EXPECT_TRUE(m["smoothing"]["mesh"]["closed"].get<bool>());
}

}  // namespace
}  // namespace caustica
