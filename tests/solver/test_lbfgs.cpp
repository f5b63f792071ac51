// The lbfgs solver: its gradient against finite differences, known answers, the tilt limit,
// determinism across thread counts, and the margin over the seed's joint pmf it must keep.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <algorithm>
#include <cmath>
#include <tuple>

#include "core/rng.h"
#include "examples/examples.h"
#include "geometry/facets.h"
#include "image/targets.h"
#include "optics/optics.h"
#include "pipeline/outputs.h"
#include "solver/candidates.h"
#include "solver/fast_model.h"
#include "solver/joint_pmf.h"
#include "solver/lbfgs_solver.h"
#include "solver/optimize.h"
#include "solver/registry.h"
#include "solver/tent.h"
#include "test_util.h"
#include "trace/tracer.h"

namespace caustica {
namespace {

using testing::TempDir;
constexpr auto mask = [](int n, auto inside) { return testing::maskImage(n, inside); };
using testing::writeTestScene;

/// rel_l2 of the fast model of `field` against every target.
std::vector<double> modelRelL2(const Scene& scene, const std::vector<Target>& targets,
                               const DirectionField& field) {
  const std::vector<Receiver> rs = receiversOf(targets);
  const Illumination light = illuminate(scene.object, scene.designLight());
  const FacetField f = facetsFromDirections(scene.object, light, field.dirs, scene.referenceZ());
  return modelRelL2(fastModel(f, light, scene.object.ior, rs), targets);
}

/// d loss / d s_i by central differences (step 1e-6).
double centralDifference(const Scene& scene, const std::vector<Target>& targets,
                         const LbfgsOptions& opts, const std::vector<double>& s, size_t i) {
  const double h = 1e-6;
  std::vector<double> sp = s, sm = s, scratch;
  sp[i] += h;
  sm[i] -= h;
  return (lbfgsFinestLoss(scene, targets, opts, sp, scratch) -
          lbfgsFinestLoss(scene, targets, opts, sm, scratch)) /
         (2 * h);
}

TEST(Lbfgs, GradientMatchesFiniteDifferences) {
  TempDir dir;
  const Image ring = mask(16, [](int c, int r) {
    const double d = std::hypot(c - 7.5, r - 7.5);
    return d > 3 && d < 6;
  });
  const std::string path = writeTestScene(dir.path(), 20, 20, 12, 12, 5,
                                          {{"ring", 100, 20, 20, ring}, {"flat", 200, 24, 24, {}}});
  const Scene scene = loadScene(path, solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  // Plain, with the dark pixels weighed more (solver.dark_weight), without the coarse copies
  // of the images (solver.coarse_weight 0), and with the slopes' curl (solver.integrability).
  for (auto [dark_weight, coarse_weight, integrability] :
       {std::tuple{0.0, 1.0, 0.0}, {8.0, 1.0, 0.0}, {0.0, 0.0, 0.0}, {0.0, 1.0, 0.5}}) {
    LbfgsOptions opts;
    opts.smoothness = 1e-3;
    opts.dark_weight = dark_weight;
    opts.coarse_weight = coarse_weight;
    opts.integrability = integrability;
    Rng rng(5);
    std::vector<double> s(2 * 144);
    for (double& v : s) v = 0.6 * (2 * rng.uniform() - 1);
    std::vector<double> g;
    lbfgsFinestLoss(scene, targets, opts, s, g);
    int checked = 0, agreeing = 0;
    for (int trial = 0; trial < 40; ++trial) {
      const size_t i = size_t(rng.below(s.size()));
      const double fd = centralDifference(scene, targets, opts, s, i);
      // The loss is piecewise quadratic: a kink between the two probes is rare but possible.
      ++checked;
      agreeing += std::abs(fd - g[i]) <= 1e-4 * std::max(1.0, std::abs(g[i])) + 1e-9;
    }
    EXPECT_GE(agreeing, checked - 2)
        << agreeing << " of " << checked << ", dark " << dark_weight << ", coarse " << coarse_weight
        << ", integrability " << integrability;
  }
}

/// The lights of the light tests: an LED's disc 150 mm behind and a wide sun (2 degrees, a
/// blur of several pixels).
std::vector<Light> ledAndSun() {
  Light led, sun;
  led.kind = Light::Kind::Point;
  led.name = "led";
  led.position = {2, -3, -150};
  led.diameter = 4;
  sun.name = "sun";
  sun.direction = normalize(Vec3{0.05, 0, 1});
  sun.angular_diameter_deg = 2;
  return {led, sun};
}

// Two lights, one pattern each: the second pattern's directions come through the facets the
// first light's directions define (exact refraction), both blurred by their sources.
TEST(Lbfgs, GradientMatchesFiniteDifferencesUnderTwoExtendedLights) {
  TempDir dir;
  const Image ring = mask(16, [](int c, int r) {
    const double d = std::hypot(c - 7.5, r - 7.5);
    return d > 3 && d < 6;
  });
  const Image bar = mask(16, [](int c, int r) { return c > 5 && c < 10 && r > 2; });
  const std::string path = writeTestScene(dir.path(), 20, 20, 12, 12, 5,
                                          {{"ring", 100, 30, 30, ring}, {"bar", 200, 24, 24, bar}});
  Scene scene = loadScene(path, solverCatalog());
  scene.lights = ledAndSun();
  scene.patterns[1].light = 1;
  const std::vector<Target> targets = loadTargets(scene);
  LbfgsOptions opts;
  Rng rng(9);
  std::vector<double> s(2 * 144);
  for (double& v : s) v = 0.6 * (2 * rng.uniform() - 1);
  std::vector<double> g;
  lbfgsFinestLoss(scene, targets, opts, s, g);
  int agreeing = 0;
  for (int trial = 0; trial < 40; ++trial) {
    const size_t i = size_t(rng.below(s.size()));
    const double fd = centralDifference(scene, targets, opts, s, i);
    agreeing += std::abs(fd - g[i]) <= 1e-4 * std::max(1.0, std::abs(g[i])) + 1e-7;
  }
  EXPECT_GE(agreeing, 38) << agreeing << " of 40";
}

// Under a point light the cells' beams diverge and every cell sees the lamp from its own
// direction: the fast model (the solver's) must follow, checked against Embree's trace of the
// facets the solver made, for a lamp and an LED's disc.
TEST(Lbfgs, ModelOfAPointLightMatchesItsTrace) {
  TempDir dir;
  const std::string scene_path = writeExample("lamp", dir.file("scene"));
  for (double diameter : {0.0, 6.0}) {
    Scene scene = loadScene(scene_path, solverCatalog());
    scene.object.nx = scene.object.ny = 32;
    scene.lights[0].diameter = diameter;
    const std::vector<Target> targets = loadTargets(scene);
    const DirectionField field = solveLbfgs(scene, targets, {});
    const Illumination light = illuminate(scene.object, scene.designLight());
    const FacetField f = facetsFromDirections(scene.object, light, field.dirs, scene.referenceZ());
    const std::vector<Receiver> rs = receiversOf(targets);
    const std::vector<Image> model = fastModel(f, light, scene.object.ior, rs);
    TraceOptions o = traceOptionsFor(scene, /*start_inside=*/true);
    o.rays_per_cell = 256;
    const TraceResult tr = Tracer(facetSheet(f)).trace(rs, o);
    const double e = compareImages(tr.renders[0], model[0], 1.0).rel_l2;
    std::printf(
        "point light, diameter %.0f mm: model vs Embree rel_l2 %.4f, model vs target %.4f\n",
        diameter, e, modelRelL2(model, targets)[0]);
    // The LED's disc blurs every beam: the model blurs on pixels 4 times finer than the
    // receiver's (0.027 from the trace; 0.074 when it blurred on the receiver's own pixels).
    EXPECT_LT(e, diameter > 0 ? 0.04 : 0.02) << "diameter " << diameter;
    EXPECT_LT(modelRelL2(model, targets)[0], 0.12) << "diameter " << diameter;
  }
}

TEST(Lbfgs, UniformTargetOverTheApertureStaysFlat) {
  TempDir dir;
  const std::string path =
      writeTestScene(dir.path(), 20, 20, 16, 16, 5, {{"flat", 100, 20, 20, {}}});
  const Scene scene = loadScene(path, solverCatalog());
  const DirectionField f = solveLbfgs(scene, loadTargets(scene), {});
  // Every landing point within a quarter pixel (pixels are 1.25 mm) of straight through.
  for (const Vec3& d : f.dirs) {
    EXPECT_NEAR(d.x / d.z * 100, 0.0, 0.3125);
    EXPECT_NEAR(d.y / d.z * 100, 0.0, 0.3125);
  }
}

TEST(Lbfgs, ShiftedSquareDeflectsEveryCellByTheShift) {
  // The target: the aperture's own square moved 4 mm towards +x at 100 mm; columns run
  // towards -x, so the lit block sits at the low columns of a 40 mm receiver.
  TempDir dir;
  const Image shifted = mask(
      32, [](int c, int r) { return c >= 6 && c < 22 && r >= 8 && r < 24; });  // 1.25 mm pixels
  const std::string path =
      writeTestScene(dir.path(), 20, 20, 16, 16, 5, {{"shifted", 100, 40, 40, shifted}});
  const Scene scene = loadScene(path, solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  const DirectionField f = solveLbfgs(scene, targets, {});
  // Lit x range: 20 - 22 * 1.25 = -7.5 to 20 - 6 * 1.25 = 12.5, i.e. the aperture moved +2.5 mm.
  double mean = 0;
  for (const Vec3& d : f.dirs) mean += d.x / d.z / double(f.dirs.size());
  EXPECT_NEAR(mean * 100.0, 2.5, 0.3);
  EXPECT_LT(modelRelL2(scene, targets, f)[0], 0.15);
}

TEST(Lbfgs, NeverExceedsTheTiltLimit) {
  // A target off to the side, farther than a 10 degree facet can throw the light.
  TempDir dir;
  const Image spot = mask(16, [](int c, int r) { return c < 3 && r < 3; });
  const std::string path = writeTestScene(dir.path(), 20, 20, 12, 12, 5,
                                          {{"far", 60, 200, 200, spot}}, 16, /*max_tilt=*/10.0);
  const Scene scene = loadScene(path, solverCatalog());
  const DirectionField f = solveLbfgs(scene, loadTargets(scene), {});
  const FacetField facets = facetsFromDirections(
      scene.object, illuminate(scene.object, scene.designLight()), f.dirs, scene.referenceZ());
  EXPECT_LE(maxTiltDeg(facets), 10.0 + 1e-9);
  EXPECT_GT(maxTiltDeg(facets), 9.0);  // it does lean as far as allowed towards the spot
}

// The coarse copies' filters: the shrink is the interpolation's transpose (so the gradient
// through them is exact), keeps the total light, and the interpolation reproduces a constant
// everywhere and a linear ramp away from the edges, on even and odd sizes.
TEST(Tent, ShrinkIsTheTransposeOfGrowAndKeepsTheTotal) {
  Rng rng(3);
  for (auto [w, h] : {std::pair{8, 6}, {7, 5}, {1, 4}, {33, 17}}) {
    const int w2 = (w + 1) / 2, h2 = (h + 1) / 2;
    std::vector<double> fine(size_t(w) * h), coarse(size_t(w2) * h2), scratch;
    for (double& v : fine) v = rng.uniform();
    for (double& v : coarse) v = rng.uniform();
    const std::vector<double> shrunk = shrinkByTwo(fine, w, h);
    std::vector<double> grown(fine.size(), 0.0);
    addGrownByTwo(coarse, w, h, grown, scratch);
    double lhs = 0, rhs = 0, total = 0, shrunk_total = 0;
    for (size_t i = 0; i < coarse.size(); ++i) lhs += shrunk[i] * coarse[i];
    for (size_t i = 0; i < fine.size(); ++i) rhs += fine[i] * grown[i];
    for (double v : fine) total += v;
    for (double v : shrunk) shrunk_total += v;
    EXPECT_NEAR(lhs, rhs, 1e-12 * std::abs(rhs)) << w << " x " << h;
    EXPECT_NEAR(shrunk_total, total, 1e-12 * total) << w << " x " << h;
    // A ramp along x: coarse pixel j's centre is fine coordinate 2 j + 1/2.
    for (int y = 0; y < h2; ++y)
      for (int x = 0; x < w2; ++x) coarse[size_t(y) * w2 + x] = 3.0 + 0.5 * (2 * x + 0.5);
    std::fill(grown.begin(), grown.end(), 0.0);
    addGrownByTwo(coarse, w, h, grown, scratch);
    for (int y = 0; y < h; ++y)
      for (int x = 1; x + 1 < w; ++x)
        EXPECT_NEAR(grown[size_t(y) * w + x], 3.0 + 0.5 * x, 1e-12) << w << " x " << h;
    std::fill(coarse.begin(), coarse.end(), 2.0);
    std::fill(grown.begin(), grown.end(), 0.0);
    addGrownByTwo(coarse, w, h, grown, scratch);
    for (double v : grown) EXPECT_NEAR(v, 2.0, 1e-12);
  }
}

// The solver computes its coarse copies only where light or a target is (Problem::dataLoss):
// on random images that are zero outside a random rectangle (at the edges too, on even and
// odd sizes), the shrink restricted to it and the grow restricted to a random rectangle give
// the whole image's values bit for bit inside their own rectangles, and leave the rest of
// their output as it was.
TEST(Tent, RestrictedToARectangleTheFiltersGiveTheWholeImagesBits) {
  Rng rng(11);
  for (int trial = 0; trial < 200; ++trial) {
    const int w = 1 + int(rng.below(40)), h = 1 + int(rng.below(40));
    auto randomRect = [&] {
      PixelRect r;
      r.x0 = int(rng.below(uint64_t(w)));
      r.x1 = r.x0 + 1 + int(rng.below(uint64_t(w - r.x0)));
      r.y0 = int(rng.below(uint64_t(h)));
      r.y1 = r.y0 + 1 + int(rng.below(uint64_t(h - r.y0)));
      return r;
    };
    const PixelRect in = randomRect(), out = randomRect();
    const int w2 = (w + 1) / 2, h2 = (h + 1) / 2;
    std::vector<double> fine(size_t(w) * h, 0.0), coarse(size_t(w2) * h2), scratch;
    for (int y = in.y0; y < in.y1; ++y)
      for (int x = in.x0; x < in.x1; ++x) fine[size_t(y) * w + x] = rng.uniform() - 0.5;
    for (double& v : coarse) v = rng.uniform() - 0.5;
    const std::vector<double> whole = shrinkByTwo(fine, w, h);
    std::vector<double> part(coarse.size(), 7.0);  // 7: what the restricted shrink must keep
    shrinkByTwo(fine, w, h, part, scratch, in);
    const PixelRect c = in.shrunk(w, h);
    for (int y = 0; y < h2; ++y)
      for (int x = 0; x < w2; ++x) {
        const size_t i = size_t(y) * w2 + x;
        const bool inside = x >= c.x0 && x < c.x1 && y >= c.y0 && y < c.y1;
        if (inside)
          EXPECT_EQ(part[i], whole[i]) << w << " x " << h << " at " << x << ", " << y;
        else
          EXPECT_TRUE(part[i] == 7.0 && whole[i] == 0.0) << w << " x " << h;
      }
    // The grow: the whole one's values inside `out`, reading the coarse image inside
    // out.shrunk() alone (poisoned elsewhere), the rest of the fine image untouched.
    std::vector<double> grown(fine.size(), 1.0), grown_part(fine.size(), 1.0);
    addGrownByTwo(coarse, w, h, grown, scratch);
    std::vector<double> poisoned = coarse;
    const PixelRect read = out.shrunk(w, h);
    for (int y = 0; y < h2; ++y)
      for (int x = 0; x < w2; ++x)
        if (!(x >= read.x0 && x < read.x1 && y >= read.y0 && y < read.y1))
          poisoned[size_t(y) * w2 + x] = std::nan("");
    addGrownByTwo(poisoned, w, h, grown_part, scratch, out);
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x) {
        const size_t i = size_t(y) * w + x;
        const bool inside = x >= out.x0 && x < out.x1 && y >= out.y0 && y < out.y1;
        EXPECT_EQ(grown_part[i], inside ? grown[i] : 1.0) << w << " x " << h;
      }
  }
}

// At two pixels per cell (the half grid of a 128^2 design solves 64^2 cells against 128-pixel
// images), the fine residual alone left part of the single star's light in a haze around it,
// by an amount a 1e-9 jitter of the start changed: 0.082, 0.064 and 0.115 for jitters 0, 1e-9
// and 2e-9 (fast model, restarts off). A box in a uniformly lit dark area sees the same
// residual on every side; the coarse copies' interpolated residuals slope towards the star.
// Measured with them: 0.040, 0.045, 0.039.
TEST(Lbfgs, CoarseCopiesPullTheHazeIntoTheStarWhateverTheJitter) {
  TempDir dir;
  Scene scene = loadScene(writeExample("single", dir.file("scene")), solverCatalog());
  scene.object.nx = scene.object.ny = 64;
  for (PatternSpec& p : scene.patterns) p.res_x = p.res_y = 128;
  const std::vector<Target> targets = loadTargets(scene);
  std::vector<double> errors;
  for (double jitter : {0.0, 1e-9, 2e-9}) {
    LbfgsOptions opts;
    opts.restarts = 0;
    opts.start_jitter = jitter;
    errors.push_back(modelRelL2(scene, targets, solveLbfgs(scene, targets, opts))[0]);
  }
  const auto [lo, hi] = std::minmax_element(errors.begin(), errors.end());
  EXPECT_LT(*hi, 0.055) << errors[0] << ", " << errors[1] << ", " << errors[2];
  EXPECT_LT(*hi, 1.25 * *lo) << errors[0] << ", " << errors[1] << ", " << errors[2];
}

// A design is seen on a screen, not on its receiver's pixel grid. Solved on its own grid (one
// pixel a cell) the single star's 48^2 cells settle into a lattice that only that grid reads
// as the star: its STL traced onto 64 pixels read 0.183, solved on the grid twice as fine
// (with the receiver grid's term) 0.055, and on its own grid 0.0147 against 0.0121. The fast
// model here: 0.182 -> 0.054 on 64 px, 0.0117 -> 0.0144 on its own grid.
TEST(Lbfgs, SupersampledSolveReadsTheImageOnOtherGrids) {
  TempDir dir;
  Scene scene = loadScene(writeExample("single", dir.file("scene")), solverCatalog());
  scene.object.nx = scene.object.ny = 48;
  Scene screen = scene;
  for (PatternSpec& p : screen.patterns) p.res_x = p.res_y = 64;
  const std::vector<Target> own = loadTargets(scene), at64 = loadTargets(screen);
  LbfgsOptions plain;
  plain.supersample = 1;
  const DirectionField a = solveLbfgs(scene, own, plain), b = solveLbfgs(scene, own, {});
  const double own_a = modelRelL2(scene, own, a)[0], own_b = modelRelL2(scene, own, b)[0];
  const double at64_a = modelRelL2(scene, at64, a)[0], at64_b = modelRelL2(scene, at64, b)[0];
  std::printf("48^2 single star, own grid / 64 px: plain %.4f / %.4f, supersampled %.4f / %.4f\n",
              own_a, at64_a, own_b, at64_b);
  EXPECT_LT(at64_b, 0.5 * at64_a);
  EXPECT_LT(own_b, 1.4 * own_a);
}

// The bundled single star at grid sizes whose image pyramid does not halve evenly: the
// coarsest level is rounded to four pixels (starting at 5.6 pixels, 63^2 cells ended at a
// loss of 0.055, 40 times 64^2's).
TEST(Lbfgs, SingleStarConvergesAtGridsThatAreNotPowersOfTwo) {
  TempDir dir;
  const std::string scene_path = writeExample("single", dir.file("scene"));
  for (int cells : {63, 64, 96, 127}) {
    Scene scene = loadScene(scene_path, solverCatalog());
    scene.object.nx = scene.object.ny = cells;
    LbfgsReport rep;
    solveLbfgs(scene, loadTargets(scene), {}, &rep);
    ASSERT_FALSE(rep.loss_per_level.empty());
    EXPECT_LT(rep.loss_per_level.back(), 0.01) << cells << " cells";
  }
}

// Grids above 128 cells a side start from the half grid's solution: every cell at its
// parent's direction, so that the children land as the pieces of their parent's beam and the
// finer grid starts from the half grid's image (exactly, but for the tilt's scaling of every
// box about its own centre: where a parent's beam is narrowed by 1 - a u, its two children
// leave a u / 2 of a cell between them; measured 0.13% and 0.16% on this scene).
// Interpolating the directions instead (as before) blended the ring's cells with the star's
// and started the default scene at 256^2 from a scattered image (native SSIM 0.65 / 0.47 at
// the end, now 0.81 / 0.77).
TEST(Lbfgs, FinerGridStartsFromTheHalfGridsImage) {
  TempDir dir;
  Scene fine = loadScene(writeExample("default", dir.file("scene")), solverCatalog());
  for (PatternSpec& p : fine.patterns) p.res_x = p.res_y = 130;  // one image for both grids
  fine.object.nx = fine.object.ny = 130;
  Scene half = fine;
  half.object.nx = half.object.ny = 65;
  const std::vector<Target> targets = loadTargets(fine);
  LbfgsOptions start;
  start.refine_iterations = 0;  // the finer grid as it starts
  const std::vector<double> a = modelRelL2(half, targets, solveLbfgs(half, targets, {}));
  const std::vector<double> b = modelRelL2(fine, targets, solveLbfgs(fine, targets, start));
  ASSERT_EQ(a.size(), 2u);
  for (size_t k = 0; k < a.size(); ++k) EXPECT_NEAR(b[k], a[k], 4e-3 * a[k]) << k;
  // And refining from there lowers the error.
  const std::vector<double> c = modelRelL2(fine, targets, solveLbfgs(fine, targets, {}));
  for (size_t k = 0; k < a.size(); ++k) EXPECT_LT(c[k], a[k]) << k;
}

/// The mean over the grid's 2 x 2 loops of cells of the squared height (in cell sizes) that
/// the facets' slopes leave unclosed around the loop (solver.integrability's measure).
double meanSquaredCurl(const FacetField& f) {
  const double w = f.dx(), h = f.dy();
  double sum = 0;
  for (int j = 0; j + 1 < f.ny; ++j)
    for (int i = 0; i + 1 < f.nx; ++i) {
      const size_t c00 = size_t(j) * f.nx + i, c10 = c00 + 1, c01 = c00 + f.nx, c11 = c01 + 1;
      const double loop = 0.5 * w * (f.a[c00] + f.a[c10] - f.a[c01] - f.a[c11]) +
                          0.5 * h * (f.b[c10] + f.b[c11] - f.b[c00] - f.b[c01]);
      sum += loop * loop / (w * h);
    }
  return sum / (double(f.nx - 1) * (f.ny - 1));
}

// solver.integrability pulls the facets' slopes towards a field that heights can close: on the
// default pair at 32 cells the slopes' mean squared curl falls 43 times at 1000 (the walls
// with it), for 12% on the model's rel_l2.
TEST(Lbfgs, IntegrabilityLowersTheCurlOfTheSlopes) {
  TempDir dir;
  Scene scene = loadScene(writeExample("default", dir.file("scene")), solverCatalog());
  scene.object.nx = scene.object.ny = 32;
  const std::vector<Target> targets = loadTargets(scene);
  const Illumination light = illuminate(scene.object, scene.designLight());
  double curl[2], error[2];
  for (int k : {0, 1}) {
    LbfgsOptions opts;
    opts.integrability = k ? 1000 : 0;
    const DirectionField field = solveLbfgs(scene, targets, opts);
    const FacetField f = facetsFromDirections(scene.object, light, field.dirs, scene.referenceZ());
    curl[k] = meanSquaredCurl(f);
    const std::vector<double> e = modelRelL2(scene, targets, field);
    error[k] = 0.5 * (e[0] + e[1]);
  }
  EXPECT_LT(curl[1], 0.25 * curl[0]) << curl[0] << " -> " << curl[1];
  EXPECT_LT(error[1], 1.3 * error[0]) << error[0] << " -> " << error[1];
}

// An odd grid's half grid is solved over an object one cell wider, so that every half-grid
// cell is exactly two cells again: the 131^2 grid starts as well as its 66^2 parent ends. Over
// the same object the parents would not split evenly, and every other cell would straddle two.
TEST(Lbfgs, OddGridStartsFromTheHalfGridsImage) {
  TempDir dir;
  Scene fine = loadScene(writeExample("default", dir.file("scene")), solverCatalog());
  for (PatternSpec& p : fine.patterns) p.res_x = p.res_y = 131;
  fine.object.nx = fine.object.ny = 131;
  Scene half = fine;  // the parent grid over the object widened by one cell, centred
  half.object.nx = half.object.ny = 66;
  half.object.width = half.object.height = fine.object.width * 132 / 131;
  const double d = 0.5 * fine.object.cellWidth(), w = 0.5 * fine.object.width;
  half.object.outline.kind = Outline::Kind::Polygon;  // light enters the real object only
  half.object.outline.points = {{-w - d, -w - d}, {w - d, -w - d}, {w - d, w - d}, {-w - d, w - d}};
  std::vector<Target> targets = loadTargets(fine), shifted = targets;
  for (Target& t : shifted) {
    t.receiver.cx -= 0.5 * fine.object.cellWidth();
    t.receiver.cy -= 0.5 * fine.object.cellHeight();
  }
  LbfgsOptions start;
  start.refine_iterations = 0;
  const std::vector<double> a = modelRelL2(half, shifted, solveLbfgs(half, shifted, {}));
  const std::vector<double> b = modelRelL2(fine, targets, solveLbfgs(fine, targets, start));
  ASSERT_EQ(a.size(), 2u);
  // Within 15% (measured 7% and 10%): the parents' last row and column lie half outside the
  // object, and their children throw half their beam. Parents over the same object (cells
  // straddling two) started at +78%.
  for (size_t k = 0; k < a.size(); ++k) EXPECT_LT(b[k], 1.15 * a[k]) << k;
}

// Grids of 65 to 128 cells per side are solved both directly and from their half grid, and
// keep the solve whose fast-model image is closer to the targets: at 128^2 the direct solve
// wins on the single star (0.045 against 0.147 traced), the half grid's start on the default
// scene (0.083 / 0.050 against 0.086 / 0.055), where the solver's own loss prefers the other.
TEST(Lbfgs, MidSizedGridsKeepTheBetterOfTwoStarts) {
  TempDir dir;
  for (const char* example : {"single", "default"}) {
    Scene scene = loadScene(writeExample(example, dir.file(example)), solverCatalog());
    scene.object.nx = scene.object.ny = 80;
    const std::vector<Target> targets = loadTargets(scene);
    // The starts are scored on the grid the solve works on (LbfgsOptions::supersample).
    const std::vector<Target> fine = finerTargets(targets, LbfgsOptions{}.supersample);
    auto meanError = [&](LbfgsOptions::Start start) {
      LbfgsOptions opts;
      opts.start = start;
      double sum = 0;
      for (double e : modelRelL2(scene, fine, solveLbfgs(scene, targets, opts))) sum += e;
      return sum / double(targets.size());
    };
    const double best = meanError(LbfgsOptions::Start::Best);
    const double direct = meanError(LbfgsOptions::Start::Direct);
    const double half = meanError(LbfgsOptions::Start::HalfGrid);
    EXPECT_NE(direct, half) << example;
    EXPECT_NEAR(best, std::min(direct, half), 1e-12) << example << ": " << direct << ", " << half;
  }
}

// Jittered starts (solver.start_jitter) are deterministic and lead elsewhere; restarts keep the
// best of the straight start and the jittered ones, so never a worse model image. Measured
// (docs/solvers.md): a +-0.01 jitter moves the single star at 128^2 from 0.045 to 0.018.
TEST(Lbfgs, JitteredStartsAreDeterministicAndRestartsKeepTheBest) {
  TempDir dir;
  Scene scene = loadScene(writeExample("single", dir.file("scene")), solverCatalog());
  scene.object.nx = scene.object.ny = 48;
  const std::vector<Target> targets = loadTargets(scene);
  auto solve = [&](double jitter, int restarts) {
    LbfgsOptions opts;
    opts.start_jitter = jitter;
    opts.restarts = restarts;
    return solveLbfgs(scene, targets, opts);
  };
  const DirectionField plain = solve(0, 0), jittered = solve(0.01, 0);
  EXPECT_EQ(jittered.dirs, solve(0.01, 0).dirs);
  EXPECT_NE(jittered.dirs, plain.dirs);
  // The starts are scored on the receiver's own grid: the fast model's image on the grid the
  // solve works on (LbfgsOptions::supersample times finer), area-averaged back to it, as the
  // target is.
  const int f = LbfgsOptions{}.supersample;
  const std::vector<Target> fine = finerTargets(targets, f);
  auto receiverGridError = [&](const DirectionField& field) {
    const Illumination light = illuminate(scene.object, scene.designLight());
    const FacetField facets =
        facetsFromDirections(scene.object, light, field.dirs, scene.referenceZ());
    const Image render = fastModel(facets, light, scene.object.ior, receiversOf(fine))[0];
    const int w = render.width / f, h = render.height / f;
    return compareImages(resample(render, w, h), resample(fine[0].pmf, w, h), 1.0).rel_l2;
  };
  const double e_plain = receiverGridError(plain);
  const double e_best = receiverGridError(solve(0, 2));
  EXPECT_LE(e_best, e_plain + 1e-12) << e_plain;
  // The report names the scores compared and the one kept: the lowest, the kept solve's error.
  LbfgsOptions opts;
  opts.restarts = 2;
  LbfgsReport rep;
  solveLbfgs(scene, targets, opts, &rep);
  ASSERT_EQ(rep.start_scores.size(), 3u);
  EXPECT_NEAR(rep.start_scores[0], e_plain, 1e-12);
  EXPECT_EQ(rep.start_kept, int(std::min_element(rep.start_scores.begin(), rep.start_scores.end()) -
                                rep.start_scores.begin()));
  EXPECT_NEAR(rep.start_scores[size_t(rep.start_kept)], e_best, 1e-12);
}

// A restart moves its start by 0.01 beyond solver.start_jitter's move, whatever that move: with
// no iterations the solves stay at their starts, and a start moved by 1e-12 restarts where an
// unmoved one does (its restarts were moved by start_jitter alone, so by 1e-12, and scored as
// the straight start did: the measure of the design's jitter then compared different solvers).
TEST(Lbfgs, RestartsMoveAsFarWhateverTheStartJitter) {
  TempDir dir;
  Scene scene = loadScene(writeExample("single", dir.file("scene")), solverCatalog());
  scene.object.nx = scene.object.ny = 32;
  const std::vector<Target> targets = loadTargets(scene);
  auto scores = [&](double jitter) {
    LbfgsOptions opts;
    opts.iterations = 0;
    opts.restarts = 2;
    opts.start_jitter = jitter;
    LbfgsReport rep;
    solveLbfgs(scene, targets, opts, &rep);
    return rep.start_scores;
  };
  const std::vector<double> plain = scores(0), moved = scores(1e-12);
  ASSERT_EQ(plain.size(), 3u);
  ASSERT_EQ(moved.size(), 3u);
  for (size_t r = 0; r < 3; ++r) EXPECT_NEAR(moved[r], plain[r], 1e-9 * plain[r]) << r;
  for (size_t r = 1; r < 3; ++r) EXPECT_GT(std::abs(moved[r] - moved[0]), 1e-4 * moved[0]) << r;
}

TEST(Lbfgs, SameDirectionsOnOneAndTwoThreads) {
  TempDir dir;
  const std::string scene_path = writeExample("default", dir.file("scene"));
  const Scene scene = loadScene(scene_path, solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  auto run = [&](int threads) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    return solveLbfgs(scene, targets, {});
  };
  const DirectionField a = run(1), b = run(2);
  ASSERT_EQ(a.dirs.size(), b.dirs.size());
  for (size_t c = 0; c < a.dirs.size(); ++c) {
    ASSERT_EQ(a.dirs[c].x, b.dirs[c].x) << c;
    ASSERT_EQ(a.dirs[c].y, b.dirs[c].y) << c;
  }
}

// With solver.placement the receivers' moves are variables too: their gradient is exact,
// the solve is the same on any thread count, every move stays within its bounds, and on the
// four bars (whose patterns no direction field serves well at their own distances) moving
// the screens lowers the loss.
TEST(Lbfgs, ReceiverPlacementGradientBoundsDeterminismAndGain) {
  TempDir dir;
  Scene scene = loadScene(writeExample("four-bars", dir.file("scene")), solverCatalog());
  scene.object.nx = scene.object.ny = 24;
  const std::vector<Target> targets = loadTargets(scene);
  LbfgsOptions opts;
  opts.place_receivers = true;
  const size_t n = 24 * 24, nk = targets.size();
  Rng rng(9);
  std::vector<double> s(2 * n + 3 * nk);
  for (double& v : s) v = 0.4 * (2 * rng.uniform() - 1);
  std::vector<double> g;
  lbfgsFinestLoss(scene, targets, opts, s, g);
  ASSERT_EQ(g.size(), s.size());
  int agreeing = 0;
  for (size_t i = 2 * n; i < s.size(); ++i) {
    const double fd = centralDifference(scene, targets, opts, s, i);
    agreeing += std::abs(fd - g[i]) <= 1e-4 * std::max(1.0, std::abs(g[i])) + 1e-9;
  }
  EXPECT_GE(agreeing, int(3 * nk) - 1) << agreeing << " of " << 3 * nk;

  auto run = [&](int threads, bool place, LbfgsReport& rep) {
    tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
    LbfgsOptions o;
    o.place_receivers = place;
    return solveLbfgs(scene, targets, o, &rep);
  };
  LbfgsReport r1, r2, r0;
  const DirectionField a = run(1, true, r1), b = run(2, true, r2);
  run(2, false, r0);
  for (size_t c = 0; c < a.dirs.size(); ++c) ASSERT_EQ(a.dirs[c].x, b.dirs[c].x) << c;
  ASSERT_EQ(r1.receiver_moves.size(), nk);
  for (size_t k = 0; k < nk; ++k) {
    const Receiver& rc = targets[k].receiver;
    for (size_t j = 0; j < 3; ++j) EXPECT_EQ(r1.receiver_moves[k][j], r2.receiver_moves[k][j]);
    EXPECT_LE(std::abs(r1.receiver_moves[k][0]), 0.15 * rc.w);
    EXPECT_LE(std::abs(r1.receiver_moves[k][1]), 0.15 * rc.h);
    EXPECT_LE(std::abs(r1.receiver_moves[k][2]), 0.2 * (rc.z - scene.referenceZ()));
  }
  EXPECT_TRUE(r0.receiver_moves.empty());
  EXPECT_LT(r1.loss_per_level.back(), 0.9 * r0.loss_per_level.back());
}

TEST(Lbfgs, HalvesTheJointPmfErrorOnTheDefaultScene) {
  TempDir dir;
  const Scene scene = loadScene(writeExample("default", dir.file("scene")), solverCatalog());
  const std::vector<Target> targets = loadTargets(scene);
  std::vector<Receiver> rs;
  for (const Target& t : targets) rs.push_back(t.receiver);
  const DirectionField lb = solveLbfgs(scene, targets, {});
  const DirectionField jp = solveJointPmf(scene, targets, buildCandidates(scene, rs), {true, 1});
  const std::vector<double> e_lb = modelRelL2(scene, targets, lb),
                            e_jp = modelRelL2(scene, targets, jp);
  for (size_t k = 0; k < targets.size(); ++k)
    EXPECT_LT(e_lb[k], 0.5 * e_jp[k]) << targets[k].receiver.name;
}

}  // namespace
}  // namespace caustica
