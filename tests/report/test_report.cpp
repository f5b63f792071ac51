// The quality report: counts on the broken meshes in meshes/broken agree with CGAL (checkMesh),
// nothing crashes, and the HTML report is one file that carries its images.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "geometry/validate.h"
#include "meshio/mesh_io.h"
#include "pipeline/form_study.h"
#include "report/precision.h"
#include "report/report.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

const std::string kBroken = CAUSTICA_SOURCE_DIR "/meshes/broken/";

MeshReport reportOf(const std::string& name) {
  ReportOptions ro;
  ro.probe_grid = 32;
  return analyseMesh(readMesh(kBroken + name), ro);
}

TEST(Report, CountsOnBrokenMeshesAgreeWithCgal) {
  for (const char* name : {"good_cube.stl", "open_box.stl", "flipped.stl", "two_parts.stl",
                           "self_intersecting.obj", "degenerate.stl", "non_manifold.ply"}) {
    const TriMesh m = readMesh(kBroken + name);
    const MeshCheck c = checkMesh(m);
    const MeshCheck r = reportOf(name).check;
    EXPECT_EQ(r.closed, c.closed) << name;
    EXPECT_EQ(r.border_edges, c.border_edges) << name;
    EXPECT_EQ(r.components, c.components) << name;
    EXPECT_EQ(r.self_intersections, c.self_intersections) << name;
    EXPECT_EQ(r.degenerate_faces, c.degenerate_faces) << name;
    EXPECT_EQ(r.non_manifold_edges, c.non_manifold_edges) << name;
  }
  // And the defects are the ones each file was made with.
  EXPECT_TRUE(reportOf("good_cube.stl").check.validSolid());
  EXPECT_NEAR(reportOf("good_cube.stl").check.volume_mm3, 1000.0, 1e-9);
  EXPECT_EQ(reportOf("open_box.stl").check.border_edges, 3u);
  EXPECT_EQ(orientationOf(reportOf("flipped.stl").check), "inward");
  EXPECT_EQ(reportOf("two_parts.stl").check.components, 2u);
  EXPECT_GT(reportOf("self_intersecting.obj").check.self_intersections, 0u);
  EXPECT_EQ(reportOf("degenerate.stl").check.degenerate_faces, 1u);
  EXPECT_EQ(reportOf("non_manifold.ply").check.non_manifold_edges, 1u);
  for (const char* name : {"open_box.stl", "flipped.stl", "two_parts.stl", "self_intersecting.obj",
                           "degenerate.stl", "non_manifold.ply"})
    EXPECT_FALSE(reportOf(name).check.validSolid()) << name;
}

TEST(Report, FabricationOfACube) {
  const FabricationReport f = reportOf("good_cube.stl").fabrication;
  EXPECT_TRUE(f.heightfield);
  ASSERT_TRUE(f.min_thickness_mm.has_value());
  EXPECT_NEAR(*f.min_thickness_mm, 10.0, 1e-4);
  EXPECT_EQ(f.max_step_mm, 0.0);  // the cube's sides are outer sides, not walls
  EXPECT_NEAR(f.min_triangle_angle_deg, 45.0, 1e-9);
  EXPECT_EQ(f.tilt_histogram.size(), 1u);  // the flat top: all in [0, 2) degrees
  ASSERT_TRUE(f.milling.has_value());
  EXPECT_NEAR(f.milling->uncut_area_fraction, 0.0, 1e-12);
}

TEST(Report, CliOnEveryBrokenMeshWritesOneSelfContainedHtml) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("s")), 0);
  for (const char* name : {"open_box.stl", "flipped.stl", "two_parts.stl", "self_intersecting.obj",
                           "degenerate.stl", "non_manifold.ply"}) {
    std::string out;
    const std::string o = dir.file(std::string("r-") + name);
    EXPECT_EQ(runCommand(causticaBinary() + " report " + kBroken + name + " -o " + o, &out), 0)
        << out;
    EXPECT_NE(out.find("not a valid solid"), std::string::npos) << out;
    for (const char* f : {"report.json", "report.html", "report.md"})
      EXPECT_TRUE(std::filesystem::exists(o + "/" + f)) << name << f;
  }
  // With a scene: traced, and the HTML embeds the images instead of linking them.
  std::string out;
  const std::string o = dir.file("r-slab");
  ASSERT_EQ(runCommand(causticaBinary() +
                           " report " CAUSTICA_SOURCE_DIR "/meshes/slab_40mm.stl --scene " +
                           dir.file("s/scene.json") + " -o " + o,
                       &out),
            0)
      << out;
  std::ifstream in(o + "/report.html");
  const std::string html((std::istreambuf_iterator<char>(in)), {});
  EXPECT_NE(html.find("data:image/png;base64,"), std::string::npos);
  EXPECT_EQ(html.find("src=\"trace/"), std::string::npos);
  EXPECT_EQ(html.find("src=\"targets/"), std::string::npos);
  std::ifstream js(o + "/report.json");
  const auto j = nlohmann::json::parse(js);
  EXPECT_EQ(j["fidelity"].size(), 1u);
  EXPECT_TRUE(j["mesh"]["valid_solid"].get<bool>());
}

// The verdict of a slab: valid, thick, flat (no tilt to lose in print), reachable: ready for
// both; each failing reason makes its process not ready, and says so with its number.
TEST(Report, VerdictFollowsItsReasons) {
  const TriMesh slab = testing::makeBox(20, 10, 4);
  ReportOptions o;
  MeshReport r = analyseMesh(slab, o);
  EXPECT_TRUE(r.verdict.mill.ready);
  EXPECT_TRUE(r.verdict.print.ready);
  EXPECT_EQ(r.verdict.summary, "ready to mill and to print");
  EXPECT_NEAR(r.material.mass_g, 20 * 10 * 4 * 1e-3 * 1.18, 1e-9);
  EXPECT_EQ(r.material.stock_mm.x, 24);
  o.min_thickness_mm = 5;  // thicker than the slab
  Verdict v = decideVerdict(r.check, r.fabrication, o);
  EXPECT_FALSE(v.mill.ready);
  EXPECT_FALSE(v.print.ready);
  EXPECT_EQ(v.summary, "not ready");
  bool named = false;
  for (const Reason& x : v.mill.reasons) named |= !x.ok && x.text.find("thinnest 4 mm") == 0;
  EXPECT_TRUE(named);
  // A prism rising 0.2 mm over 20 mm is one facet under a 0.025 mm layer only if layers are
  // thicker than its rise: flat in print at 0.25 mm layers, not at 0.025 mm.
  const TriMesh prism = testing::makeBox(20, 10, 4, 0.01);
  o = {};
  EXPECT_TRUE(analyseMesh(prism, o).verdict.print.ready);
  o.layer_height_mm = 0.25;
  const MeshReport coarse = analyseMesh(prism, o);
  EXPECT_FALSE(coarse.verdict.print.ready);
  EXPECT_TRUE(coarse.verdict.mill.ready);
  EXPECT_EQ(coarse.verdict.summary, "ready to mill (not to print)");
  // A tool limit from the milling study decides the mill.
  ToolLimit none{0, 0, 0.1, 0.05};
  EXPECT_FALSE(decideVerdict(r.check, r.fabrication, {}, &none).mill.ready);
  ToolLimit half{0.5, 0.04, 0.1, 0.05};
  EXPECT_TRUE(decideVerdict(r.check, r.fabrication, {}, &half).mill.ready);
}

/// A flat 8 x 8-facet front over 8 x 8 mm, lit along `light`, and one receiver D = 200 mm above
/// its reference plane with 0.5 mm pixels: a tilt of the facets changes the beam's slope by a
/// known amount there.
struct FlatFront {
  Scene scene;
  FacetField facets;
  std::vector<Target> targets;
  static constexpr double kDistance = 200, kPixel = 0.5;
  FlatFront(Surface surface, const Vec3& light, double ior) {
    ObjectSpec& o = scene.object;
    o.width = o.height = 8;
    o.nx = o.ny = 8;
    o.thickness = 5;
    o.ior = ior;
    o.surface = surface;
    Light l;
    l.direction = normalize(light);
    scene.lights = {l};
    PatternSpec p;
    p.name = "screen";
    p.distance = kDistance;
    scene.patterns = {p};
    facets.nx = facets.ny = 8;
    facets.width = facets.height = 8;
    facets.z0.assign(64, o.thickness);
    facets.a.assign(64, 0.0);
    facets.b.assign(64, 0.0);
    Target t;
    t.receiver.name = "screen";
    t.receiver.z = o.thickness + kDistance;
    t.receiver.w = t.receiver.h = 40;
    t.receiver.res_x = t.receiver.res_y = 80;  // 0.5 mm pixels
    targets = {t};
  }
};

// A mirror turns its beam by twice its tilt: a height error e across a 1 mm facet moves the
// beam by 2 e D on a screen D away, straight above it.
TEST(Precision, AMirrorTurnsItsBeamByTwiceItsTilt) {
  const FlatFront f(Surface::Mirror, {0, 0, -1}, 1.49);
  const PrecisionReport p = precisionOf(f.facets, f.scene, f.targets, 5.0);
  ASSERT_EQ(p.patterns.size(), 1u);
  EXPECT_DOUBLE_EQ(p.facet_mm, 1.0);
  const double expected = 2 * 1e-3 * FlatFront::kDistance / FlatFront::kPixel;  // px per um
  EXPECT_NEAR(p.patterns[0].px_per_um, expected, 1e-6 * expected);
  EXPECT_NEAR(p.patterns[0].um_for_tenth_px, 0.1 / expected, 1e-6 / expected);
  EXPECT_DOUBLE_EQ(p.patterns[0].pixel_mm, FlatFront::kPixel);
}

// Light leaving glass of index n through a facet tilted by a small angle turns by (n - 1)
// times the tilt (Snell's law at normal incidence, to first order).
TEST(Precision, GlassTurnsItsBeamByIorLessOneTimesItsTilt) {
  const FlatFront f(Surface::Refract, {0, 0, 1}, 1.5);
  const PrecisionReport p = precisionOf(f.facets, f.scene, f.targets, 5.0);
  ASSERT_EQ(p.patterns.size(), 1u);
  const double expected = 0.5 * 1e-3 * FlatFront::kDistance / FlatFront::kPixel;
  EXPECT_NEAR(p.patterns[0].px_per_um, expected, 1e-6 * expected);
  // Half as far, half the shift.
  FlatFront g(Surface::Refract, {0, 0, 1}, 1.5);
  g.targets[0].receiver.z = g.scene.object.thickness + 0.5 * FlatFront::kDistance;
  EXPECT_NEAR(precisionOf(g.facets, g.scene, g.targets, 5.0).patterns[0].px_per_um, 0.5 * expected,
              1e-6 * expected);
}

// One float32 step: 2^-21 mm from 4 to 8 mm, 2^-22 from 2 to 4; the beam shift it makes is
// that step across a facet, at the sensitivity above.
TEST(Precision, Float32StepAndItsBeamShift) {
  EXPECT_DOUBLE_EQ(float32Step(4.0), std::ldexp(1.0, -21));
  EXPECT_DOUBLE_EQ(float32Step(5.9), std::ldexp(1.0, -21));
  EXPECT_DOUBLE_EQ(float32Step(-3.0), std::ldexp(1.0, -22));
  const FlatFront f(Surface::Mirror, {0, 0, -1}, 1.49);
  const PrecisionReport p = precisionOf(f.facets, f.scene, f.targets, 6.0);
  EXPECT_DOUBLE_EQ(p.float32_step_nm, 1e6 * std::ldexp(1.0, -21));
  EXPECT_NEAR(p.patterns[0].float32_px, 1e3 * std::ldexp(1.0, -21) * p.patterns[0].px_per_um, 1e-9);
}

// The form-error study's tilts: seeded, of the standard deviation asked for (the height across
// a facet), the facets' heights at their centres untouched; none at sigma 0.
TEST(FormErrorStudy, TiltsAtRandomOfTheSigmaAskedFor) {
  FlatFront f(Surface::Refract, {0, 0, 1}, 1.5);
  FacetField big = f.facets;
  big.nx = big.ny = 64;
  big.width = big.height = 32;  // 0.5 mm facets
  big.z0.assign(64 * 64, 5.0);
  big.a.assign(64 * 64, 0.1);
  big.b.assign(64 * 64, -0.2);
  const double sigma = 1e-4;  // mm: 100 nm
  const FacetField g = tiltedAtRandom(big, sigma, 7);
  double sa = 0, sb = 0;
  for (size_t c = 0; c < big.cells(); ++c) {
    sa += std::pow((g.a[c] - big.a[c]) * big.dx(), 2);
    sb += std::pow((g.b[c] - big.b[c]) * big.dy(), 2);
    EXPECT_EQ(g.z0[c], big.z0[c]);
  }
  EXPECT_NEAR(std::sqrt(sa / double(big.cells())), sigma, 0.05 * sigma);
  EXPECT_NEAR(std::sqrt(sb / double(big.cells())), sigma, 0.05 * sigma);
  EXPECT_EQ(tiltedAtRandom(big, sigma, 7).a, g.a);  // the same seed, the same tilts
  EXPECT_NE(tiltedAtRandom(big, sigma, 8).a, g.a);
  EXPECT_EQ(tiltedAtRandom(big, 0.0, 7).a, big.a);
}

}  // namespace
}  // namespace caustica
