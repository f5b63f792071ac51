// The solver seam: a solver turns the scene and its targets into one refraction direction per
// cell. Each solver is one file with a registry entry (solver/registry.h); the design, the scene
// parser, the command line and the bench read the registry, never a solver's name.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <ostream>
#include <string>
#include <variant>
#include <vector>

#include "image/targets.h"
#include "scene/scene.h"

namespace caustica {

struct DirectionField {
  int nx = 0, ny = 0;
  std::vector<Vec3> dirs;  ///< per cell: unit direction leaving the facet (air)
  /// Cells no pattern set could give a direction to (joint-pmf's missing cells); they fall back
  /// to the weighted sum of the patterns' pmfs.
  size_t missing = 0;
  /// Missing cells that cannot reach a lit pixel of any pattern; they keep a flat facet.
  size_t unreachable = 0;
  std::vector<uint8_t> missing_mask;  ///< per cell: 0 ok, 1 missing, 2 unreachable
};

/// Where pattern k is moved to: centre + (dx, dy) mm, distance + dz mm, size times `scale`.
struct Placement {
  double dx = 0, dy = 0, dz = 0, scale = 1;
};

/// A figure a solver reports about its run (metrics.json's "solver_details").
struct SolverFigure {
  std::string key;
  std::variant<int64_t, double, std::vector<double>> value;
};

/// The Embree-traced rel_l2 per pattern of a direction field's facets (equal heights, the open
/// sheet), for solvers that check candidates against the physics; the design provides it.
using TraceDirections = std::function<std::vector<double>(const Scene&, const std::vector<Target>&,
                                                          const DirectionField&)>;

struct OptimizationReport;  // solver/seed_optimization.h

struct SolveInput {
  const Scene& scene;                  ///< object, light, tilt limit, the solver's settings
  const std::vector<Target>& targets;  ///< on their receivers
  const std::string& out_dir;          ///< for a solver's own diagnostic images
  std::ostream& log;
  TraceDirections trace;  ///< may be empty (then nothing is traced)
};

struct SolveResult {
  DirectionField field;
  /// Set when the solver moved the receivers: the scene with them where the screens must go,
  /// its solver settings saying so (the design writes it as scene_adjusted.json).
  std::optional<Scene> placed_scene;
  std::vector<Placement> moves;  ///< per pattern, with placed_scene
  std::vector<SolverFigure> details;
  /// The seed's two-step optimisation, when the solver ran it (its own metrics and report section).
  std::shared_ptr<const OptimizationReport> optimization;
};

}  // namespace caustica
