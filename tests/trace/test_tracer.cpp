// The tracer against known physics: slab transmission, prism deflection, total internal
// reflection, flux conservation, no self-intersections, noise, determinism.
#include <gtest/gtest.h>
#include <tbb/global_control.h>

#include <cmath>
#include <sstream>

#include "core/error.h"
#include "core/rng.h"
#include "examples/examples.h"
#include "geometry/facets.h"
#include "geometry/solid.h"
#include "image/targets.h"
#include "metrics/metrics.h"
#include "optics/optics.h"
#include "pipeline/outputs.h"
#include "scene/illumination.h"
#include "scene/scene.h"
#include "solver/fast_model.h"
#include "solver/pillbox.h"
#include "solver/registry.h"
#include "test_util.h"
#include "trace/beam_shadows.h"
#include "trace/coverage.h"
#include "trace/tracer.h"
#include "trace/vertical_hits.h"

namespace caustica {
namespace {

using testing::makeBox;

Receiver square(const std::string& name, double z, double size, int res) {
  Receiver r;
  r.name = name;
  r.z = z;
  r.w = r.h = size;
  r.res_x = r.res_y = res;
  return r;
}

TraceOptions options(double w, double h, int n, int spp) {
  TraceOptions o;
  o.width = w;
  o.height = h;
  o.nx = o.ny = n;
  o.rays_per_cell = spp;
  o.ior = 1.49;
  return o;
}

/// The flux-weighted mean x (mm) of a render on receiver `r`; `sum` receives its total flux.
double meanX(const Image& img, const Receiver& r, double& sum) {
  double sx = 0;
  sum = 0;
  for (int y = 0; y < img.height; ++y)
    for (int x = 0; x < img.width; ++x) {
      double wx, wy;
      r.toWorld(x + 0.5, y + 0.5, wx, wy);
      sum += img.at(x, y);
      sx += img.at(x, y) * wx;
    }
  return sx / sum;
}

double budgetGap(const FluxBudget& b) {
  return b.entered + b.roulette -
         (b.reflected_back + b.forward + b.trapped + b.negligible + b.lost_in_glass + b.absorbed);
}

// Light leaving the bounding box away from it needs no Embree call, nor does a vertical ray.
// Through a flat slab at normal incidence, with branches under 0.1% of a ray dropped, every
// path is four rays inside or towards the glass (launch, up, down, up) and four leaving it
// (the back's reflection, the front's transmission, the back's transmission of the first
// internal reflection, the front's of the second): the four that leave are decided from the
// box alone, the four others by the plan grid (all vertical), and the light is the
// two-interface Fresnel fraction up to the dropped 0.0064%.
TEST(Tracer, RaysLeavingTheBoxAndVerticalRaysAreDecidedWithoutEmbree) {
  Tracer tracer(makeBox(20, 20, 5));
  TraceOptions o = options(20, 20, 16, 4);
  o.min_flux = 1e-3;
  const TraceResult res = tracer.trace({square("slab", 30, 20, 16)}, o);
  EXPECT_EQ(res.culled_segments, 4 * res.paths);
  EXPECT_EQ(res.vertical_segments, 4 * res.paths);
  EXPECT_EQ(res.segments, 0u);
  EXPECT_NEAR(res.budget.forward, slabTransmission(o.ior), 1e-4);
  EXPECT_EQ(res.self_hits, 0u);
}

// The plan grid's answer for vertical rays is Embree's: on random heightfield solids (facets
// and walls, closed by buildSolid) and random triangle soups, up and down from random points,
// the same triangle (where no other lies within 1e-5 mm of the ray in plan) and the same
// distance; and on the solids, whose plan is covered twice everywhere (front and back), no
// ray through the aperture misses, even one on a shared edge or vertex of the grid.
TEST(VerticalHits, AgreeWithEmbreeAndLeaveNoGaps) {
  Rng rng(11);
  int compared = 0, on_edges = 0;
  for (int trial = 0; trial < 24; ++trial) {
    TriMesh mesh;
    const bool solid = trial % 2 == 0;
    const int n = 3 + trial % 7;
    if (solid) {
      FacetField f;
      f.nx = n;
      f.ny = n + 1;
      f.width = 10;
      f.height = 11;
      for (int c = 0; c < f.nx * f.ny; ++c) {
        f.z0.push_back(3 + rng.uniform());
        f.a.push_back(0.4 * rng.uniform() - 0.2);
        f.b.push_back(0.4 * rng.uniform() - 0.2);
      }
      mesh = buildSolid(f);
    } else {
      for (int t = 0; t < 40; ++t) {
        for (int k = 0; k < 3; ++k)
          mesh.vertices.push_back(
              {10 * rng.uniform() - 5, 10 * rng.uniform() - 5, 10 * rng.uniform()});
        const uint32_t b = uint32_t(3 * t);
        mesh.triangles.push_back({b, b + 1, b + 2});
      }
    }
    Tracer tracer(mesh);
    std::vector<Vec3> verts;
    for (const Vec3& v : mesh.vertices) verts.push_back({float(v.x), float(v.y), float(v.z)});
    const VerticalHits hits(verts, mesh.triangles);
    for (int k = 0; k < 400; ++k) {
      // Solids: every fourth ray on a grid line or corner of the facets.
      double x = 10 * rng.uniform() - 5, y = 10 * rng.uniform() - 5;
      if (solid && k % 4 == 0) {
        x = -5 + 10.0 / n * double(rng.below(n + 1));
        y = -5.5 + 11.0 / (n + 1) * double(rng.below(n + 2));
        x = std::clamp(x, -4.999, 4.999);
        y = std::clamp(y, -5.499, 5.499);
        ++on_edges;
      }
      for (const bool up : {true, false}) {
        const Vec3 o{float(x), float(y), up ? -1.0 : 12.0};
        VerticalHits::Hit h;
        const bool hit = hits.nearest(o.x, o.y, o.z, up, h);
        uint32_t prim = UINT32_MAX;
        const double t = tracer.intersect(o, {0, 0, up ? 1.0 : -1.0}, &prim);
        if (solid) {
          EXPECT_TRUE(hit) << "trial " << trial << " at " << x << ", " << y;
        }
        // Near an edge in plan either neighbour is right: compare only clear of every edge.
        bool clear = true;
        for (const auto& tri : mesh.triangles)
          for (int e = 0; e < 3 && clear; ++e) {
            const Vec3 &a = verts[tri[e]], &b = verts[tri[(e + 1) % 3]];
            const double len = std::hypot(b.x - a.x, b.y - a.y);
            if (len == 0) continue;
            const double s = std::clamp(
                ((o.x - a.x) * (b.x - a.x) + (o.y - a.y) * (b.y - a.y)) / (len * len), 0.0, 1.0);
            clear = std::hypot(o.x - a.x - s * (b.x - a.x), o.y - a.y - s * (b.y - a.y)) > 1e-5;
          }
        if (!clear) continue;
        ++compared;
        ASSERT_EQ(hit, t >= 0) << "trial " << trial << " at " << x << ", " << y;
        if (!hit) continue;
        EXPECT_EQ(h.prim, prim) << "trial " << trial;
        EXPECT_NEAR(h.t, t, 1e-4) << "trial " << trial;
        const auto& tri = mesh.triangles[h.prim];
        const Vec3 p = verts[tri[0]] * (1 - h.u - h.v) + verts[tri[1]] * h.u + verts[tri[2]] * h.v;
        EXPECT_NEAR(p.x, o.x, 1e-9);
        EXPECT_NEAR(p.y, o.y, 1e-9);
        EXPECT_NEAR(std::abs(p.z - o.z), h.t, 1e-9);
      }
    }
  }
  EXPECT_GT(compared, 12000);
  EXPECT_GT(on_edges, 1000);
}

// A beam tilted in x runs sideways through a 5 mm slab by s = 5 tan(theta in glass): the strip
// of the back within s of the +x side sends its light into that side. Black sides absorb it
// (the back's transmitted fraction of s / width), and at most the front's reflection of the
// next strip besides; clear sides absorb nothing.
TEST(Tracer, BlackSidesAbsorbTheLightThatRunsOutThroughThem) {
  Tracer tracer(makeBox(20, 20, 5));
  TraceOptions o = options(20, 20, 32, 4);
  o.light.direction = normalize(Vec3{0.3, 0, 1});
  const Vec3 d = directionInGlass(o.light.direction, o.ior);
  const double strip = 5 * d.x / d.z / 20;
  const double cos_in = o.light.direction.z;
  const double t_back = 1 - fresnelReflectance(cos_in, d.z, 1.0, o.ior);
  const Receiver r = square("r", 30, 60, 32);
  EXPECT_EQ(tracer.trace({r}, o).budget.absorbed, 0.0);
  o.black_sides = true;
  const TraceResult res = tracer.trace({r}, o);
  const double r_front = fresnelReflectance(d.z, cos_in, o.ior, 1.0);
  EXPECT_GT(res.budget.absorbed, t_back * strip);
  EXPECT_LT(res.budget.absorbed, t_back * strip * (1 + r_front));
  EXPECT_NEAR(budgetGap(res.budget), 0.0, 1e-9);
}

TEST(Tracer, FlatSlabTransmitsTheTwoInterfaceFresnelFraction) {
  for (double ior : {1.33, 1.49, 1.8}) {
    Tracer tracer(makeBox(20, 20, 5));
    TraceOptions o = options(20, 20, 16, 4);
    o.ior = ior;
    o.min_flux = 1e-9;
    o.max_depth = 40;
    // The receiver shows a uniform square of the slab's size, in place.
    const Receiver r = square("slab", 30, 20, 16);
    TraceResult res = tracer.trace({r}, o);
    EXPECT_NEAR(res.budget.forward, slabTransmission(ior), 1e-3) << "ior " << ior;
    EXPECT_NEAR(res.budget.landed[0], slabTransmission(ior), 1e-3);
    EXPECT_NEAR(res.budget.reflected_back, 1 - slabTransmission(ior), 1e-3);
    const Image uniform(16, 16, 1.f);
    EXPECT_LT(compareImages(res.renders[0], uniform, res.budget.entered).rel_l2, 1e-3);
    EXPECT_EQ(res.self_hits, 0u);
  }
}

// Russian roulette keeps the light's mean: through the flat slab, whose internal reflections
// are faint branches (4%, then 0.16%, ... of a ray), the same two-interface transmission and
// the same uniform image as keeping every branch, with the segments of the faint branches cut
// to the few that survive; and the budget closes with the roulette's net gain counted.
TEST(Tracer, RouletteKeepsTheSlabsTransmissionWithFewerSegments) {
  Tracer tracer(makeBox(20, 20, 5));
  TraceOptions o = options(20, 20, 32, 16);
  o.min_flux = 1e-9;
  o.max_depth = 40;
  const Receiver r = square("slab", 30, 20, 16);
  const TraceResult all = tracer.trace({r}, o);
  o.roulette = 0.05;
  const TraceResult rr = tracer.trace({r}, o);
  EXPECT_NEAR(rr.budget.forward, slabTransmission(o.ior), 2e-4);
  EXPECT_NEAR(rr.budget.reflected_back, 1 - slabTransmission(o.ior), 2e-4);
  EXPECT_NEAR(budgetGap(rr.budget), 0.0, 1e-9);
  EXPECT_NE(rr.budget.roulette, 0.0);
  EXPECT_LT(std::abs(rr.budget.roulette), 1e-3);
  const Image uniform(16, 16, 1.f);
  EXPECT_LT(compareImages(rr.renders[0], uniform, rr.budget.entered).rel_l2, 2e-3);
  const uint64_t n_all = all.vertical_segments + all.culled_segments;
  const uint64_t n_rr = rr.vertical_segments + rr.culled_segments;
  EXPECT_LT(double(n_rr), 0.7 * double(n_all)) << n_rr << " against " << n_all;
}

TEST(Tracer, PrismSpotLandsWhereSnellsLawPutsIt) {
  for (double ior : {1.33, 1.49, 1.7})
    for (double alpha_deg : {5.0, 12.0, 20.0}) {
      const double alpha = alpha_deg * M_PI / 180;
      if (ior * std::sin(alpha) >= 1) continue;
      const double t = 10, dist = 200;
      Tracer tracer(makeBox(20, 20, t, std::tan(alpha)));
      TraceOptions o = options(20, 20, 32, 4);
      o.ior = ior;
      o.max_depth = 2;  // back face and top face only: the first-order spot
      const double phi = std::asin(ior * std::sin(alpha));
      const double expected_x = dist * std::tan(phi - alpha);  // mean exit x is 0
      Receiver r = square("spot", t + dist, 200, 1000);
      TraceResult res = tracer.trace({r}, o);
      const Image& img = res.renders[0];
      double sum = 0;
      const double mean_x = meanX(img, r, sum);
      ASSERT_GT(sum, 0.5);
      EXPECT_NEAR(mean_x, expected_x, 1e-3 * dist) << "ior " << ior << " alpha " << alpha_deg;
    }
}

/// sqrt(sum (a - b)^2 / sum b^2) over two equal-sized images.
double relL2(const std::vector<double>& a, const std::vector<double>& b) {
  double num = 0, den = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    num += (a[i] - b[i]) * (a[i] - b[i]);
    den += b[i] * b[i];
  }
  return std::sqrt(num / den);
}

std::vector<double> pixelsOf(const Image& img) { return {img.pixels.begin(), img.pixels.end()}; }

/// `img` scaled to unit sum.
std::vector<double> unitSum(std::vector<double> img) {
  double sum = 0;
  for (double v : img) sum += v;
  for (double& v : img) v /= sum;
  return img;
}

// A flat slab under a point light throws the aperture's shadow, magnified: each ray from the
// lamp crosses the slab (shifted sideways in the glass, leaving in its own direction) and
// carries the light's flux at that point times the slab's Fresnel transmission at its angle.
// The expected image integrates that map in closed form over a dense grid of the aperture.
TEST(Tracer, PointLightThroughASlabThrowsTheMagnifiedShadow) {
  const double w = 20, t = 5, ior = 1.49, depth = 100, dist = 100;
  Light lamp;
  lamp.kind = Light::Kind::Point;
  lamp.position = {0, 0, -depth};
  const Receiver r = square("shadow", t + dist, 60, 32);
  std::vector<double> expected(size_t(r.res_x) * r.res_y, 0.0);
  double sent = 0, edge = 0;
  constexpr int kDense = 1600;
  for (int j = 0; j < kDense; ++j)
    for (int i = 0; i < kDense; ++i) {
      const double x = -w / 2 + (i + 0.5) * w / kDense, y = -w / 2 + (j + 0.5) * w / kDense;
      const Light::Ray ray = lamp.sampleAt(x, y, 0.5, 0.5);
      const Vec3 g = directionInGlass(ray.direction, ior);
      const double ex = x + t * g.x / g.z, ey = y + t * g.y / g.z;
      const double lx = ex + dist * ray.direction.x / ray.direction.z;
      const double ly = ey + dist * ray.direction.y / ray.direction.z;
      if (i == kDense - 1 && j == kDense / 2) edge = lx;
      const double refl = fresnelReflectance(ray.direction, Vec3{0, 0, -1}, 1.0, ior);
      sent += ray.weight;
      int col, row;
      if (r.pixelOf(lx, ly, col, row))
        expected[size_t(row) * r.res_x + col] += ray.weight * (1 - refl) / (1 + refl);
    }
  for (double& v : expected) v /= sent;
  // The shadow's edge where paraxial optics puts it: magnified by (depth + t / ior + dist) /
  // depth about the lamp's foot.
  EXPECT_NEAR(edge, w / 2 * (depth + t / ior + dist) / depth, 0.005 * w);

  // The slab is wider than the lit aperture: no ray leaves through (or reflects totally off)
  // its sides, which the closed form leaves out.
  Tracer tracer(makeBox(1.5 * w, 1.5 * w, t));
  TraceOptions o = options(w, w, 64, 64);
  o.ior = ior;
  o.light = lamp;
  o.min_flux = 1e-9;
  const TraceResult res = tracer.trace({r}, o);
  double landed = 0;
  for (double v : expected) landed += v;
  EXPECT_NEAR(res.budget.landed[0], landed, 2e-3);
  const double e = relL2(pixelsOf(res.renders[0]), expected);
  std::printf("point light through a slab: rel_l2 %.4f against the closed form\n", e);
  EXPECT_LT(e, 0.03);
}

// The sun is a disc: a prism's Snell spot under it is the spot of its centre blurred by the
// disc's image, the source's angular diameter times the distance (plus the glass's apparent
// thickness, thickness / ior), which is the blur the solvers model (scene/illumination.h).
TEST(Tracer, DiscSourceBlursThePrismSpotByTheSourcesImage) {
  const double w = 20, t = 10, ior = 1.49, dist = 200, alpha = 12 * M_PI / 180;
  const double slope = std::tan(alpha);
  const Receiver r = square("spot", t + dist, 100, 50);
  // The central direction's first-order spot: straight into the back face, out of the top.
  std::vector<double> spot(size_t(r.res_x) * r.res_y, 0.0);
  const Vec3 top = normalize(Vec3{-slope, 0, 1});
  constexpr int kDense = 1200;
  for (int j = 0; j < kDense; ++j)
    for (int i = 0; i < kDense; ++i) {
      const double x = -w / 2 + (i + 0.5) * w / kDense, y = -w / 2 + (j + 0.5) * w / kDense;
      const double z = t + slope * x;
      const auto out = refract(Vec3{0, 0, 1}, -top, ior, 1.0);
      ASSERT_TRUE(out.has_value());
      const double travel = (t + dist - z) / out->z;
      int col, row;
      if (r.pixelOf(x + travel * out->x, y + travel * out->y, col, row))
        spot[size_t(row) * r.res_x + col] += 1.0;
    }
  Light sun;
  sun.angular_diameter_deg = 3;  // six suns: a blur of many pixels
  const double blur = sun.angularDiameter() * (dist + t / ior);
  std::vector<double> expected = spot;
  convolve(expected, r.res_x, r.res_y, pillbox(blur / r.pixelWidth()));

  Tracer tracer(makeBox(w, w, t, slope));
  TraceOptions o = options(w, w, 64, 64);
  o.ior = ior;
  o.light = sun;
  o.max_depth = 2;  // back face and top face only: the first-order spot
  const TraceResult res = tracer.trace({r}, o);
  const std::vector<double> traced = unitSum(pixelsOf(res.renders[0]));
  const double e = relL2(traced, unitSum(expected));
  std::printf("disc source through a prism: rel_l2 %.4f against the blurred Snell spot\n", e);
  EXPECT_LT(e, 0.08);
  // Without the blur the spot is far off: the test can tell.
  EXPECT_GT(relL2(traced, unitSum(spot)), 0.3);
}

// A mirror: the light comes down onto the tilted top and leaves along the reflection law,
// (0, 0, -1) turned into (-sin 2a, 0, cos 2a), all of it (an ideal mirror).
TEST(Tracer, TiltedMirrorPutsItsSpotWhereTheReflectionLawSays) {
  for (double alpha_deg : {4.0, 10.0, 17.0}) {
    const double alpha = alpha_deg * M_PI / 180, t = 10, dist = 200;
    Tracer tracer(makeBox(20, 20, t, std::tan(alpha)));
    TraceOptions o = options(20, 20, 32, 4);
    o.surface = Surface::Mirror;
    o.light.direction = {0, 0, -1};
    const Receiver r = square("spot", t + dist, 400, 800);
    const TraceResult res = tracer.trace({r}, o);
    const Image& img = res.renders[0];
    double sum = 0;
    const double mean_x = meanX(img, r, sum);
    EXPECT_NEAR(sum, 1.0, 1e-6) << "an ideal mirror reflects everything";
    EXPECT_NEAR(mean_x, -dist * std::tan(2 * alpha), 2e-3 * dist) << alpha_deg;
    EXPECT_EQ(res.budget.absorbed, 0.0);
    EXPECT_NEAR(budgetGap(res.budget), 0.0, 1e-12);
  }
}

// A step in a mirror: light travelling towards -x down onto a block whose right half is
// h lower meets the step's wall directly over a strip h tan(theta) wide, and the light the
// low half reflects within h tan(theta) of the step meets it on the way up: 2 h tan(theta) / W
// of the light. Travelling towards +x, the light never meets the wall (it faces away).
TEST(Tracer, MirrorStepShadesItsNeighbourAsGeometrySays) {
  const double w = 20, h = 2, tan_theta = 0.4;
  FacetField f;
  f.nx = 2;
  f.ny = 1;
  f.width = w;
  f.height = w;
  f.z0 = {6, 6 - h};
  f.a = {0, 0};
  f.b = {0, 0};
  Tracer tracer(buildSolid(f));
  for (double sign : {-1.0, 1.0}) {
    TraceOptions o = options(w, w, 64, 16);
    o.surface = Surface::Mirror;
    o.light.direction = normalize(Vec3{sign * tan_theta, 0, -1});
    const TraceResult res = tracer.trace({square("far", 300, 2000, 16)}, o);
    const double expected = sign < 0 ? 2 * h * tan_theta / w : 0.0;
    EXPECT_NEAR(res.budget.wall_hits, expected, 0.01) << "travelling " << sign;
    EXPECT_NEAR(budgetGap(res.budget), 0.0, 1e-9);
  }
}

TEST(Tracer, NoLightLeavesTheTopPastTheCriticalAngle) {
  const double ior = 1.49;
  const double critical = std::asin(1 / ior);
  for (double alpha : {critical + 0.02, critical + 0.2}) {
    Tracer tracer(makeBox(20, 20, 20, std::tan(alpha)));
    TraceOptions o = options(20, 20, 16, 4);
    o.max_depth = 2;  // enter through the back, then meet the top
    TraceResult res = tracer.trace({square("top", 60, 400, 64)}, o);
    EXPECT_EQ(res.budget.forward, 0.0) << "alpha " << alpha;
    EXPECT_GT(res.budget.trapped, 0.9);
  }
  // Just below it, light does get out.
  Tracer tracer(makeBox(20, 20, 20, std::tan(critical - 0.02)));
  TraceOptions o = options(20, 20, 16, 4);
  o.max_depth = 2;
  EXPECT_GT(tracer.trace({square("top", 60, 400, 64)}, o).budget.forward, 0.1);
}

/// A faceted open sheet with random tilts up to `max_slope`.
FacetField randomFacets(uint64_t seed, int n, double size, double max_slope) {
  FacetField f;
  f.nx = f.ny = n;
  f.width = f.height = size;
  Rng rng(seed);
  for (int c = 0; c < n * n; ++c) {
    f.z0.push_back(5 + 0.2 * rng.uniform());
    f.a.push_back(max_slope * (2 * rng.uniform() - 1));
    f.b.push_back(max_slope * (2 * rng.uniform() - 1));
  }
  return f;
}

/// The lights the budget and determinism tests go through: parallel, the sun's disc, a point
/// lamp and an LED's disc.
std::vector<Light> everyKindOfLight() {
  Light parallel, sun, lamp, led;
  sun.angular_diameter_deg = 0.53;
  lamp.kind = led.kind = Light::Kind::Point;
  lamp.position = {3, -2, -150};
  led.position = {0, 0, -80};
  led.diameter = 5;
  return {parallel, sun, lamp, led};
}

TEST(Tracer, FluxBudgetSumsToTheEnteredFlux) {
  for (uint64_t seed = 1; seed <= 8; ++seed) {
    const FacetField f = randomFacets(seed, 12, 30, 0.6);
    for (bool inside : {false, true}) {
      const TriMesh sheet = facetSheet(f);
      Tracer tracer(inside ? sheet : makeBox(30, 30, 5, 0.3));
      TraceOptions o = options(30, 30, 12, 5);
      o.light = everyKindOfLight()[seed % 4];
      o.start_inside = inside;
      o.max_depth = 3 + int(seed % 4);
      o.min_flux = 1e-3;
      o.roulette = seed % 2 ? 0.05 : 0.0;
      TraceResult res = tracer.trace({square("a", 50, 60, 32), square("b", 90, 30, 16)}, o);
      const FluxBudget& b = res.budget;
      EXPECT_NEAR(b.incident, b.missed + b.entered, 1e-12);
      EXPECT_NEAR(budgetGap(b), 0.0, 1e-6 * b.entered) << "seed " << seed;
      EXPECT_LE(b.landed[0], b.forward + 1e-12);
    }
  }
}

TEST(Tracer, RestartedRaysNeverReHitTheirOwnTriangle) {
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const FacetField f = randomFacets(100 + seed, 24, 10 + 200 * (seed % 3), 0.8);
    Tracer tracer(facetSheet(f));
    TraceOptions o = options(f.width, f.height, 24, 4);
    o.start_inside = true;
    o.seed = seed;
    TraceResult res = tracer.trace({square("r", 400, 2000, 8)}, o);
    EXPECT_EQ(res.self_hits, 0u) << "seed " << seed;
    EXPECT_GT(res.segments, res.paths);
  }
}

TEST(Tracer, NoiseFallsWithMoreRaysPerCell) {
  Tracer tracer(makeBox(20, 20, 5));
  const Image uniform(29, 29, 1.f);
  double previous = 1e9;
  for (int spp : {1, 4, 16, 64}) {
    // 8x8 cells over 29x29 pixels: strata never align with pixels, so jitter shows as noise.
    TraceOptions o = options(20, 20, 8, spp);
    TraceResult res = tracer.trace({square("u", 30, 20, 29)}, o);
    const double e = compareImages(res.renders[0], uniform, res.budget.entered).rel_l2;
    EXPECT_LT(e, previous) << spp << " rays per cell";
    previous = e;
  }
}

// A slab lights its receiver uniformly: all of a render's rel_l2 against the uniform target is
// Monte Carlo noise, so the noise floor from the two half-ray images must match it, and fall as
// 1 / sqrt(rays).
TEST(Tracer, NoiseFloorMeasuresTheNoise) {
  Tracer tracer(makeBox(20, 20, 5));
  const Image uniform(29, 29, 1.f);
  double first = 0;
  for (int spp : {4, 16, 64, 256}) {
    TraceResult res = tracer.trace({square("u", 30, 20, 29)}, options(20, 20, 8, spp));
    ASSERT_EQ(res.half.size(), 1u);
    const double rel = compareImages(res.renders[0], uniform, res.budget.entered).rel_l2;
    const double noise = noiseFloor(res.renders[0], res.half[0], uniform);
    EXPECT_GT(noise, 0.6 * rel) << spp;
    EXPECT_LT(noise, 1.5 * rel) << spp;
    if (spp == 4) first = noise;
    if (spp == 256) {
      EXPECT_NEAR(noise / first, 1.0 / 8.0, 0.5 / 8.0);  // sqrt(64) = 8
    }
  }
}

TEST(Tracer, OneAndTwoThreadsGiveIdenticalImages) {
  const FacetField f = randomFacets(5, 32, 20, 0.5);
  Tracer tracer(facetSheet(f));
  TraceOptions o = options(20, 20, 32, 9);
  o.start_inside = true;
  auto run = [&](int threads) {
    tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
    return tracer.trace({square("a", 80, 40, 64)}, o);
  };
  for (const DirectLight direct : {DirectLight::Traced, DirectLight::Exact})
    for (const Light& light : everyKindOfLight()) {
      o.light = light;
      o.direct = direct;
      o.roulette = direct == DirectLight::Exact ? 0.05 : 0.1;
      const TraceResult a = run(1), b = run(2);
      EXPECT_EQ(a.renders[0].pixels, b.renders[0].pixels);
      EXPECT_EQ(a.context[0].pixels, b.context[0].pixels);
      EXPECT_EQ(a.budget.forward, b.budget.forward);
      EXPECT_EQ(a.segments, b.segments);
    }
}

// Embree's scene is built by the tracer's first use, at low quality where that use traces
// fewer rays than the mesh has triangles and high elsewhere: each build gives the same images
// on one thread as on two (the test above builds once, on one thread).
TEST(Tracer, EitherBuildOfTheSceneGivesTheSameImagesOnAnyThreadCount) {
  const TriMesh sheet = facetSheet(randomFacets(7, 64, 20, 0.5));
  ASSERT_GT(sheet.triangles.size(), 2 * 32 * 32 * 1);   // 1 ray a cell: a low build
  ASSERT_LT(sheet.triangles.size(), 2 * 32 * 32 * 64);  // 64: a high one
  for (const int spp : {1, 64}) {
    TraceOptions o = options(20, 20, 32, spp);
    o.start_inside = true;
    o.direct = DirectLight::Traced;
    auto run = [&](int threads) {
      tbb::global_control gc(tbb::global_control::max_allowed_parallelism, threads);
      const Tracer tracer(sheet);
      return tracer.trace({square("a", 80, 40, 64)}, o);
    };
    const TraceResult a = run(1), b = run(2);
    EXPECT_EQ(a.renders[0].pixels, b.renders[0].pixels) << spp;
    EXPECT_EQ(a.budget.forward, b.budget.forward) << spp;
    EXPECT_EQ(a.segments, b.segments) << spp;
    EXPECT_GT(a.budget.forward, 0.5) << spp;
  }
}

/// ||a / sum(a) - b / sum(b)|| / ||b / sum(b)||: how far two renders differ in shape.
double shapeDistance(const Image& a, const Image& b) {
  const double sa = a.sum(), sb = b.sum();
  double num = 0, den = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) {
    const double d = a.pixels[i] / sa - b.pixels[i] / sb, t = b.pixels[i] / sb;
    num += d * d;
    den += t * t;
  }
  return std::sqrt(num / den);
}

// The exact direct light is the expectation of the traced one. Steep random facets on tall
// random steps throw beams into their neighbours' walls (closed solids, 14-16% of the flux
// meets a wall) and facets (open sheets, mirrors), so the correction for intercepted beams is
// exercised (without it the flux is 5% too high); at the same rays, the two renders agree
// within their noise, with the same flux. A mirror's beams are the light coming down,
// reflected once by a front triangle.
TEST(Tracer, ExactDirectLightIsTheTracedLight) {
  for (uint64_t seed = 1; seed <= 3; ++seed) {
    FacetField f = randomFacets(seed, 16, 20, 0.5);
    Rng rng(seed);
    for (double& z : f.z0) z += 2.0 * rng.uniform();  // tall steps, to intercept many beams
    for (int kind = 0; kind < 9; ++kind) {
      const bool inside = kind == 1 || kind == 5, mirror = kind == 2 || kind == 3;
      const bool slanted = kind == 3, lamp = kind >= 4;  // lamp: the control variate
      Tracer tracer(inside ? facetSheet(f) : buildSolid(f));
      TraceOptions o = options(20, 20, 16, 256);
      o.start_inside = inside;
      o.seed = seed;
      if (kind == 4 || kind == 5 || kind == 7) {  // a lamp off the axis and near: rays up to 14°
        o.light.kind = Light::Kind::Point;        // off the axis
        o.light.position = {15, -8, -60};
        if (kind == 7) o.light.diameter = 12;  // an LED's die: a source with a size
      }
      if (kind == 6) o.light.direction = normalize(Vec3{0.2, -0.1, 1});  // a slanted beam
      if (kind == 8) o.light.angular_diameter_deg = 4;  // a sun eight times the real one's size
      if (mirror) {
        o.surface = Surface::Mirror;
        // At a slant, the taller facets shade their neighbours: the rays take that back.
        o.light.direction = slanted ? normalize(Vec3{0.3, -0.15, -1}) : Vec3{0, 0, -1};
      }
      const std::vector<Receiver> rs{square("near", 25, 40, 32), square("far", 120, 90, 24)};
      o.direct = DirectLight::Traced;
      const TraceResult traced = tracer.trace(rs, o);
      o.direct = DirectLight::Exact;
      const TraceResult exact = tracer.trace(rs, o);
      ASSERT_FALSE(traced.direct_exact || traced.direct_control);
      ASSERT_EQ(exact.direct_exact, !lamp);
      ASSERT_EQ(exact.direct_control, lamp);
      if (!lamp) {
        EXPECT_GT(exact.direct_flux, 0.5);
      }
      if (!inside) {
        EXPECT_GT(traced.budget.wall_hits, mirror ? 0.02 : 0.1) << "the walls must intercept beams";
      }
      for (size_t k = 0; k < rs.size(); ++k) {
        const Image& a = traced.renders[k];
        const Image& b = exact.renders[k];
        const double na = noiseFloor(a, traced.half[k], a), nb = noiseFloor(b, exact.half[k], b);
        const char* what = slanted     ? " slanted mirror "
                           : mirror    ? " mirror "
                           : kind == 5 ? " sheet under a lamp "
                           : kind == 6 ? " solid, slanted beam "
                           : kind == 7 ? " solid under an LED "
                           : kind == 8 ? " solid under a wide sun "
                           : lamp      ? " solid under a lamp "
                           : inside    ? " sheet "
                                       : " solid ";
        const std::string where = "seed " + std::to_string(seed) + what + rs[k].name;
        EXPECT_LT(shapeDistance(b, a), 3.0 * std::hypot(na, nb)) << where;
        EXPECT_NEAR(b.sum(), a.sum(), 0.003 * a.sum()) << where;
        // The take-back can outweigh the exact light in a pixel (noise): never below zero.
        for (const Image* img : {&b, &exact.half[k], &exact.context[k]})
          EXPECT_GE(*std::min_element(img->pixels.begin(), img->pixels.end()), 0.f) << where;
      }
    }
  }
}

// Where walls intercept little, as on a designed object, the exact direct light leaves a
// fraction of the noise at the same rays: under parallel light 0.033-0.046 of it, with the
// walls' shadows on the beams exact (BeamShadows; 0.063-0.083 where the rays took back what
// the walls intercept).
TEST(Tracer, ExactDirectLightLeavesLittleNoise) {
  for (uint64_t seed = 1; seed <= 6; ++seed) {
    const FacetField f = randomFacets(seed, 16, 20, 0.3);
    Tracer tracer(buildSolid(f));
    TraceOptions o = options(20, 20, 16, 16);
    o.seed = seed;
    const bool lamp = seed > 3;
    if (lamp) {  // the control variate
      o.light.kind = Light::Kind::Point;
      o.light.position = {-5, 3, -300};
    }
    const std::vector<Receiver> rs{square("r", 60, 40, 32)};
    o.direct = DirectLight::Traced;
    const TraceResult traced = tracer.trace(rs, o);
    o.direct = DirectLight::Exact;
    const TraceResult exact = tracer.trace(rs, o);
    const double na = noiseFloor(traced.renders[0], traced.half[0], traced.renders[0]);
    const double nb = noiseFloor(exact.renders[0], exact.half[0], exact.renders[0]);
    // Under a lamp the rays that cross a wall inside the glass (a strip along each wall, as wide
    // as its height times the ray's slope there) stay noisy: these random steps are much
    // taller than a design's (the lamp example's STL at 16 rays: 0.0058 against 0.072).
    EXPECT_LT(nb, (lamp ? 0.4 : 0.06) * na) << "seed " << seed << ": " << nb << " against " << na;
  }
}

// Aslant light: a facet tilted towards it catches more of it, one tilted away less, by the
// catchment 1 - (a d_x + b d_y) / d_z (optics/interaction.h). Equal facets tilted away from the
// light make a sawtooth whose every step is a gap the light passes through, so the sheet
// catches the catchment of what a level sheet at the same height catches (the light launched
// near one side misses both alike): the fast model against Embree's trace, for two lights.
// Without the catchment the model reads 7% and 9% too much. (A mirror's sawtooth is no such
// known answer: where its steps let the light in, the light it reflects leaves towards the
// next step, and part of it meets that step.)
TEST(Tracer, TiltedFacetsCatchAslantLightAsTheFastModelSays) {
  constexpr int n = 64;
  constexpr double size = 20;
  auto sheet = [&](double a, double b) {
    FacetField f;
    f.nx = f.ny = n;
    f.width = f.height = size;
    f.z0.assign(size_t(n) * n, 5.0);
    f.a.assign(size_t(n) * n, a);
    f.b.assign(size_t(n) * n, b);
    return f;
  };
  for (const Vec3 dir : {Vec3{0.3, 0.1, 1}, Vec3{-0.15, 0.35, 1}}) {
    ObjectSpec obj;
    obj.width = obj.height = size;
    obj.nx = obj.ny = n;
    obj.thickness = 5;
    Light light;
    light.direction = normalize(dir);
    const Illumination il = illuminate(obj, light);
    // Slopes along the light's run over the plane: every step between facets faces away from it.
    const Vec3& d = il.cells[0].d_in;
    const double a = 0.25 * std::copysign(1.0, d.x), b = 0.25 * std::copysign(1.0, d.y);
    const double expected = catchment(d, a, b);
    ASSERT_LT(expected, 0.96);
    const Receiver r = square("r", 40, 400, 16);
    TraceOptions o = options(size, size, n, 64);
    o.light = light;
    o.start_inside = true;
    double model[2], traced[2];
    for (int tilted : {0, 1}) {
      const FacetField f = tilted ? sheet(a, b) : sheet(0, 0);
      model[tilted] = fastModel(f, il, obj.ior, {r})[0].sum();
      traced[tilted] = Tracer(facetSheet(f)).trace({r}, o).budget.landed[0];
    }
    // What leaves a facet of what it catches: Fresnel's share out of the glass.
    const double leaving =
        il.leavingShare(0, normalize(Vec3{-a, -b, 1})) / il.leavingShare(0, Vec3{0, 0, 1});
    EXPECT_NEAR(model[1] / model[0], expected * leaving, 1e-6) << dir.x;
    EXPECT_NEAR(traced[1] / traced[0], expected * leaving, 0.004) << dir.x;
  }
}

// A slanted beam is wider than the object: every cell of a mirror's front catches its plan's
// light unless the object shades it, the cells along the edge towards the light too. A level
// mirror at 5 mm with one cell at 6 mm (the mesh's top) in the far corner, under light 17
// degrees from the vertical: the rows the tall cell does not touch reflect the same light
// from every cell, exactly or by the rays alone. Started over the object's rectangle on the
// mesh's top, the light missed 0.3 mm of the 2 mm cells along the edge towards it: those
// cells reflected 15% less.
TEST(Tracer, SlantedLightLightsAMirrorsEdgeTowardsIt) {
  constexpr int n = 10;
  FacetField f;
  f.nx = f.ny = n;
  f.width = f.height = 20;
  f.z0.assign(size_t(n) * n, 5.0);
  f.a.assign(size_t(n) * n, 0.0);
  f.b.assign(size_t(n) * n, 0.0);
  f.z0.back() = 6.0;  // cell (9, 9): the +x, +y corner
  const Tracer tracer(buildSolid(f));
  // Level facets send (0.3, 0, 1): 50 mm above them every cell's beam is one pixel, 15 mm on.
  Receiver r = square("r", 55, 20, n);
  r.cx = 15;
  for (const DirectLight direct : {DirectLight::Exact, DirectLight::Traced}) {
    TraceOptions o = options(20, 20, n, direct == DirectLight::Exact ? 4 : 4096);
    o.surface = Surface::Mirror;
    o.direct = direct;
    o.light.direction = normalize(Vec3{0.3, 0, -1});
    const TraceResult tr = tracer.trace({r}, o);
    const Image& img = tr.renders[0];
    // Rows 2 to 9 hold the cells of rows 7 down to 0 (rows run towards -y), away from the
    // tall cell; column 9 holds the column of cells at -x, the edge the light comes from.
    double mean = 0;
    for (int row = 2; row < n; ++row)
      for (int col = 0; col < n; ++col) mean += img.at(col, row) / (8.0 * n);
    const double tolerance = direct == DirectLight::Exact ? 1e-4 : 0.01;
    for (int row = 2; row < n; ++row)
      for (int col = 0; col < n; ++col)
        EXPECT_NEAR(img.at(col, row) / mean, 1.0, tolerance)
            << (direct == DirectLight::Exact ? "exact" : "traced") << " pixel " << col << ", "
            << row;
  }
}

// A facet's beam is its plan mapped onto the receiver by x + (Z - z) u: a facet of slope a
// along x that sends the light out along u throws a beam 1 - a u as wide as itself, at any
// distance (and likewise along y). Embree's exact first-order image and the fast model against
// that width; the model read the plan's width, 4.6% wider here, before it scaled the sides.
TEST(Tracer, ATiltedFacetsBeamIsNarrowedByItsTilt) {
  constexpr double size = 20;
  ObjectSpec obj;
  obj.width = obj.height = size;
  obj.nx = obj.ny = 1;
  obj.thickness = 5;
  const Illumination il = illuminate(obj, Light{});
  for (const auto& [a, b] : {std::pair{0.3, 0.0}, {0.0, -0.25}}) {
    FacetField f;
    f.nx = f.ny = 1;
    f.width = f.height = size;
    f.z0 = {5.0};
    f.a = {a};
    f.b = {b};
    const Vec3 d = *il.leave(0, normalize(Vec3{-a, -b, 1}));
    const double expected = a != 0 ? size * (1 - a * d.x / d.z) : size * (1 - b * d.y / d.z);
    ASSERT_LT(expected, 0.97 * size);
    for (const double z : {60.0, 200.0}) {
      const Receiver r = square("r", z, 80, 800);  // 0.1 mm pixels
      TraceOptions o = options(size, size, 1, 16);
      o.start_inside = true;
      o.direct = DirectLight::Exact;
      const Image traced = Tracer(facetSheet(f)).trace({r}, o).renders[0];
      const Image model = fastModel(f, il, obj.ior, {r})[0];
      for (const Image* img : {&traced, &model}) {
        // The beam's width along its tilt: its profile across that axis, whose plateau is
        // the beam's extent along the other, integrated and divided by that plateau.
        std::vector<double> profile(size_t(r.res_x), 0.0);
        for (int y = 0; y < img->height; ++y)
          for (int x = 0; x < img->width; ++x) profile[size_t(a != 0 ? x : y)] += img->at(x, y);
        double sum = 0, top = 0;
        for (double v : profile) {
          sum += v;
          top = std::max(top, v);
        }
        EXPECT_NEAR(sum / top * r.pixelWidth(), expected, 0.01)
            << (img == &traced ? "traced" : "model") << ", a " << a << ", b " << b << ", z " << z;
      }
    }
  }
}

// A mesh from elsewhere (`caustica trace`, `caustica report`) gets the exact direct light when
// vertical probes find a heightfield. A 512-cell grid puts cell edges exactly where a regular
// 256-probe grid looks: a probe running down a wall's plane met the wall and both facets and
// read the solid as no heightfield (the 512^2 design's STL traced 1024 rays a cell for 116 s).
TEST(Tracer, ProbesFindAHeightfieldOnAnyGrid) {
  for (int n : {64, 256, 512, 1024}) {
    FacetField f;
    f.nx = n;
    f.ny = 2;
    f.width = 40;
    f.height = 2;
    Rng rng{uint64_t(n)};
    for (int c = 0; c < 2 * n; ++c) {
      f.z0.push_back(5 + 0.2 * rng.uniform());
      f.a.push_back(0.3 * (2 * rng.uniform() - 1));
      f.b.push_back(0.3 * (2 * rng.uniform() - 1));
    }
    EXPECT_EQ(directLightFor(buildSolid(f)), DirectLight::Exact) << n << " cells";
  }
  // Two slabs one above the other: every probe crosses four surfaces.
  TriMesh two = makeBox(20, 20, 5);
  TriMesh upper = makeBox(20, 20, 5);
  const uint32_t base = uint32_t(two.vertices.size());
  for (Vec3 v : upper.vertices) two.vertices.push_back(v + Vec3{0, 0, 10});
  for (auto t : upper.triangles) two.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  two.faces.clear();
  EXPECT_EQ(directLightFor(two), DirectLight::Traced);
}

TEST(Tracer, ExactDirectLightOnlyWhereItIsExact) {
  Tracer tracer(makeBox(20, 20, 5, 0.2));
  TraceOptions o = options(20, 20, 8, 4);
  o.direct = DirectLight::Exact;
  const std::vector<Receiver> rs{square("a", 40, 40, 16)};
  EXPECT_TRUE(tracer.trace(rs, o).direct_exact);
  TraceOptions tilted = o;
  tilted.light.direction = normalize(Vec3{0.1, 0, 1});
  EXPECT_FALSE(tracer.trace(rs, tilted).direct_exact);
  TraceOptions sun = o;
  sun.light.angular_diameter_deg = 0.53;
  EXPECT_FALSE(tracer.trace(rs, sun).direct_exact);
  TraceOptions lamp = o;
  lamp.light.kind = Light::Kind::Point;
  EXPECT_FALSE(tracer.trace(rs, lamp).direct_exact);
  // Elsewhere the control variate: the beams as linear maps of their aperture triangles.
  EXPECT_TRUE(tracer.trace(rs, lamp).direct_control);
  EXPECT_TRUE(tracer.trace(rs, sun).direct_control);
  EXPECT_TRUE(tracer.trace(rs, tilted).direct_control);
  TraceOptions led = lamp;
  led.light.diameter = 5;
  EXPECT_TRUE(tracer.trace(rs, led).direct_control);
  EXPECT_FALSE(tracer.trace(rs, o).direct_control);  // exact needs no control
  // A mirror lit from above is exact; lit along +z it is not.
  TraceOptions mirror = o;
  mirror.surface = Surface::Mirror;
  mirror.light.direction = {0, 0, -1};
  EXPECT_TRUE(tracer.trace(rs, mirror).direct_exact);
  mirror.light.direction = {0, 0, 1};
  EXPECT_FALSE(tracer.trace(rs, mirror).direct_exact);
}

// The prism's spot, exactly: all of its direct light lands where Snell's law puts it, and the
// render has no noise left but the Fresnel reflections' (a few per cent of the flux).
TEST(Tracer, ExactDirectLightPutsThePrismSpotWhereSnellsLawDoes) {
  const double slope = 0.2, t = 5, d = 100;
  Tracer tracer(makeBox(20, 20, t, slope));
  TraceOptions o = options(20, 20, 10, 4);
  o.direct = DirectLight::Exact;
  const Receiver r = square("spot", t + d, 80, 160);
  const TraceResult res = tracer.trace({r}, o);
  ASSERT_TRUE(res.direct_exact);
  // Leaving a face of slope s (normal (-s, 0, 1)/|.|) from inside along +z.
  const Vec3 n = normalize(Vec3{-slope, 0, 1});
  const auto e = refract({0, 0, 1}, -n, 1.49, 1.0);
  ASSERT_TRUE(e.has_value());
  double sum = 0;
  const double mean_x = meanX(res.renders[0], r, sum);
  // The front's centre (0, 0, t) lands at x = (d) e.x / e.z; the beam is the front's image.
  EXPECT_NEAR(mean_x, d * e->x / e->z, 0.02);
  EXPECT_LT(noiseFloor(res.renders[0], res.half[0], res.renders[0]), 0.01);
}

TEST(Coverage, PixelAreasSumToTheTriangleAndMatchSampling) {
  Rng rng(7);
  for (int trial = 0; trial < 400; ++trial) {
    const int res = 12;
    // Half the triangles span the grid; half are a pixel or less (a small facet's beam), in
    // one pixel, one row, one column or across a corner, some off the grid's edge.
    const bool small = trial % 2 == 1;
    const Vec2 o{-1 + 14 * rng.uniform(), -1 + 14 * rng.uniform()};
    const double size = small ? 0.05 + 1.2 * rng.uniform() : 18;
    auto point = [&] {
      return small ? Vec2{o.x + size * rng.uniform(), o.y + size * rng.uniform()}
                   : Vec2{-3 + 18 * rng.uniform(), -3 + 18 * rng.uniform()};
    };
    const Vec2 a = point(), b = point(), c = point();
    std::vector<double> cover(res * res, 0.0);
    double total = 0;
    pixelCoverage(a, b, c, res, res, [&](int col, int row, double area) {
      ASSERT_TRUE(col >= 0 && col < res && row >= 0 && row < res);
      cover[size_t(row) * res + col] += area;
      total += area;
    });
    // Sampled: a 40 x 40 grid of points per pixel, each inside the triangle or not.
    auto edge = [](const Vec2& p, const Vec2& q, const Vec2& x) {
      return (q.x - p.x) * (x.y - p.y) - (q.y - p.y) * (x.x - p.x);
    };
    const double orient = edge(a, b, c) > 0 ? 1 : -1;
    double sampled_total = 0;
    for (int row = 0; row < res; ++row)
      for (int col = 0; col < res; ++col) {
        int in = 0;
        for (int j = 0; j < 40; ++j)
          for (int i = 0; i < 40; ++i) {
            const Vec2 x{col + (i + 0.5) / 40, row + (j + 0.5) / 40};
            in += orient * edge(a, b, x) >= 0 && orient * edge(b, c, x) >= 0 &&
                  orient * edge(c, a, x) >= 0;
          }
        const double sampled = in / 1600.0;
        sampled_total += sampled;
        EXPECT_NEAR(cover[size_t(row) * res + col], sampled, 0.03) << trial;
      }
    EXPECT_NEAR(total, sampled_total, 0.02 * std::max(1.0, sampled_total)) << trial;
    EXPECT_LE(total, triangleArea(a, b, c) * (1 + 1e-12) + 1e-12);
    const bool inside = std::min({a.x, b.x, c.x, a.y, b.y, c.y}) >= 0 &&
                        std::max({a.x, b.x, c.x, a.y, b.y, c.y}) < res;
    if (inside) {
      EXPECT_NEAR(total, triangleArea(a, b, c), 1e-12) << trial;
    }
  }
  // Wholly inside: the pieces add up to the triangle exactly.
  double total = 0;
  pixelCoverage({0.3, 0.2}, {7.9, 1.1}, {2.2, 6.7}, 8, 8, [&](int, int, double s) { total += s; });
  EXPECT_NEAR(total, triangleArea({0.3, 0.2}, {7.9, 1.1}, {2.2, 6.7}), 1e-12);
}

TEST(Tracer, ReceiverInsideTheMeshIsABadInput) {
  Tracer tracer(makeBox(20, 20, 5));
  EXPECT_THROW(tracer.trace({square("low", 4, 20, 8)}, options(20, 20, 4, 1)), InputError);
}

bool insidePiece(const BeamShadows::Piece& p, double x, double y) {
  for (int i = 0; i < p.n; ++i) {
    const auto &a = p.p[i], &b = p.p[(i + 1) % p.n];
    if ((b.x - a.x) * (y - a.y) - (b.y - a.y) * (x - a.x) < 0) return false;
  }
  return true;
}

// Known answer: a square facet at z = 0 (two triangles) with a wall of height h along its
// +x edge, lit by a beam leaving at angle θ from z towards the wall: the wall shades the strip
// of the facet within h tan θ of it, whatever the wall's triangulation, and nothing when the
// beam leaves away from the wall or straight up.
TEST(BeamShadows, AWallShadesAStripAsWideAsItsHeightTimesTheBeamsSlope) {
  const double h = 0.375;  // a float32 value, as traced coordinates are
  const std::vector<Vec3> verts{{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}, {1, 0, h}, {1, 1, h}};
  const std::vector<std::array<uint32_t, 3>> tris{{0, 1, 2}, {0, 2, 3}, {1, 4, 5}, {1, 5, 2}};
  const std::vector<Face> kind{Face::Front, Face::Front, Face::Wall, Face::Wall};
  const BeamShadows shadows(verts, tris, kind, 10.0);
  BeamShadows::Scratch s = shadows.scratch();
  std::vector<uint32_t> occluders;
  for (const double deg : {5.0, 20.0, 40.0, -20.0, 0.0}) {
    const double th = deg * M_PI / 180;
    const Vec3 d{std::sin(th), 0, std::cos(th)};
    double area = 0;
    for (uint32_t t = 0; t < 2; ++t) {
      ASSERT_TRUE(shadows.shadows(t, d, s, occluders));
      for (const BeamShadows::Piece& p : s.shadowed) {
        double twice = 0;
        for (int i = 0; i < p.n; ++i)
          twice += p.p[i].x * p.p[(i + 1) % p.n].y - p.p[(i + 1) % p.n].x * p.p[i].y;
        EXPECT_GT(twice, 0) << "pieces are counter-clockwise";
        area += 0.5 * twice;
        for (int i = 0; i < p.n; ++i) EXPECT_GE(p.p[i].x, 1 - h * std::tan(th) - 1e-12) << deg;
      }
      for (uint32_t o : occluders) EXPECT_EQ(kind[o], Face::Wall);
    }
    EXPECT_NEAR(area, deg > 0 ? h * std::tan(th) : 0.0, 1e-12) << deg << "°";
  }
}

// Property: on random solids with tall random steps, and on open sheets, a point of a front
// triangle lies in its beam's shadow exactly where the ray from it along the beam meets a wall
// (a sheet's: a taller facet) as Embree finds it first. On a shadow's edge float32 may decide
// either way: at most one point in 5000 may differ (none does in these 54 000).
TEST(BeamShadows, ShadowsAreWhereEmbreeFindsTheRaysMeetAWall) {
  for (uint64_t seed = 1; seed <= 4; ++seed) {
    FacetField f = randomFacets(seed, 12, 12, 0.6);
    Rng rng(seed + 50);
    for (double& z : f.z0) z += 1.5 * rng.uniform();
    const bool sheet = seed % 2 == 0;
    TriMesh mesh = sheet ? facetSheet(f) : buildSolid(f);
    if (mesh.faces.empty()) mesh.faces = faceKinds(mesh);
    std::vector<Vec3> verts;  // as traced: float32 values
    for (const Vec3& v : mesh.vertices) verts.push_back({float(v.x), float(v.y), float(v.z)});
    const BeamShadows shadows(verts, mesh.triangles, mesh.faces, 1e9);
    const Tracer tracer(mesh);
    BeamShadows::Scratch s = shadows.scratch();
    std::vector<uint32_t> occluders;
    int checked = 0, shaded = 0, wrong = 0;
    for (int k = 0; k < 20000; ++k) {
      const auto t = uint32_t(rng.below(mesh.triangles.size()));
      if (mesh.faces[t] != Face::Front) continue;
      const auto& tri = mesh.triangles[t];
      const Vec3 &a = verts[tri[0]], &b = verts[tri[1]], &c = verts[tri[2]];
      const Vec3 n = normalize(cross(b - a, c - a));
      const auto e = refract({0, 0, 1}, -n, 1.49, 1.0);
      if (!e || !(e->z > 0)) continue;
      const Vec3 d = normalize(*e);
      ASSERT_TRUE(shadows.shadows(t, d, s, occluders));
      double u = rng.uniform(), v = rng.uniform();
      if (u + v > 1) u = 1 - u, v = 1 - v;
      const Vec3 p = a + (b - a) * u + (c - a) * v;
      bool in = false;
      for (const BeamShadows::Piece& piece : s.shadowed) in = in || insidePiece(piece, p.x, p.y);
      uint32_t prim = UINT32_MAX;
      const double hit = tracer.intersect(p + n * 1e-5, d, &prim);
      const Face wanted = sheet ? Face::Front : Face::Wall;
      const bool meets = hit > 0 && (mesh.faces[prim] == wanted || mesh.faces[prim] == Face::Side);
      // Through a wall's top, a solid's ray may meet a facet first: no shadow of the walls'.
      if (!sheet && hit > 0 && mesh.faces[prim] == Face::Front) continue;
      ++checked;
      shaded += in;
      if (in != meets) ++wrong;
    }
    EXPECT_GT(checked, 4000) << seed;
    EXPECT_GT(shaded, checked / 50) << seed << ": the steps must shade the beams";
    EXPECT_LE(wrong, checked / 5000) << seed << (sheet ? " sheet" : " solid");
  }
}

// A design's noise budget decides whether the walls' exact shadows pay: its smallest model
// rel_l2 against twice the take-backs' noise at the rays traced.
TEST(ConvergedStage, ShadowsAreNeededWhereTheModelIsAccurate) {
  EXPECT_TRUE(shadowsNeeded(0.0088, 0.2, 16));  // the single star at 256²
  EXPECT_FALSE(shadowsNeeded(0.078, 0.2, 16));  // four patterns at 512²
  EXPECT_FALSE(shadowsNeeded(0.0088, 0.2, 1024));
  EXPECT_TRUE(shadowsNeeded(0.078, 0.2, 1));
  EXPECT_TRUE(shadowsNeeded(std::nan(""), 0.2, 16));  // not known
}

// A stage that misses the noise rule without the walls' exact shadows is traced again with
// them, at the same rays, before it adds rays: tall random steps under a target that is the
// solid's own converged image (so its rel_l2 is all noise and the rule cannot be met: the
// stage stops at max_rays_per_cell with a warning), the shadows lower the noise floor.
TEST(ConvergedStage, TurnsTheWallsShadowsOnBeforeAddingRays) {
  testing::TempDir dir;
  Scene scene = loadScene(writeExample("single", dir.path()), solverCatalog());
  FacetField f = randomFacets(3, 24, scene.object.width, 0.4);
  f.height = scene.object.height;
  Rng rng(9);
  for (double& z : f.z0) z += 1.0 * rng.uniform();
  scene.object.nx = scene.object.ny = 24;
  const TriMesh solid = buildSolid(f);
  std::vector<Target> targets = loadTargets(scene);
  const StageResult ref = traceStage("ref", solid, scene, targets, {false, nullptr, 1024});
  targets[0].pmf = ref.renders[0];
  const double sum = targets[0].pmf.sum();
  for (float& v : targets[0].pmf.pixels) v = float(v / sum);
  scene.trace.noise_ratio = 0.2;
  scene.trace.max_rays_per_cell = 16;
  StageTrace how{false, nullptr, 16};
  how.shadows = false;
  const StageResult off = traceStage("off", solid, scene, targets, how);
  std::vector<std::string> warnings;
  std::ostringstream log;
  const StageResult s = convergedStage("closed", solid, scene, targets, how, warnings, log);
  EXPECT_FALSE(off.exact_shadows);
  EXPECT_TRUE(s.exact_shadows) << log.str();
  EXPECT_EQ(s.rays_per_cell, 16);
  EXPECT_NE(log.str().find("re-tracing with the walls' shadows exact"), std::string::npos)
      << log.str();
  ASSERT_EQ(warnings.size(), 1u) << log.str();
  EXPECT_LT(s.patterns[0].noise, 0.8 * off.patterns[0].noise);
}
}  // namespace
}  // namespace caustica
