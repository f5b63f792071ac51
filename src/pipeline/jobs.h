// The commands' work, callable from the CLI and from tests: trace a mesh, design an object.
#pragma once

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "geometry/facets.h"
#include "geometry/solid.h"
#include "geometry/validate.h"
#include "pipeline/outputs.h"
#include "solver/joint_pmf.h"
#include "solver/optimize.h"

namespace caustica {

struct TraceJobOptions {
  std::string mesh;       ///< STL, OBJ or PLY
  std::string scene;      ///< scene file: frame, light, receivers, tracing settings
  std::string out_dir;    ///< images and metrics.json go here
  bool progress = false;  ///< show tracing progress on the log (for a terminal)
};

struct TraceJobResult {
  StageResult stage;
  bool flipped = false;  ///< the mesh was inward-oriented and has been flipped for tracing
};

/// `caustica trace`: traces any mesh in the scene's frame and writes renders and metrics.
TraceJobResult runTraceJob(const TraceJobOptions& opts, std::ostream& log);

struct DesignOptions {
  std::string scene;                  ///< empty: the bundled default scene
  std::string out_dir;                ///< empty: out/default, or out/<scene file's stem>
  std::optional<std::string> solver;  ///< overrides solver.name: "joint-pmf" or "lbfgs"
  std::optional<uint64_t> seed;       ///< overrides solver.seed
  std::optional<std::string> mode;    ///< overrides solver.mode ("sample" or "mode")
  bool ascii_stl = false;
  bool progress = false;         ///< show tracing progress on the log (for a terminal)
  double tool_radius_mm = 1.0;   ///< the report's milling check
  bool smooth = false;           ///< also build the smoothed stage (or mesh.smooth in the scene)
  bool compare_heights = false;  ///< compare the height modes above 128 x 128 cells too
  /// Overrides the scene's optimize.*.enabled: "none", "placement", "shape" or "both".
  std::optional<std::string> optimize;
};

struct DesignResult {
  std::string out_dir;
  std::vector<StageResult> stages;
  MeshCheck mesh;
  SolidStats solid;
  size_t missing_cells = 0, unreachable_cells = 0;
  double seconds_total = 0;
};

/// `caustica design`: solve, build the facets and the closed solid, validate, write the STL,
/// re-trace every stage, write metrics.json and images.
DesignResult runDesign(const DesignOptions& opts, std::ostream& log);

}  // namespace caustica

namespace caustica {

struct ReportJobOptions {
  std::string mesh;   ///< any STL, OBJ, PLY or OFF, broken ones too
  std::string scene;  ///< optional: trace the mesh and add the fidelity section
  std::string out_dir;
  double tool_radius_mm = 1.0;
};

/// `caustica report`: report.json, report.html and report.md for any mesh.
nlohmann::json runReportJob(const ReportJobOptions& opts, std::ostream& log);

}  // namespace caustica

namespace caustica {

struct OptimizationResult {
  Scene scene;                  ///< with the adjusted receivers (step 1)
  std::vector<Target> targets;  ///< on those receivers
  DirectionField field;         ///< the directions the optimisation settled on
  double miss_floor = 0;        ///< step 2's miss floor (0 when it did not run or change)
  nlohmann::json json;          ///< costs, placements, shape settings, map files
};

/// The seed's two-step optimisation as scene.optimize asks: writes out_dir/optimize/<step>/
/// cell maps and, after step 1, out_dir/scene_adjusted.json (where the screens must go).
OptimizationResult runOptimization(const Scene& scene, const std::vector<Target>& targets,
                                   const JointPmfOptions& solver, const std::string& out_dir,
                                   std::ostream& log);

struct SmoothingResult {
  nlohmann::json json;               ///< tolerance, the trade-off table, chosen amount, plot
  std::optional<StageResult> stage;  ///< the `smoothed` stage, when an amount was kept
};

/// Builds smooth fronts over `facets` at amounts 1 to 0, traces each, and keeps the strongest
/// whose rel_l2 is at most (1 + scene.mesh.smooth_tolerance) times the faceted stage's and whose
/// SSIM is at least (1 - tolerance) times it, for every pattern: CGAL-checked, written to
/// out_dir/object_smooth.stl, read back and traced. Also writes out_dir/smoothing.svg.
SmoothingResult runSmoothing(const FacetField& facets, const Scene& scene,
                             const std::vector<Target>& targets,
                             const std::vector<PatternMetrics>& faceted, const std::string& out_dir,
                             bool ascii, std::ostream& log);

}  // namespace caustica
