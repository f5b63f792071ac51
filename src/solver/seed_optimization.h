// The seed's two-step optimisation as the joint-pmf solver runs it (scene.optimize): every step
// measured by the fast model (the cost it optimises) and re-traced, with the seed's cell maps
// (green: cannot be reconstructed, blue: added by shape extension). The algorithms are in
// solver/optimize.h; this is the run and its typed report.
#pragma once

#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "solver/optimize.h"
#include "solver/solver.h"

namespace caustica {

/// One state of the optimisation (none, placement, shape) as metrics.json and the report show it.
struct OptimizationStep {
  struct Pattern {
    std::string name;
    double model_rel_l2 = 0, cost_term = 0, traced_rel_l2 = 0, dark_fraction = 0;
    size_t missing_pixels = 0;
    std::string map;  ///< the cell map, relative to the output folder
  };
  std::string name;
  double cost = 0, seconds = 0;
  size_t missing_pixels = 0;
  std::vector<Pattern> patterns;
};

struct PlacementSummary {
  PlacementResult annealing;
  double full_resolution_cost = 0;
  bool kept = false;  ///< the placement lowered the full-resolution cost
  struct Receiver {
    std::string name;
    Placement move;  ///< zero when not kept
    double center_x = 0, center_y = 0, distance = 0, size_w = 0, size_h = 0;  ///< where it is now
  };
  std::vector<Receiver> receivers;
};

/// Step 2's result without its images and solve (ShapeResult's scalars).
struct ShapeSummary {
  bool needed = false;
  size_t missing_before = 0, missing_after = 0, extension_pixels = 0;
  double max_radius_px = 0, radius_px = 0, amount = 0, miss_floor = 0, max_miss_fraction = 0;
  int evaluations = 0;
  std::vector<ShapeResult::Trial> trials;
  std::vector<double> dark_before, dark_after;
};

struct OptimizationReport {
  std::vector<OptimizationStep> steps;
  std::optional<PlacementSummary> placement;  ///< when step 1 ran
  std::optional<ShapeSummary> shape;          ///< when step 2 ran
  double seconds = 0;
};

struct OptimizationResult {
  Scene scene;                  ///< with the adjusted receivers (step 1)
  std::vector<Target> targets;  ///< on those receivers
  DirectionField field;         ///< the directions the optimisation settled on
  OptimizationReport report;
};

/// The seed's two-step optimisation as scene.optimize asks: writes out_dir/optimize/<step>/
/// cell maps; `trace` (when set) gives every step's traced rel_l2.
OptimizationResult runOptimization(const Scene& scene, const std::vector<Target>& targets,
                                   const JointPmfOptions& solver, const std::string& out_dir,
                                   const TraceDirections& trace, std::ostream& log);

}  // namespace caustica
