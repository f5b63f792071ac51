// The seed's two-step optimisation: neither step raises its cost, step 2 reconstructs a cell
// that cannot be reconstructed without it (the seed's slide 18/21 figure), and both steps give
// the same result on 1 and 2 threads.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "image/targets.h"
#include "solver/optimize.h"
#include "solver/registry.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::PatternDesc;
using testing::TempDir;
constexpr auto mask = [](int n, auto inside) { return testing::maskImage(n, inside); };
using testing::writeTestScene;

JointPmfOptions sampling(uint64_t seed = 1) {
  JointPmfOptions o;
  o.sample = true;
  o.seed = seed;
  return o;
}

/// Two crossed bars at 100 and 200 mm: the joint pmf reconstructs them badly as placed.
std::string crossedBars(const std::string& dir) {
  const int n = 24;
  const Image horizontal = mask(n, [](int, int r) { return r >= 10 && r < 14; });
  const Image vertical = mask(n, [](int c, int) { return c >= 10 && c < 14; });
  return writeTestScene(dir, 20, 20, n, n, 5,
                        {{"h", 100, 20, 20, horizontal}, {"v", 200, 20, 20, vertical}});
}

/// The seed's figure: pattern "a" (100 mm) has a dot near its top, pattern "b" (200 mm) only a
/// bar in its lower half. Every ray through the dot lands on b's upper half, which is dark, so
/// the dot cannot be reconstructed.  "a"'s bar is dim, so the dot carries much of its error.
std::string dotAndBar(const std::string& dir) {
  const int n = 24;
  auto bar = [](int, int r) { return r >= 15 && r < 19; };  // rows run towards -y: lower half
  Image a =
      mask(n, [&](int c, int r) { return bar(c, r) || (r >= 2 && r < 5 && c >= 10 && c < 13); });
  for (int r = 15; r < 19; ++r)
    for (int c = 0; c < n; ++c) a.at(c, r) = 0.25f;  // a dim bar: the bright dot matters
  const Image b = mask(n, bar);
  return writeTestScene(dir, 20, 20, n, n, 5, {{"a", 100, 20, 20, a}, {"b", 200, 20, 20, b}});
}

TEST(Placement, AnnealingNeverRaisesItsCostAndHelpsCrossedBars) {
  TempDir dir;
  const Scene scene = loadScene(crossedBars(dir.path()), solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  PlacementSpec spec;
  spec.iterations = 150;
  spec.resolution = 24;
  const PlacementResult pr = optimizePlacement(scene, targets, spec, sampling());
  EXPECT_LE(pr.coarse_cost_after, pr.coarse_cost_before);
  EXPECT_LT(pr.coarse_cost_after, 0.9 * pr.coarse_cost_before);
  for (size_t i = 1; i < pr.best_cost_trace.size(); ++i)
    EXPECT_LE(pr.best_cost_trace[i], pr.best_cost_trace[i - 1]);
  ASSERT_EQ(pr.placement.size(), 2u);
  for (const Placement& q : pr.placement) {  // within the bounds
    EXPECT_LE(std::abs(q.dx), spec.max_shift * 20 + 1e-12);
    EXPECT_LE(std::abs(q.dy), spec.max_shift * 20 + 1e-12);
    EXPECT_GE(q.scale, spec.min_scale - 1e-12);
    EXPECT_LE(q.scale, spec.max_scale + 1e-12);
  }
  EXPECT_LE(std::abs(pr.placement[0].dz), spec.max_distance_change * 100 + 1e-12);
  EXPECT_LE(std::abs(pr.placement[1].dz), spec.max_distance_change * 200 + 1e-12);
}

TEST(Placement, MovedReceiversFollowThePlacement) {
  TempDir dir;
  const Scene scene = loadScene(crossedBars(dir.path()), solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  const Scene placed = placedScene(scene, {{1, -2, 10, 1.5}, {}});
  const std::vector<Target> moved = placedTargets(targets, placed);
  EXPECT_DOUBLE_EQ(moved[0].receiver.cx, 1);
  EXPECT_DOUBLE_EQ(moved[0].receiver.cy, -2);
  EXPECT_DOUBLE_EQ(moved[0].receiver.z, targets[0].receiver.z + 10);
  EXPECT_DOUBLE_EQ(moved[0].receiver.w, 30);
  EXPECT_DOUBLE_EQ(moved[1].receiver.z, targets[1].receiver.z);
  EXPECT_EQ(moved[0].pmf.pixels, targets[0].pmf.pixels);
}

TEST(SeedCost, ZeroForAPerfectModelAndCountsLightOffTheRectangle) {
  TempDir dir;
  const Scene scene = loadScene(crossedBars(dir.path()), solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  std::vector<Image> model = {targets[0].pmf, targets[1].pmf};
  std::vector<double> terms;
  EXPECT_NEAR(seedCost(model, 1.0, targets, &terms), 0.0, 1e-6);
  // Half the light lands elsewhere: each pattern is half as bright as it should be.
  for (Image& m : model)
    for (float& v : m.pixels) v *= 0.5f;
  EXPECT_NEAR(seedCost(model, 1.0, targets, &terms), 0.5, 1e-6);
}

TEST(Shape, ExtensionReconstructsTheSeedsMissingCell) {
  TempDir dir;
  const Scene scene = loadScene(dotAndBar(dir.path()), solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  const SolveEvaluation start = evaluateSolve(scene, targets, targets, sampling(), 0.0, true);
  // The dot (rows 2-4, columns 10-12 of "a") cannot be reconstructed, and gets no light.
  auto dotFlux = [&](const Image& img) {
    double f = 0;
    for (int r = 2; r < 5; ++r)
      for (int c = 10; c < 13; ++c) f += img.at(c, r);
    return f;
  };
  size_t dot_missing = 0;
  for (int r = 2; r < 5; ++r)
    for (int c = 10; c < 13; ++c) dot_missing += start.missing[0][size_t(r) * 24 + c];
  EXPECT_EQ(dot_missing, 9u);

  ShapeSpec spec;
  spec.max_miss_fraction = 0.3;
  const ShapeResult sr = optimizeShape(scene, targets, spec, sampling(), start);
  EXPECT_TRUE(sr.needed);
  EXPECT_LE(sr.cost_after, sr.cost_before);
  EXPECT_LT(sr.cost_after, sr.cost_before);
  EXPECT_GT(sr.extension_pixels, 0u);
  EXPECT_LT(sr.missing_after, sr.missing_before);
  size_t dot_missing_after = 0;
  for (int r = 2; r < 5; ++r)
    for (int c = 10; c < 13; ++c) dot_missing_after += sr.best.missing[0][size_t(r) * 24 + c];
  EXPECT_LT(dot_missing_after, 9u);
  EXPECT_GT(dotFlux(sr.best.model[0]), dotFlux(start.model[0]));
  // The extension lies on "b", where the dot's rays land: its upper half.
  size_t upper = 0, total = 0;
  for (size_t i = 0; i < sr.extension[1].size(); ++i) {
    total += sr.extension[1][i];
    upper += sr.extension[1][i] && i / 24 < 12;
  }
  EXPECT_GT(total, 0u);
  EXPECT_EQ(upper, total);
  for (size_t k = 0; k < 2; ++k)
    EXPECT_LE(sr.dark_after[k], sr.dark_before[k] + spec.max_miss_fraction + 1e-12);
}

TEST(Shape, NotNeededWhenEveryPixelIsReachable) {
  TempDir dir;
  const std::string path =
      writeTestScene(dir.path(), 20, 20, 16, 16, 5, {{"flat", 100, 20, 20, {}}});
  const Scene scene = loadScene(path, solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  const SolveEvaluation start = evaluateSolve(scene, targets, targets, sampling(), 0.0, true);
  const ShapeResult sr = optimizeShape(scene, targets, ShapeSpec{}, sampling(), start);
  EXPECT_FALSE(sr.needed);
  EXPECT_EQ(sr.evaluations, 0);
  EXPECT_EQ(sr.cost_after, sr.cost_before);
}

TEST(Optimize, SameResultOnOneAndTwoThreads) {
  TempDir dir;
  const Scene scene = loadScene(dotAndBar(dir.path()), solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  PlacementSpec spec;
  spec.iterations = 40;
  spec.resolution = 12;
  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    const PlacementResult pr = optimizePlacement(scene, targets, spec, sampling(7));
    const Scene placed = placedScene(scene, pr.placement);
    const std::vector<Target> tg = placedTargets(targets, placed);
    const SolveEvaluation start = evaluateSolve(placed, tg, tg, sampling(7), 0.0, true);
    ShapeSpec ss;
    ss.max_miss_fraction = 0.3;
    ss.iterations = 4;
    ShapeResult sr = optimizeShape(placed, tg, ss, sampling(7), start);
    return std::make_pair(pr, std::move(sr));
  };
  const auto [p1, s1] = run(1);
  const auto [p2, s2] = run(2);
  ASSERT_EQ(p1.placement.size(), p2.placement.size());
  for (size_t k = 0; k < p1.placement.size(); ++k) {
    EXPECT_EQ(p1.placement[k].dx, p2.placement[k].dx);
    EXPECT_EQ(p1.placement[k].dy, p2.placement[k].dy);
    EXPECT_EQ(p1.placement[k].dz, p2.placement[k].dz);
    EXPECT_EQ(p1.placement[k].scale, p2.placement[k].scale);
  }
  EXPECT_EQ(p1.coarse_cost_after, p2.coarse_cost_after);
  EXPECT_EQ(s1.cost_after, s2.cost_after);
  ASSERT_EQ(s1.best.field.dirs.size(), s2.best.field.dirs.size());
  for (size_t c = 0; c < s1.best.field.dirs.size(); ++c) {
    EXPECT_EQ(s1.best.field.dirs[c].x, s2.best.field.dirs[c].x);
    EXPECT_EQ(s1.best.field.dirs[c].y, s2.best.field.dirs[c].y);
  }
}

TEST(Optimize, DesignRunsBothStepsFromTheSceneAndReportsThem) {
  TempDir dir;
  const std::string path = dotAndBar(dir.path());
  nlohmann::json j;
  std::ifstream(path) >> j;
  j["optimize"] = {{"placement", {{"iterations", 30}, {"resolution", 12}}},
                   {"shape", {{"iterations", 4}, {"max_miss_fraction", 0.3}}}};
  std::ofstream(path) << j.dump(2);
  const std::string out = dir.file("out");
  std::string log;
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design " + path + " -o " + out, &log),
            0)
      << log;
  EXPECT_NE(log.find("[optimize] step 1, placement"), std::string::npos) << log;
  EXPECT_NE(log.find("[optimize] step 2, shapes"), std::string::npos) << log;
  nlohmann::json m;
  std::ifstream(out + "/metrics.json") >> m;
  const auto& steps = m["optimization"]["steps"];
  ASSERT_EQ(steps.size(), 3u);
  EXPECT_EQ(steps[0]["name"], "none");
  EXPECT_EQ(steps[2]["name"], "shape");
  EXPECT_LE(steps[1]["cost"].get<double>(), steps[0]["cost"].get<double>());
  EXPECT_LE(steps[2]["cost"].get<double>(), steps[1]["cost"].get<double>());
  for (const auto& st : steps)
    for (const auto& p : st["patterns"]) {
      EXPECT_TRUE(std::filesystem::exists(out + "/" + p["map"].get<std::string>())) << p["map"];
      EXPECT_TRUE(std::isfinite(p["traced_rel_l2"].get<double>()));
    }
  // The adjusted scene holds the receivers the later stages used, and loads.
  const Scene adjusted = loadScene(out + "/scene_adjusted.json", solverCatalog());
  const auto& rec = m["optimization"]["placement"]["receivers"];
  for (size_t k = 0; k < adjusted.patterns.size(); ++k) {
    EXPECT_DOUBLE_EQ(adjusted.patterns[k].distance, rec[k]["distance"].get<double>());
    EXPECT_DOUBLE_EQ(adjusted.patterns[k].size_w, rec[k]["size"][0].get<double>());
  }
  EXPECT_FALSE(adjusted.optimize.placement.enabled);
  std::ifstream html(out + "/report.html");
  const std::string text((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("two-step optimisation"), std::string::npos);
  // --optimize none overrides the scene.
  ASSERT_EQ(
      testing::runCommand(
          testing::causticaBinary() + " design " + path + " -o " + out + "2 --optimize none", &log),
      0);
  nlohmann::json m2;
  std::ifstream(out + "2/metrics.json") >> m2;
  EXPECT_FALSE(m2.contains("optimization"));
}

// The optimisation runs on the seed's solver: chosen for it when nothing names a solver or
// --optimize asks for it, refused (exit 2, naming both) when the scene or --solver names lbfgs.
TEST(Optimize, PicksJointPmfUnlessASolverIsNamed) {
  TempDir dir;
  const std::string path = dotAndBar(dir.path());
  nlohmann::json j;
  std::ifstream(path) >> j;
  j["optimize"] = {{"placement", {{"iterations", 10}, {"resolution", 8}}}};
  j.erase("solver");
  std::ofstream(path) << j.dump(2);
  auto solverOf = [&](const std::string& out) {
    nlohmann::json m;
    std::ifstream(out + "/metrics.json") >> m;
    return m["solver"].get<std::string>();
  };
  std::string log;
  ASSERT_EQ(testing::runCommand(
                testing::causticaBinary() + " design " + path + " -o " + dir.file("a"), &log),
            0)
      << log;
  EXPECT_EQ(solverOf(dir.file("a")), "joint-pmf");
  EXPECT_NE(log.find("solving with joint-pmf"), std::string::npos) << log;

  EXPECT_EQ(testing::runCommand(testing::causticaBinary() + " design " + path + " -o " +
                                    dir.file("b") + " --solver lbfgs",
                                &log),
            2);
  EXPECT_NE(log.find("joint-pmf solver, not 'lbfgs'"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(dir.file("b/object.stl")));

  j["solver"] = {{"name", "lbfgs"}};
  std::ofstream(path) << j.dump(2);
  EXPECT_EQ(testing::runCommand(
                testing::causticaBinary() + " design " + path + " -o " + dir.file("c"), &log),
            2);
  EXPECT_NE(log.find("joint-pmf solver, not 'lbfgs'"), std::string::npos) << log;
  // ... unless the command line asks for the optimisation: then it picks the solver.
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design " + path + " -o " +
                                    dir.file("d") + " --optimize placement",
                                &log),
            0)
      << log;
  EXPECT_EQ(solverOf(dir.file("d")), "joint-pmf");
  // Without the optimisation, the default solver is lbfgs.
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design " + path + " -o " +
                                    dir.file("e") + " --optimize none",
                                &log),
            0)
      << log;
  EXPECT_EQ(solverOf(dir.file("e")), "lbfgs");
}

// lbfgs with solver.placement moves the receivers itself: the adjusted scene says where they
// went (and does not move them again), the metrics list the moves; joint-pmf refuses it.
TEST(Optimize, LbfgsPlacementWritesTheAdjustedScene) {
  TempDir dir;
  const std::string path = dotAndBar(dir.path());
  nlohmann::json j;
  std::ifstream(path) >> j;
  j.erase("optimize");
  j["solver"] = {{"name", "lbfgs"},
                 {"placement", {{"max_shift", 0.1}, {"max_distance_change", 0.1}}}};
  std::ofstream(path) << j.dump(2);
  const std::string out = dir.file("out");
  std::string log;
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design " + path + " -o " + out, &log),
            0)
      << log;
  nlohmann::json m;
  std::ifstream(out + "/metrics.json") >> m;
  const Scene before = loadScene(path, solverCatalog());
  const Scene adjusted = loadScene(out + "/scene_adjusted.json", solverCatalog());
  nlohmann::json adjusted_json;
  std::ifstream(out + "/scene_adjusted.json") >> adjusted_json;
  EXPECT_FALSE(adjusted_json["solver"].contains("placement")) << adjusted_json.dump(2);
  const auto& rec = m["solver_details"]["receivers"];
  ASSERT_EQ(rec.size(), before.patterns.size());
  for (size_t k = 0; k < before.patterns.size(); ++k) {
    const PatternSpec& p0 = before.patterns[k];
    const PatternSpec& p1 = adjusted.patterns[k];
    EXPECT_DOUBLE_EQ(p1.distance, rec[k]["distance"].get<double>());
    EXPECT_LE(std::abs(p1.distance - p0.distance), 0.1 * p0.distance + 1e-9);
    EXPECT_LE(std::abs(p1.center_x - p0.center_x), 0.1 * p0.size_w + 1e-9);
    EXPECT_NEAR(p1.distance - p0.distance, rec[k]["dz_mm"].get<double>(), 1e-9);
  }
  j["solver"]["name"] = "joint-pmf";
  std::ofstream(path) << j.dump(2);
  EXPECT_EQ(testing::runCommand(
                testing::causticaBinary() + " design " + path + " -o " + dir.file("b"), &log),
            2);
  EXPECT_NE(log.find("solver.placement"), std::string::npos) << log;
}

}  // namespace
}  // namespace caustica
