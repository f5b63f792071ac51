// The joint-pmf solver and the fast model: known answers, missing cells, determinism, and the
// fast model against the Embree tracer on a wall-free case.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include "geometry/facets.h"
#include "image/targets.h"
#include "metrics/metrics.h"
#include "optics/optics.h"
#include "pipeline/outputs.h"
#include "solver/candidates.h"
#include "solver/fast_model.h"
#include "solver/joint_pmf.h"
#include "solver/registry.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::PatternDesc;
using testing::TempDir;
using testing::writeTestScene;

struct Solved {
  Scene scene;
  std::vector<Target> targets;
  std::vector<Receiver> receivers;
  DirectionGrid grid;
  DirectionField field;
};

Illumination designLight(const Scene& scene) {
  return illuminate(scene.object, scene.designLight());
}

Solved solve(const std::string& scene_path, bool sample, uint64_t seed = 3) {
  Solved s;
  s.scene = loadScene(scene_path, solverCatalog());
  s.targets = loadTargets(s.scene);
  for (auto& t : s.targets) s.receivers.push_back(t.receiver);
  s.grid = buildCandidates(s.scene, s.receivers);
  s.field = solveJointPmf(s.scene, s.targets, s.grid, {sample, seed});
  return s;
}

TEST(JointPmf, UniformTargetOverTheApertureGivesFlatFacets) {
  TempDir dir;
  const auto path = writeTestScene(dir.path(), 20, 20, 16, 16, 5, {{"flat", 100, 20, 20, {}}});
  Solved s = solve(path, /*sample=*/false);
  EXPECT_EQ(s.field.missing, 0u);
  const FacetField f = facetsFromDirections(s.scene.object, designLight(s.scene), s.field.dirs, 5);
  for (size_t c = 0; c < f.cells(); ++c) {
    EXPECT_EQ(f.a[c], 0.0) << c;
    EXPECT_EQ(f.b[c], 0.0) << c;
  }
}

TEST(JointPmf, SingleBrightSpotGetsEveryCell) {
  TempDir dir;
  Image spot(12, 12, 0.f);  // the working grid is the cell grid: 12 x 12
  spot.at(9, 4) = 1.f;
  const auto path = writeTestScene(dir.path(), 20, 20, 12, 12, 5, {{"spot", 150, 30, 30, spot}});
  for (bool sample : {true, false}) {
    Solved s = solve(path, sample);
    const Receiver& r = s.receivers[0];
    EXPECT_EQ(s.field.missing, 0u);
    for (int j = 0; j < 12; ++j)
      for (int i = 0; i < 12; ++i) {
        const Vec3& d = s.field.dirs[size_t(j) * 12 + i];
        const double x = -10 + (i + 0.5) * 20.0 / 12, y = -10 + (j + 0.5) * 20.0 / 12;
        const double dist = r.z - s.scene.referenceZ();
        int col, row;
        ASSERT_TRUE(r.pixelOf(x + dist * d.x / d.z, y + dist * d.y / d.z, col, row));
        EXPECT_EQ(col, 9);
        EXPECT_EQ(row, 4);
      }
  }
}

TEST(JointPmf, CandidatesLandLessThanAPixelApartAndRespectTheTilt) {
  TempDir dir;
  const auto path = writeTestScene(dir.path(), 20, 20, 32, 32, 5,
                                   {{"near", 50, 30, 30, {}}, {"far", 400, 60, 60, {}}}, 16, 12.0);
  Solved s = solve(path, true);
  const Receiver& far = s.receivers[1];
  EXPECT_LT(s.grid.step * (far.z - s.scene.referenceZ()), far.pixelWidth());
  const FacetField f = facetsFromDirections(s.scene.object, designLight(s.scene), s.field.dirs, 5);
  EXPECT_LE(maxTiltDeg(f), 12.0 + 1e-9);
}

TEST(JointPmf, DisjointPatternsGiveMissingCellsWithAFallback) {
  TempDir dir;
  Image left(8, 8, 0.f), right(8, 8, 0.f);
  for (int y = 0; y < 8; ++y) left.at(0, y) = right.at(7, y) = 1.f;
  // Same distance, opposite edges lit: no single direction reaches both.
  const auto path = writeTestScene(dir.path(), 10, 10, 8, 8, 5,
                                   {{"l", 100, 30, 30, left}, {"r", 100, 30, 30, right}});
  Solved s = solve(path, true);
  EXPECT_EQ(s.field.missing, 64u);
  EXPECT_EQ(s.field.unreachable, 0u);
}

TEST(JointPmf, SameSeedSameDirectionsWithOneAndTwoThreads) {
  TempDir dir;
  Image img(16, 16, 0.f);
  for (int y = 0; y < 16; ++y)
    for (int x = 0; x < 16; ++x) img.at(x, y) = float((x * 3 + y * 5) % 7);
  const auto path = writeTestScene(dir.path(), 20, 20, 24, 24, 5,
                                   {{"a", 120, 25, 25, img}, {"b", 240, 30, 30, {}}});
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    return solve(path, true, 11).field.dirs;
  };
  const auto a = run(1), b = run(2);
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) EXPECT_EQ(a[i], b[i]);
  EXPECT_NE(solve(path, true, 12).field.dirs, solve(path, true, 11).field.dirs);
}

TEST(FastModel, AgreesWithTheEmbreeTraceOfTheFacetsAlone) {
  TempDir dir;
  Image ring = drawShape(32, [](double x, double y) {
    const double r = std::hypot(x, y);
    return r > 0.4 && r < 0.8;
  });
  const auto path =
      writeTestScene(dir.path(), 20, 20, 32, 32, 5, {{"ring", 150, 20, 20, ring}}, 64, 20.0);
  Solved s = solve(path, true);
  const FacetField f = facetsFromDirections(s.scene.object, designLight(s.scene), s.field.dirs, 5);
  const auto model = fastModel(f, designLight(s.scene), 1.49, s.receivers);
  Tracer tracer(facetSheet(f));
  const TraceResult tr = tracer.trace(s.receivers, traceOptionsFor(s.scene, true));
  const PatternMetrics m = compareImages(tr.renders[0], model[0], 1.0);
  EXPECT_LT(m.rel_l2, 0.08) << "fast model vs Embree";
  EXPECT_NEAR(tr.budget.landed[0], model[0].sum(), 0.01);
}

}  // namespace
}  // namespace caustica
