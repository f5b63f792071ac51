// Helpers shared by the tests: temporary folders, simple meshes, scenes written to disk.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "examples/examples.h"
#include "image/image.h"
#include "scene/scene.h"

namespace caustica::testing {

/// A fresh, empty folder under the system's temp folder, removed when the object dies.
class TempDir {
 public:
  TempDir();
  ~TempDir();
  const std::string& path() const { return path_; }
  std::string file(const std::string& name) const { return path_ + "/" + name; }

 private:
  std::string path_;
};

/// A closed box [-w/2, w/2] x [-h/2, h/2] x [0, top(x)], top(x) = t + slope_x * x: a slab when
/// slope_x = 0, a prism otherwise. Outward-oriented.
TriMesh makeBox(double w, double h, double t, double slope_x = 0.0);

/// A scene with one pattern per (name, distance, size) and a uniform (all-white) image each;
/// written as JSON with its images into `dir`. Returns the scene file.
struct PatternDesc {
  std::string name;
  double distance;
  double size_w, size_h;
  Image image;  ///< empty: a uniform image
};
std::string writeTestScene(const std::string& dir, double width, double height, int nx, int ny,
                           double thickness, const std::vector<PatternDesc>& patterns,
                           int rays_per_cell = 16, double max_tilt = 30.0);

/// An image of `n` x `n` pixels lit (value 1) where `inside(col, row)`.
template <class F>
Image maskImage(int n, F inside) {
  Image img(n, n, 0.f);
  for (int r = 0; r < n; ++r)
    for (int c = 0; c < n; ++c)
      if (inside(c, r)) img.at(c, r) = 1.f;
  return img;
}

/// The whole file as JSON (throws on a missing or malformed file).
nlohmann::json readJsonFile(const std::string& path);

/// Path of the caustica binary built next to the tests.
std::string causticaBinary();

/// Runs a shell command, returns its exit status; stdout+stderr go to `output` when given.
int runCommand(const std::string& cmd, std::string* output = nullptr);

/// Writes the bundled example `name` to DIR/scene, designs it into DIR/out with `options`
/// (added to the command line) and returns DIR/out/metrics.json; a failed command is a test
/// failure (and an empty result).
nlohmann::json designExample(const std::string& name, const std::string& dir,
                             const std::string& options = "");

}  // namespace caustica::testing
