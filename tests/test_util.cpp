#include "test_util.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "core/atomic_file.h"

namespace fs = std::filesystem;

namespace caustica::testing {

TempDir::TempDir() {
  std::random_device rd;
  for (int attempt = 0; attempt < 100; ++attempt) {
    fs::path p = fs::temp_directory_path() /
                 ("caustica-test-" + std::to_string(::getpid()) + "-" + std::to_string(rd()));
    if (fs::create_directory(p)) {
      path_ = p.string();
      return;
    }
  }
  throw std::runtime_error("cannot create a temporary folder");
}

TempDir::~TempDir() {
  std::error_code ec;
  fs::remove_all(path_, ec);
}

TriMesh makeBox(double w, double h, double t, double slope_x) {
  TriMesh m;
  const double x0 = -w / 2, x1 = w / 2, y0 = -h / 2, y1 = h / 2;
  auto top = [&](double x) { return t + slope_x * x; };
  m.vertices = {{x0, y0, 0},       {x1, y0, 0},       {x1, y1, 0},       {x0, y1, 0},
                {x0, y0, top(x0)}, {x1, y0, top(x1)}, {x1, y1, top(x1)}, {x0, y1, top(x0)}};
  m.triangles = {{0, 2, 1}, {0, 3, 2},   // bottom, facing -z
                 {4, 5, 6}, {4, 6, 7},   // top
                 {0, 1, 5}, {0, 5, 4},   // y0 side
                 {1, 2, 6}, {1, 6, 5},   // x1 side
                 {2, 3, 7}, {2, 7, 6},   // y1 side
                 {3, 0, 4}, {3, 4, 7}};  // x0 side
  return m;
}

std::string writeTestScene(const std::string& dir, double width, double height, int nx, int ny,
                           double thickness, const std::vector<PatternDesc>& patterns,
                           int rays_per_cell, double max_tilt) {
  nlohmann::json j;
  j["object"] = {{"width", width},
                 {"height", height},
                 {"cells", {nx, ny}},
                 {"thickness", thickness},
                 {"ior", 1.49},
                 {"max_tilt_deg", max_tilt},
                 {"min_thickness", std::min(1.0, thickness / 2)}};
  j["patterns"] = nlohmann::json::array();
  for (const PatternDesc& p : patterns) {
    Image img = p.image.width ? p.image : Image(16, 16, 1.f);
    writeGreyPng(dir + "/" + p.name + ".png", img);
    j["patterns"].push_back({{"name", p.name},
                             {"image", p.name + ".png"},
                             {"distance", p.distance},
                             {"size", {p.size_w, p.size_h}}});
  }
  j["trace"] = {{"rays_per_cell", rays_per_cell}, {"seed", 7}};
  const std::string path = dir + "/scene.json";
  writeFileAtomically(path, [&](std::ostream& o) { o << j.dump(2); });
  return path;
}

std::string causticaBinary() { return CAUSTICA_BINARY; }

int runCommand(const std::string& cmd, std::string* output) {
  std::string full = cmd + " 2>&1";
  FILE* p = ::popen(full.c_str(), "r");
  if (!p) return -1;
  std::array<char, 4096> buf;
  std::string out;
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), p)) > 0) out.append(buf.data(), n);
  int status = ::pclose(p);
  if (output) *output = out;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

nlohmann::json readJsonFile(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

nlohmann::json designExample(const std::string& name, const std::string& dir,
                             const std::string& options) {
  std::string log;
  const int example =
      runCommand(causticaBinary() + " example " + name + " -o " + dir + "/scene", &log);
  EXPECT_EQ(example, 0) << log;
  const int design = runCommand(
      causticaBinary() + " design " + dir + "/scene/scene.json -o " + dir + "/out " + options,
      &log);
  EXPECT_EQ(design, 0) << log;
  if (example != 0 || design != 0) return nlohmann::json::object();
  return readJsonFile(dir + "/out/metrics.json");
}

}  // namespace caustica::testing
