// The bench suite through the CLI at its smoke scale: every run succeeds, and the CSV, JSON,
// plots and markdown summary agree with each other.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "bench.h"
#include "core/atomic_file.h"
#include "test_util.h"

namespace caustica {
namespace {

using testing::causticaBinary;
using testing::runCommand;
using testing::TempDir;

std::string readText(const std::string& path) { return readFileBytes(path); }

TEST(Bench, SmokeSuiteWritesTableJsonPlotsAndDoc) {
  TempDir dir;
  std::string out;
  ASSERT_EQ(runCommand(causticaBinary() + " bench --suite smoke -o " + dir.file("b") + " --doc " +
                           dir.file("doc/benchmarks.md"),
                       &out),
            0)
      << out;
  const std::vector<BenchRun> suite = benchSuite("smoke");

  const auto j = nlohmann::json::parse(readText(dir.file("b/bench.json")));
  EXPECT_EQ(j["suite"], "smoke");
  ASSERT_EQ(j["runs"].size(), suite.size());
  std::set<std::string> ids;
  for (const auto& r : j["runs"]) {
    EXPECT_TRUE(r["ok"].get<bool>()) << r.dump();
    const double rel = r["mean_rel_l2"], ssim = r["mean_ssim"], t = r["total_s"];
    EXPECT_TRUE(std::isfinite(rel) && rel >= 0 && rel < 2) << r.dump();
    EXPECT_TRUE(std::isfinite(ssim) && ssim <= 1) << r.dump();
    EXPECT_GT(t, 0);
    // The process holds the design's own clock: its start and exit come on top.
    EXPECT_GT(r["wall_s"].get<double>(), t) << r.dump();
    EXPECT_GT(r["peak_mb"].get<double>(), 1);
    // At the common 64 px the render and the image are compared at one resolution: a real
    // error, larger than zero and below a black render's 1.
    const double common = r["mean_rel_l2_at_64px"];
    EXPECT_TRUE(common > 0 && common < 1) << r.dump();
    // The default scene's runs are traced again off their own grid (1.5 times finer).
    if (r["scene"] == "default") {
      ASSERT_TRUE(r.contains("mean_rel_l2_off_grid")) << r.dump();
      const double off = r["mean_rel_l2_off_grid"];
      EXPECT_TRUE(off > 0 && off < 2) << r.dump();
    } else {
      EXPECT_FALSE(r.contains("mean_rel_l2_off_grid")) << r.dump();
    }
    // A run on one thread writes the same STL as on every core, byte for byte.
    if (r.contains("threads")) {
      ASSERT_TRUE(r.contains("stl_same_as_all_cores")) << r.dump();
      EXPECT_TRUE(r["stl_same_as_all_cores"].get<bool>()) << r.dump();
    } else {
      EXPECT_FALSE(r.contains("stl_same_as_all_cores")) << r.dump();
    }
    // A repeated run keeps its fastest process, and every repeat wrote the same STL.
    const auto planned = std::find_if(suite.begin(), suite.end(),
                                      [&](const BenchRun& b) { return b.id() == r["id"]; });
    ASSERT_NE(planned, suite.end()) << r.dump();
    if (planned->repeats > 1) {
      ASSERT_TRUE(r.contains("repeat_wall_s")) << r.dump();
      const std::vector<double> walls = r["repeat_wall_s"];
      ASSERT_EQ(walls.size(), size_t(planned->repeats)) << r.dump();
      EXPECT_EQ(r["wall_s"].get<double>(), *std::min_element(walls.begin(), walls.end()));
      EXPECT_TRUE(r["repeats_same_stl"].get<bool>()) << r.dump();
    } else {
      EXPECT_FALSE(r.contains("repeat_wall_s")) << r.dump();
    }
    ids.insert(r["id"]);
  }
  EXPECT_EQ(
      std::count_if(suite.begin(), suite.end(), [](const BenchRun& r) { return r.repeats > 1; }),
      1);
  EXPECT_EQ(std::count_if(suite.begin(), suite.end(), [](const BenchRun& r) { return r.threads; }),
            1);
  for (const BenchRun& r : suite) EXPECT_TRUE(ids.count(r.id())) << r.id();
  EXPECT_FALSE(j["pareto_front"].empty());
  // The program's start alone: measured, and shorter than any whole design process.
  ASSERT_TRUE(j.contains("program_start_s")) << j.dump();
  const double start = j["program_start_s"];
  EXPECT_GT(start, 0);
  for (const auto& r : j["runs"]) EXPECT_LT(start, r["wall_s"].get<double>()) << r.dump();
  // The tracer fixture's paths cross the facet sheet once and reach a receiver or miss it: every
  // path is traced as one to max_depth segments (a count, not a timing).
  const double per_path = j["tracer"]["segments_per_path"];
  EXPECT_GE(per_path, 1.0);
  EXPECT_LE(per_path, 12.0);
  EXPECT_NEAR(j["tracer"]["ratio"].get<double>(),
              j["tracer"]["segments_per_s"].get<double>() /
                  j["tracer"]["raw_rtcIntersect1_rays_per_s"].get<double>(),
              1e-9);

  // The CSV has a row per run, stage and pattern, every run among them.
  std::ifstream csv(dir.file("b/bench.csv"));
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line.rfind("run,scene,config,cells", 0), 0u) << line;
  std::set<std::string> csv_runs;
  int rows = 0;
  while (std::getline(csv, line)) {
    ++rows;
    csv_runs.insert(line.substr(0, line.find(',')));
  }
  EXPECT_EQ(csv_runs, ids);
  EXPECT_GE(rows, int(4 * suite.size()));  // four stages at least

  // The plots are SVG, beside the bench output and beside the doc: a marker per run on the
  // error-against-time plot, every configuration in its legend.
  for (const char* f :
       {"b/error_vs_time.svg", "b/scaling.svg", "b/tracer.svg", "doc/bench/error_vs_time.svg"}) {
    const std::string svg = readText(dir.file(f));
    EXPECT_EQ(svg.rfind("<svg xmlns=\"http://www.w3.org/2000/svg\"", 0), 0u) << f;
    EXPECT_EQ(svg.substr(svg.size() - 7), "</svg>\n") << f;
  }
  const std::string evt = readText(dir.file("b/error_vs_time.svg"));
  size_t markers = 0;
  for (size_t p = evt.find("width=\"8.0\""); p != std::string::npos;
       p = evt.find("width=\"8.0\"", p + 1))
    ++markers;
  EXPECT_GE(markers, suite.size());  // one per run, and the Pareto front's on top
  for (const char* cfg : {"joint-pmf", "joint-pmf+opt", "lbfgs", "lbfgs+place", "Pareto front"})
    EXPECT_NE(evt.find(std::string(">") + cfg + "<"), std::string::npos) << cfg;
  EXPECT_NE(readText(dir.file("b/scaling.svg")).find("Time against cells"), std::string::npos);
  const std::string doc = readText(dir.file("doc/benchmarks.md"));
  for (const BenchRun& r : suite) EXPECT_NE(doc.find(r.scene), std::string::npos) << r.scene;
  EXPECT_NE(doc.find("caustica bench"), std::string::npos);
  EXPECT_NE(doc.find(j["machine"].get<std::string>()), std::string::npos);
  EXPECT_NE(doc.find("the fastest of 2 processes"), std::string::npos);
  EXPECT_NE(doc.find("the same STL every time"), std::string::npos);
}

TEST(Bench, UnknownSuiteIsAClearError) {
  TempDir dir;
  std::string out;
  EXPECT_EQ(runCommand(causticaBinary() + " bench --suite huge -o " + dir.file("b"), &out), 2)
      << out;
  EXPECT_NE(out.find("--suite"), std::string::npos) << out;
  EXPECT_NE(out.find("smoke"), std::string::npos) << out;
  EXPECT_NE(out.find("full"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.file("b/bench.csv")));
}

}  // namespace
}  // namespace caustica
