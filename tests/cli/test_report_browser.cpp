// What the people who receive a design get, checked the way they would: the report opened in a
// real browser (headless Chromium: every image loaded, the verdict on the page, no message on
// the browser's console; the screenshot kept as build/artifacts/report.png), and object.step
// read back by OpenCASCADE.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <regex>

#include "export/step.h"
#include "geometry/validate.h"
#include "meshio/mesh_io.h"
#include "pipeline/form_study.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

std::string slurp(const std::string& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), {});
}

/// Headless Chromium on `url` with `flags`; stdout to `out`, stderr (its log) to `err`.
int chromium(const std::string& url, const std::string& flags, const std::string& out,
             const std::string& err) {
  return runCommand(
      "timeout 120 chromium --headless --no-sandbox --disable-gpu "
      "--enable-logging=stderr --v=0 --virtual-time-budget=5000 " +
      flags + " '" + url + "' > '" + out + "' 2> '" + err + "'");
}

/// The default scene at 24 x 24 cells, designed once for the suite.
class DefaultDesign : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir;
    ASSERT_EQ(runCommand(causticaBinary() + " example default -o " + dir_->file("s")), 0);
    auto scene = testing::readJsonFile(dir_->file("s/scene.json"));
    scene["object"]["cells"] = {24, 24};
    std::ofstream(dir_->file("s/small.json")) << scene.dump(2);
    std::string log;
    ASSERT_EQ(runCommand(causticaBinary() + " design " + dir_->file("s/small.json") + " -o " +
                             dir_->file("out"),
                         &log),
              0)
        << log;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static TempDir* dir_;
};
TempDir* DefaultDesign::dir_ = nullptr;

// The shop's file: OpenCASCADE reads object.step back as one valid solid of the STL's volume.
TEST_F(DefaultDesign, StepReadsBackAsOneSolidOfTheStlsVolume) {
  const StepSummary s = readStep(dir_->file("out/object.step"));
  EXPECT_EQ(s.solids, 1u);
  EXPECT_EQ(s.shells, 1u);
  EXPECT_TRUE(s.valid);
  const double stl = signedVolume(readMesh(dir_->file("out/object.stl")));
  EXPECT_NEAR(s.volume_mm3, stl, 0.005 * stl);  // the bound; it agrees to ~1e-9
  EXPECT_NEAR(s.volume_mm3, stl, 1e-6 * stl);
  const auto report = testing::readJsonFile(dir_->file("out/report.json"));
  EXPECT_EQ(report["step"]["summary"]["faces"].get<size_t>(), s.faces);
}

// The milling study: tools tried from the smallest, the largest within tolerance found by
// bisection (every row's verdict consistent with the answer), the milled solid written valid.
TEST_F(DefaultDesign, MillingStudyNamesTheLargestToolWithinToleranceAndWritesItsSolid) {
  const auto m = testing::readJsonFile(dir_->file("out/metrics.json"));
  ASSERT_TRUE(m.contains("milling_study"));
  const auto& st = m["milling_study"];
  const auto& rows = st["rows"];
  ASSERT_FALSE(rows.empty());
  const double limit = st["largest_radius_mm"].get<double>();
  double previous = 0;
  for (const auto& row : rows) {
    const double r = row["radius_mm"].get<double>();
    EXPECT_GT(r, previous) << "rows in radius order";
    previous = r;
    EXPECT_EQ(row["within_tolerance"].get<bool>(), r <= limit && limit > 0) << r;
    // Sub-facets at most 0.4 of the radius wide, at least 8 a side of the 40 / 24 mm cell, and
    // no more than 4096 samples across the 24 cells (at least 2 a sub-facet, 4 a ball).
    const double cell = 40.0 / 24;
    int sub = std::max(8, int(std::ceil(cell / (0.4 * r) - 1e-9)));
    auto samples = [&](int n) { return std::max(2, int(std::ceil(cell / (n * 0.5 * r)))); };
    while (sub > 8 && sub * samples(sub) * 24 > 4096) --sub;
    EXPECT_EQ(row["sub_facets"].get<int>(), sub) << r;
    EXPECT_EQ(row["graded"].get<bool>(), sub > 8) << r;
  }
  const MeshCheck c = checkMesh(readMesh(dir_->file("out/object_milled.stl")));
  EXPECT_TRUE(c.validSolid()) << c.problem();
}

// The surface accuracy the image needs, per pattern: light through glass of index n along z
// turns by at least (n - 1) times a facet's tilt, and by at most twice that at the tilt limit
// (30°: 0.94 (n - 1) ... at n = 1.49), onto screens between `distance` and `distance +
// thickness` from the facets.
TEST_F(DefaultDesign, ReportStatesTheSurfaceAccuracyEachPatternNeeds) {
  const auto report = testing::readJsonFile(dir_->file("out/report.json"));
  const auto scene = testing::readJsonFile(dir_->file("s/small.json"));
  ASSERT_TRUE(report.contains("surface_accuracy")) << report.dump();
  const auto& acc = report["surface_accuracy"];
  const double facet = acc["facet_mm"].get<double>(), ior = scene["object"]["ior"];
  const double thickness = scene["object"]["thickness"];
  EXPECT_DOUBLE_EQ(facet, 40.0 / 24);
  ASSERT_EQ(acc["patterns"].size(), scene["patterns"].size());
  for (size_t k = 0; k < scene["patterns"].size(); ++k) {
    const auto& p = acc["patterns"][k];
    const auto& spec = scene["patterns"][k];
    const double D = spec["distance"], pixel = p["pixel_mm"], per_um = p["beam_shift_px_per_um"];
    const double flat = (ior - 1) * 1e-3 / facet * D / pixel;
    EXPECT_GE(per_um, flat) << p.dump();
    EXPECT_LE(per_um, 2 * flat * (D + thickness) / D) << p.dump();
    EXPECT_NEAR(p["height_error_um_for_tenth_px"].get<double>(), 0.1 / per_um, 1e-9 / per_um);
    EXPECT_NEAR(p["float32_beam_shift_px"].get<double>(),
                1e-3 * acc["float32_step_nm"].get<double>() * per_um, 1e-12);
  }
  // The form-error study (run unasked at 24 x 24): from the most sensitive pattern's height
  // error for a tenth of a pixel, doubled or halved until the tolerance is bracketed; the
  // answer is the largest sigma within it, and more error costs more.
  const auto& st = acc["form_error_study"];
  ASSERT_TRUE(st.contains("rows")) << st.dump();
  const auto& rows = st["rows"];
  ASSERT_GE(rows.size(), 2u) << st.dump();
  double first = INFINITY;
  for (const auto& p : acc["patterns"])
    first = std::min(first, 1e3 * p["height_error_um_for_tenth_px"].get<double>());
  double largest = 0, previous = 0;
  bool seen_first = false;
  for (const auto& row : rows) {
    const double sigma = row["sigma_nm"].get<double>();
    EXPECT_GT(sigma, previous) << st.dump();
    previous = sigma;
    seen_first = seen_first || std::abs(sigma - first) < 1e-9 * first;
    const bool within = row["within_tolerance"].get<bool>();
    EXPECT_EQ(within, row["rel_l2_increase"].get<double>() <= st["tolerance"].get<double>());
    if (within) largest = sigma;
  }
  EXPECT_TRUE(seen_first) << st.dump();
  EXPECT_DOUBLE_EQ(st["largest_sigma_nm"].get<double>(), largest);
  EXPECT_GT(rows.back()["rel_l2_increase"].get<double>(),
            rows.front()["rel_l2_increase"].get<double>());
  const bool bracketed =
      rows.front()["within_tolerance"].get<bool>() && !rows.back()["within_tolerance"].get<bool>();
  const bool at_cap = 2 * rows.back()["sigma_nm"].get<double>() > st["largest_tried_nm"];
  EXPECT_TRUE(bracketed || at_cap || rows.size() == size_t(kFormStudyTraces)) << st.dump();
  EXPECT_TRUE(st["stopped"].is_null()) << st.dump();
}

TEST_F(DefaultDesign, ReportLoadsEveryImageInABrowserAndStatesTheVerdict) {
  ASSERT_EQ(runCommand("command -v chromium > /dev/null"), 0)
      << "chromium is not installed (apt-get install chromium; it is in .ci/debian-packages)";
  const TempDir& dir = *dir_;
  for (const char* f : {"out/preview.png", "out/setup.svg", "out/report.html", "out/object.step"})
    EXPECT_TRUE(std::filesystem::exists(dir.file(f))) << f;
  const std::string url = "file://" + dir.file("out/report.html");
  ASSERT_EQ(chromium(url, "--dump-dom", dir.file("dom.html"), dir.file("dom.log")), 0)
      << slurp(dir.file("dom.log"));
  const std::string dom = slurp(dir.file("dom.html"));
  std::smatch m;
  ASSERT_TRUE(std::regex_search(dom, m, std::regex("data-images=\"([0-9]+)/([0-9]+)\"")))
      << "the page's load check did not run";
  EXPECT_EQ(m[1].str(), m[2].str()) << "images that did not load";
  EXPECT_GE(std::stoi(m[2].str()), 10);  // preview, targets, renders, errors
  EXPECT_NE(dom.find("Verdict: "), std::string::npos);
  EXPECT_NE(dom.find("Surface accuracy"), std::string::npos);
  EXPECT_NE(dom.find("<svg"), std::string::npos);  // the set-up sheet and the charts inline
  const std::string console = slurp(dir.file("dom.log"));
  EXPECT_EQ(console.find(":CONSOLE"), std::string::npos) << console;

  const std::string shots = std::string(CAUSTICA_ARTIFACT_DIR);
  std::filesystem::create_directories(shots);
  ASSERT_EQ(chromium(url, "--window-size=1280,4200 --screenshot=" + shots + "/report.png",
                     dir.file("shot.out"), dir.file("shot.log")),
            0)
      << slurp(dir.file("shot.log"));
  EXPECT_GT(std::filesystem::file_size(shots + "/report.png"), 50000u);
}

}  // namespace
}  // namespace caustica
