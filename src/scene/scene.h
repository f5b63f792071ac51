// The scene: what the user asks for (targets, receivers, light, object, tracing settings).
// Parsed from JSON (mm) with every field checked; see docs/scene.md.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/vec.h"
#include "optics/interaction.h"
#include "optics/light.h"
#include "scene/outline.h"
#include "scene/settings.h"

namespace caustica {

struct ObjectSpec {
  double width = 0;          ///< mm, along x
  double height = 0;         ///< mm, along y
  int nx = 0, ny = 0;        ///< cell grid
  double thickness = 0;      ///< mm, flat back face (z = 0) to the facets' reference plane
  double ior = 1.49;         ///< refractive index (PMMA)
  double max_tilt_deg = 30;  ///< largest facet tilt from the z axis, degrees
  double min_thickness = 1;  ///< mm, thinnest the solid may be anywhere
  double density = 1.18;     ///< g/cm^3, for the report's mass (PMMA: cast acrylic)
  /// Facet heights: "equal" (the seed's), "integrated" (least squares: the smallest walls) or
  /// "sparse" (the mismatch gathered into few steps: fewer walls for a ball-end mill).
  std::string heights = "integrated";
  /// "refract": a transparent slab lit through its flat back face; "mirror": the faceted front
  /// is a mirror lit from the front (the light travels towards -z).
  Surface surface = Surface::Refract;
  Outline outline;  ///< seen from +z; only the cells inside carry light
  /// The side faces: "clear" (polished), "black" (painted or framed: light meeting them is
  /// absorbed) or "auto": black where the design light runs outwards through the glass (a
  /// lamp's spreading rays, a tilted beam), so that light carried out through a side before it
  /// reaches the front is not totally reflected back into the image; clear otherwise.
  std::string sides = "auto";

  double cellWidth() const { return width / nx; }
  double cellHeight() const { return height / ny; }
  /// The fraction of cell (i, j)'s area inside the outline (8 x 8 samples; 1 for a rectangle).
  double insideFraction(int i, int j) const {
    if (outline.kind == Outline::Kind::Rectangle) return 1.0;
    int in = 0;
    for (int sy = 0; sy < 8; ++sy)
      for (int sx = 0; sx < 8; ++sx)
        in += outline.contains(-0.5 * width + (i + (sx + 0.5) / 8) * cellWidth(),
                               -0.5 * height + (j + (sy + 0.5) / 8) * cellHeight(), width, height);
    return in / 64.0;
  }
};

struct PatternSpec {
  std::string name;
  std::string image;              ///< absolute path (resolved against the scene file)
  double distance = 0;            ///< mm, facets' reference plane to the receiver plane
  double size_w = 0, size_h = 0;  ///< mm, the target rectangle on the receiver
  double center_x = 0, center_y = 0;
  double weight = 1;
  int res_x = 0, res_y = 0;  ///< working grid; 0 = the cell grid's resolution
  int light = 0;             ///< index into Scene::lights: the light this pattern is lit by
};

struct TraceSpec {
  int rays_per_cell = 16;  ///< stratified samples per cell area (the least a stage is traced with)
  int max_depth = 12;      ///< interfaces a path may cross before it counts as trapped
  uint64_t seed = 1;
  /// A branch carrying less than this fraction of its ray stops. Fresnel's reflections make
  /// branches of 4%, 0.16%, 0.0064%, ... of their ray: at 1e-3 the solid's traces run 35-40%
  /// fewer segments than at 1e-6, and every metric of the bundled examples reads the same to
  /// five digits (the dropped light, counted as negligible, is under 0.03% of the flux).
  double min_flux = 1e-3;
  /// Branches under this fraction of their ray play Russian roulette (TraceOptions::roulette):
  /// unbiased, and min_flux then no longer applies; 0 keeps every branch down to min_flux.
  double roulette = 0.05;
  /// The design traces the facets and closed stages with more rays (x4 a step) until every
  /// pattern's noise floor is at most this fraction of its rel_l2; 0 traces once.
  double noise_ratio = 0.2;
  int max_rays_per_cell = 1024;  ///< the most rays per cell that raising may reach
};

struct SolverSpec {
  std::string name;         ///< a name from the solver registry (solver/registry.h)
  bool name_given = false;  ///< the scene names the solver
  uint64_t seed = 1;        ///< for solvers that sample
  /// The named solver's own settings (never null in a parsed scene).
  std::shared_ptr<const SolverSettings> settings;
};

struct MeshSpec {
  bool smooth = false;            ///< also build the smoothed stage
  double smooth_tolerance = 0.1;  ///< smoothed rel_l2 may exceed the faceted one by this fraction
};

/// Step 1 of the seed's optimisation: simulated annealing over every pattern's placement.
struct PlacementSpec {
  bool enabled = false;
  int iterations = 600;              ///< annealing moves
  double max_shift = 0.15;           ///< |dx|, |dy| at most this fraction of the pattern's size
  double max_distance_change = 0.2;  ///< |dz| at most this fraction of the pattern's distance
  double min_scale = 0.75, max_scale = 1.25;
  double t_start = 0.02, t_end = 1e-4;  ///< temperatures, geometric schedule, in cost units
  int resolution = 32;  ///< the annealing works on a grid of at most this many cells per axis
  uint64_t seed = 1;
};

/// Step 2: extend the patterns' regions so that missing cells become reachable, and let some
/// light miss some patterns.
struct ShapeSpec {
  bool enabled = false;
  double max_miss_fraction =
      0.1;              ///< light that may miss any one pattern (beyond the unoptimised design)
  int iterations = 12;  ///< evaluations of the search for a good amount
};

struct OptimizeSpec {
  PlacementSpec placement;
  ShapeSpec shape;
};

struct Scene {
  std::string path;  ///< the scene file, for messages
  ObjectSpec object;
  /// The scene file's "light" (one) or "lights" (several, named); never empty. A receiver
  /// records only its pattern's light (each light is switched on on its own).
  std::vector<Light> lights{Light{}};
  std::vector<PatternSpec> patterns;
  TraceSpec trace;
  SolverSpec solver;
  MeshSpec mesh;
  OptimizeSpec optimize;

  /// The light pattern k is lit by.
  const Light& lightOf(size_t k) const { return lights[size_t(patterns[k].light)]; }
  /// The light the facets are designed for where one is needed (pattern 0's).
  const Light& designLight() const { return lightOf(0); }

  /// z of the facets' reference plane (= object.thickness).
  double referenceZ() const { return object.thickness; }
  /// z of pattern k's receiver plane.
  double receiverZ(size_t k) const { return object.thickness + patterns[k].distance; }
};

/// What object.sides decides for this scene (a mirror has no glass to carry light out: never
/// black).
bool blackSides(const Scene& scene);

/// Reads and checks a scene file; `solvers` parses the "solver" section's own fields. Throws
/// InputError naming the file and field on bad input, IoError when the file cannot be read.
Scene loadScene(const std::string& path, const SolverCatalog& solvers);

/// Parses scene JSON text; relative image paths are resolved against `base_dir`.
Scene parseScene(const std::string& json_text, const std::string& source_name,
                 const std::string& base_dir, const SolverCatalog& solvers);

/// The scene as JSON (image paths as given, made relative to `base_dir` when possible).
std::string sceneToJson(const Scene& scene, const std::string& base_dir);

/// Switches the scene to the solver called `name`, with that solver's default settings.
void setSolver(Scene& scene, const SolverCatalog& solvers, const std::string& name);

/// Sets the solver's string setting `field` to `value`, checked as the scene file's would be;
/// `option` (e.g. "--mode") names the source in messages.
void overrideSolverSetting(Scene& scene, const SolverCatalog& solvers, const std::string& field,
                           const std::string& value, const std::string& option);

}  // namespace caustica
