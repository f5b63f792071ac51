// End to end through the caustica binary: design on a small scene, trace, bad input.
#include <gtest/gtest.h>

#include <filesystem>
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

// `caustica` starts caustica-main beside it with glibc's huge-page tunable added to the
// caller's tunables (kept), the arguments and the exit status passed through; without the
// program beside it, a clear error and 127. A script stands in for caustica-main and says
// what it received.
TEST(Cli, LauncherStartsTheProgramWithHugePagesAndPassesEverythingThrough) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / "caustica-launcher-test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  fs::copy_file(causticaBinary(), dir / "caustica");
  const std::string launcher = (dir / "caustica").string();
  std::string out;
  EXPECT_EQ(runCommand(launcher + " design x.json", &out), 127);
  EXPECT_NE(out.find("cannot start"), std::string::npos) << out;
  EXPECT_NE(out.find("caustica-main"), std::string::npos) << out;
  {
    std::ofstream script(dir / "caustica-main");
    script << "#!/bin/sh\necho \"tunables=$GLIBC_TUNABLES\"\necho \"args=$*\"\nexit 3\n";
  }
  fs::permissions(dir / "caustica-main", fs::perms::owner_all);
  EXPECT_EQ(runCommand("env -u GLIBC_TUNABLES " + launcher + " design 'a b' --rays 4", &out), 3);
  EXPECT_NE(out.find("tunables=glibc.malloc.hugetlb=1\n"), std::string::npos) << out;
  EXPECT_NE(out.find("args=design a b --rays 4\n"), std::string::npos) << out;
  EXPECT_EQ(runCommand("GLIBC_TUNABLES=glibc.malloc.check=0 " + launcher, &out), 3);
  EXPECT_NE(out.find("tunables=glibc.malloc.check=0:glibc.malloc.hugetlb=1\n"), std::string::npos)
      << out;
  EXPECT_EQ(runCommand("GLIBC_TUNABLES=glibc.malloc.hugetlb=0 " + launcher, &out), 3);
  EXPECT_NE(out.find("tunables=glibc.malloc.hugetlb=0\n"), std::string::npos) << out;
  fs::remove_all(dir);
}

// The image codec (OpenImageIO) is a module beside the program, loaded while the design
// solves; a program without it stops with an I/O error naming the module before it solves or
// writes anything, and the commands that need no image (--help) run without it.
TEST(Cli, WithoutItsImageCodecModuleADesignStopsAtOnceNamingIt) {
  namespace fs = std::filesystem;
  TempDir dir;
  std::string out;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("scene"), &out), 0)
      << out;
  const fs::path bin = fs::path(causticaBinary()).parent_path();
  ASSERT_TRUE(fs::exists(bin / "caustica-oiio.so"));
  const fs::path lone = dir.file("lone");
  fs::create_directories(lone);
  fs::copy_file(bin / "caustica", lone / "caustica");
  fs::copy_file(bin / "caustica-main", lone / "caustica-main");
  const std::string program = (lone / "caustica").string();
  EXPECT_EQ(runCommand(program + " --help", &out), 0) << out;
  EXPECT_EQ(
      runCommand(program + " design " + dir.file("scene/scene.json") + " -o " + dir.file("out"),
                 &out),
      3)
      << out;
  EXPECT_NE(out.find("caustica-oiio.so"), std::string::npos) << out;
  EXPECT_NE(out.find("is missing"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir.file("out/object.stl")));
  EXPECT_FALSE(fs::exists(dir.file("out/metrics.json")));
}

TEST(Cli, DesignWritesAValidStlWhoseTraceMatchesTheTarget) {
  TempDir dir;
  std::string out;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("scene"), &out), 0)
      << out;
  // A smaller, faster copy of the bundled single-pattern scene.
  auto scene = readJson(dir.file("scene/scene.json"));
  scene["object"]["cells"] = {32, 32};
  scene["patterns"][0]["resolution"] = {16, 16};  // 4 cells per pixel tames the sampling noise
  std::ofstream(dir.file("scene/small.json")) << scene.dump(2);
  ASSERT_EQ(runCommand(causticaBinary() + " design " + dir.file("scene/small.json") + " -o " +
                           dir.file("out") + " --threads 2",
                       &out),
            0)
      << out;
  const TriMesh stl = readMesh(dir.file("out/object.stl"));
  const MeshCheck c = checkMesh(stl);
  EXPECT_TRUE(c.validSolid()) << c.problem();
  const auto m = readJson(dir.file("out/metrics.json"));
  EXPECT_EQ(m["solver"], "lbfgs");  // the default
  EXPECT_EQ(m["cells"][0], 32);
  EXPECT_TRUE(m["mesh"]["closed"].get<bool>());
  EXPECT_TRUE(m["mesh"]["manifold"].get<bool>());
  EXPECT_EQ(m["mesh"]["self_intersections"], 0);
  std::vector<std::string> names;
  for (const auto& s : m["stages"]) names.push_back(s["name"]);
  EXPECT_EQ(names, (std::vector<std::string>{"model", "facets", "closed", "stl"}));
  const auto& stl_stage = m["stages"][3];
  EXPECT_LT(stl_stage["patterns"][0]["rel_l2"].get<double>(), 0.45);
  EXPECT_GT(stl_stage["patterns"][0]["efficiency"].get<double>(), 0.8);
  // The STL stage equals the closed stage within the tracer's noise (the same rays here).
  EXPECT_NEAR(stl_stage["patterns"][0]["rel_l2"].get<double>(),
              m["stages"][2]["patterns"][0]["rel_l2"].get<double>(), 1e-3);
  for (const char* f :
       {"out/targets/star_target.png", "out/stl/star_render.png", "out/stl/star_error.png",
        "out/stl/star_render.exr", "out/closed/star_context.png"})
    EXPECT_TRUE(std::filesystem::exists(dir.file(f))) << f;
}

TEST(Cli, DesignIsDeterministicAcrossThreadCounts) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example default -o " + dir.file("s")), 0);
  auto scene = readJson(dir.file("s/scene.json"));
  scene["object"]["cells"] = {24, 24};
  std::ofstream(dir.file("s/small.json")) << scene.dump(2);
  for (int t : {1, 2})
    ASSERT_EQ(runCommand(causticaBinary() + " design " + dir.file("s/small.json") + " -o " +
                         dir.file("o" + std::to_string(t)) + " --threads " + std::to_string(t)),
              0);
  std::ifstream a(dir.file("o1/object.stl"), std::ios::binary),
      b(dir.file("o2/object.stl"), std::ios::binary);
  const std::string sa((std::istreambuf_iterator<char>(a)), {}),
      sb((std::istreambuf_iterator<char>(b)), {});
  EXPECT_FALSE(sa.empty());
  EXPECT_EQ(sa, sb);
}

TEST(Cli, TraceWritesRendersAndMetrics) {
  TempDir dir;
  std::string out;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("s")), 0);
  ASSERT_EQ(
      runCommand(causticaBinary() + " trace " CAUSTICA_SOURCE_DIR "/meshes/slab_40mm.stl --scene " +
                     dir.file("s/scene.json") + " -o " + dir.file("t"),
                 &out),
      0)
      << out;
  const auto m = readJson(dir.file("t/metrics.json"));
  EXPECT_GT(m["stages"][0]["flux"]["forward"].get<double>(), 0.9);
  EXPECT_TRUE(std::filesystem::exists(dir.file("t/star_render.exr")));
  EXPECT_TRUE(std::filesystem::exists(dir.file("t/star_error.png")));
}

TEST(Cli, BadInputExitsTwoAndWritesNothing) {
  TempDir dir;
  std::string out;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("s")), 0);
  auto scene = readJson(dir.file("s/scene.json"));
  scene["object"]["ior"] = 0.9;
  std::ofstream(dir.file("s/bad.json")) << scene.dump(2);
  EXPECT_EQ(
      runCommand(causticaBinary() + " design " + dir.file("s/bad.json") + " -o " + dir.file("o"),
                 &out),
      2);
  EXPECT_NE(out.find("object.ior: 0.9 is not allowed"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.file("o/object.stl")));
  EXPECT_EQ(
      runCommand(causticaBinary() + " design " + dir.file("s/none.json") + " -o " + dir.file("o"),
                 &out),
      2);
  EXPECT_NE(out.find("does not exist"), std::string::npos) << out;
  EXPECT_EQ(runCommand(causticaBinary() + " design --frobnicate", &out), 2);
  EXPECT_EQ(runCommand(causticaBinary() + " trace " + dir.file("s/scene.json") + " --scene " +
                           dir.file("s/scene.json") + " -o " + dir.file("t"),
                       &out),
            2);
  EXPECT_NE(out.find("unknown mesh type"), std::string::npos) << out;
  // A too-thin object is refused before any file is written.
  scene["object"]["ior"] = 1.49;
  scene["object"]["thickness"] = 2.05;
  scene["object"]["min_thickness"] = 2.0;
  scene["object"]["heights"] = "equal";  // integrated heights would lift the facets instead
  std::ofstream(dir.file("s/thin.json")) << scene.dump(2);
  EXPECT_EQ(runCommand(
                causticaBinary() + " design " + dir.file("s/thin.json") + " -o " + dir.file("thin"),
                &out),
            2);
  EXPECT_NE(out.find("object.thickness"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.file("thin/object.stl")));
}

// The solver's own settings on the command line are checked by the solver's entry, as in the
// scene file: a value it does not allow, or a setting another solver has, is exit 2 naming it.
TEST(Cli, SolverSettingsOnTheCommandLineAreChecked) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example single -o " + dir.file("s")), 0);
  const std::string design =
      causticaBinary() + " design " + dir.file("s/scene.json") + " -o " + dir.file("o");
  std::string out;
  EXPECT_EQ(runCommand(design + " --solver joint-pmf --mode best", &out), 2) << out;
  EXPECT_NE(out.find("--mode: solver.mode: \"best\" is not allowed: \"sample\" or \"mode\""),
            std::string::npos)
      << out;
  EXPECT_EQ(runCommand(design + " --mode mode", &out), 2) << out;  // the scene names lbfgs
  EXPECT_NE(out.find("solver.mode: unknown field"), std::string::npos) << out;
  EXPECT_EQ(runCommand(design + " --optimize sometimes", &out), 2) << out;
  EXPECT_NE(out.find("--optimize: 'sometimes' is not allowed"), std::string::npos) << out;
  EXPECT_FALSE(std::filesystem::exists(dir.file("o/object.stl")));
}

// Sparse heights (object.heights "sparse") on the default pair at 32 x 32 cells: the same image
// within its noise, and a front whose mismatch gathers into fewer steps, so every ball-end tool
// the milling study tries rounds less of it, and costs the image less on the whole (measured:
// the 0.05, 0.1, 0.35 and 1 mm balls cut 4.1, 6.4, 11.5, 19.9% of the front against 4.8, 7.3,
// 14.6, 22.8% and add +4.8, +10.8, +63, +155% against +5.0, +14.5, +124, +205%).
TEST(Cli, SparseHeightsLeaveABallEndToolLessToRound) {
  TempDir dir;
  ASSERT_EQ(runCommand(causticaBinary() + " example default -o " + dir.file("s")), 0);
  auto scene = readJson(dir.file("s/scene.json"));
  scene["object"]["cells"] = {32, 32};
  nlohmann::json milling[2], stl[2];
  const char* modes[2] = {"integrated", "sparse"};
  for (int k = 0; k < 2; ++k) {
    scene["object"]["heights"] = modes[k];
    const std::string path = dir.file(std::string("s/") + modes[k] + ".json");
    std::ofstream(path) << scene.dump(2);
    std::string out;
    ASSERT_EQ(runCommand(causticaBinary() + " design " + path + " --step off --form-study off -o " +
                             dir.file(modes[k]),
                         &out),
              0)
        << out;
    const auto m = readJson(dir.file(std::string(modes[k]) + "/metrics.json"));
    EXPECT_EQ(m["geometry"]["heights"], modes[k]);
    milling[k] = m["milling_study"]["rows"];
    for (const auto& st : m["stages"])
      if (st["name"] == "stl") stl[k] = st["patterns"];
  }
  // The tools both studies traced (the bisection may take them along different paths).
  double increase[2] = {0, 0};
  int common = 0;
  for (const auto& a : milling[0])
    for (const auto& b : milling[1])
      if (a["radius_mm"] == b["radius_mm"]) {
        ++common;
        EXPECT_LT(b["cut_fraction"].get<double>(), a["cut_fraction"].get<double>())
            << a["radius_mm"];
        increase[0] += a["increase"].get<double>();
        increase[1] += b["increase"].get<double>();
      }
  ASSERT_GE(common, 2);
  EXPECT_LT(increase[1], 0.9 * increase[0]);
  for (size_t p = 0; p < stl[0].size(); ++p) {
    const double noise =
        std::max(stl[0][p]["noise_floor"].get<double>(), stl[1][p]["noise_floor"].get<double>());
    EXPECT_NEAR(stl[1][p]["rel_l2"].get<double>(), stl[0][p]["rel_l2"].get<double>(), 2 * noise)
        << "pattern " << p;
  }
}

TEST(Cli, UnwritableOutputIsAnIoError) {
  std::string out;
  EXPECT_EQ(runCommand(causticaBinary() + " example single -o /proc/caustica-cannot-write", &out),
            3)
      << out;
}

}  // namespace
}  // namespace caustica

namespace caustica {
namespace {

/// A default-scene copy big enough to take several seconds.
std::string slowScene(const testing::TempDir& dir) {
  EXPECT_EQ(testing::runCommand(testing::causticaBinary() + " example default -o " + dir.file("s")),
            0);
  std::ifstream in(dir.file("s/scene.json"));
  auto scene = nlohmann::json::parse(in);
  scene["object"]["cells"] = {192, 192};
  std::ofstream(dir.file("s/slow.json")) << scene.dump(2);
  return dir.file("s/slow.json");
}

size_t temporaries(const std::string& dir) {
  size_t n = 0;
  if (!std::filesystem::exists(dir)) return 0;
  for (const auto& e : std::filesystem::recursive_directory_iterator(dir))
    n += e.path().filename().string().rfind(".tmp-", 0) == 0;
  return n;
}

TEST(Cli, SigintAndSigtermStopCleanly) {
  testing::TempDir dir;
  const std::string scene = slowScene(dir);
  for (auto [sig, code] : {std::pair{"INT", 130}, std::pair{"TERM", 143}}) {
    const std::string out = dir.file(std::string("o") + sig);
    std::string text;
    // Start, and interrupt once the design has made its output folder (its handlers are in
    // place by then: a signal before them would find SIGINT ignored, as a background job's
    // is): the run stops with the signal's code in the middle of its work (no STL, no
    // metrics) and leaves no temporary file.
    const std::string cmd = testing::causticaBinary() + " design " + scene + " -o " + out +
                            " & pid=$!; for i in $(seq 600); do [ -d " + out +
                            " ] && break; sleep 0.05; done; sleep 0.5; kill -" + sig +
                            " $pid; wait $pid; rc=$?; echo \"rc=$rc\"";
    ASSERT_EQ(testing::runCommand("bash -c '" + cmd + "'", &text), 0) << text;
    EXPECT_NE(text.find("rc=" + std::to_string(code)), std::string::npos) << text;
    EXPECT_FALSE(std::filesystem::exists(out + "/metrics.json")) << text;
    EXPECT_EQ(temporaries(out), 0u);
    EXPECT_FALSE(std::filesystem::exists(out + "/object.stl")) << "stopped before the STL";
  }
}

TEST(Cli, FullDiskIsAnIoErrorAndKeepsEarlierOutputs) {
  testing::TempDir dir;
  ASSERT_EQ(testing::runCommand(testing::causticaBinary() + " design -o " + dir.file("o")), 0);
  std::ifstream a(dir.file("o/object.stl"), std::ios::binary);
  const std::string before((std::istreambuf_iterator<char>(a)), {});
  std::string text;
  // A 64 KiB file-size limit stands in for a full disk: writes fail with EFBIG.
  const int code = testing::runCommand(
      "bash -c 'ulimit -f 64; " + testing::causticaBinary() + " design -o " + dir.file("o") + "'",
      &text);
  EXPECT_EQ(code, 3) << text;
  EXPECT_NE(text.find("object.stl: write failed"), std::string::npos) << text;
  std::ifstream b(dir.file("o/object.stl"), std::ios::binary);
  EXPECT_EQ(std::string((std::istreambuf_iterator<char>(b)), {}), before);
  EXPECT_EQ(temporaries(dir.file("o")), 0u);
}

}  // namespace
}  // namespace caustica
