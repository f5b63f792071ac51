// The seed's two-step optimisation (Tandianus, Johan and Seah, WSCG 2012, slides 19-25 and
// 37-38), for pattern sets the joint pmf cannot reconstruct:
//   step 1 (placement): simulated annealing over every pattern's translation in x, y and z (its
//           receiver distance) and its scale;
//   step 2 (shape):     extend each pattern's region so that missing cells of the others become
//           reachable, and let a bounded fraction of the light miss some patterns.
// Both minimise the seed's cost, the L2 distance between the fast model and the targets
// (docs/solvers.md). Deterministic for a seed, whatever the thread count.
#pragma once

#include <cstdint>
#include <vector>

#include "image/targets.h"
#include "scene/scene.h"
#include "solver/joint_pmf.h"

namespace caustica {

/// The scene with each pattern moved.
Scene placedScene(const Scene& scene, const std::vector<Placement>& placement);

/// The targets' pmfs on the moved receivers of `placed`.
std::vector<Target> placedTargets(const std::vector<Target>& targets, const Scene& placed);

/// The seed's cost, the L2 distance between model and targets: sqrt(sum_k w_k e_k^2 / sum_k w_k)
/// with e_k = ||E_k / out - T_k|| / ||T_k||, where E_k is pattern k's model image, `out` the
/// light leaving the object and T_k the unit-sum target. Light that misses a pattern's
/// rectangle therefore counts as missing from it (unlike rel_l2, which renormalises the
/// render over the rectangle).
double seedCost(const std::vector<Image>& model, double out, const std::vector<Target>& targets,
                std::vector<double>* per_pattern = nullptr);

/// rel_l2 of model images against the targets as docs/metrics.md defines it (both images at
/// unit sum over the rectangle), per pattern.
std::vector<double> modelRelL2(const std::vector<Image>& model, const std::vector<Target>& targets);

/// One joint-pmf solve at full resolution and what the optimisation reads from it.
struct SolveEvaluation {
  DirectionField field;
  std::vector<Image> model;        ///< fast model of the solved facets (equal heights)
  double out = 0;                  ///< light leaving the object (model units)
  double cost = 0;                 ///< seedCost of `model` against the targets
  std::vector<double> cost_terms;  ///< per pattern: e_k of seedCost
  std::vector<double> rel_l2;      ///< per pattern (docs/metrics.md)
  std::vector<double> dark;        ///< per pattern: light landing off its lit pixels / light out
  std::vector<std::vector<uint8_t>> reachable;  ///< per pattern (only when asked)
  /// Per pattern: lit target pixels no candidate with a positive joint pmf lands on (the seed's
  /// green cells), as a mask.
  std::vector<std::vector<uint8_t>> missing;
};

/// Solves with `solve_targets` (the targets, or extended ones) and a miss floor, and measures
/// the result against `targets`. With `want_masks`, fills `reachable` and `missing` (needs
/// miss_floor = 0).
SolveEvaluation evaluateSolve(const Scene& scene, const std::vector<Target>& targets,
                              const std::vector<Target>& solve_targets, const JointPmfOptions& base,
                              double miss_floor, bool want_masks);

struct PlacementResult {
  std::vector<Placement> placement;  ///< per pattern (all zero / scale 1 when nothing helped)
  double coarse_cost_before = 0, coarse_cost_after = 0;  ///< the annealed cost (expected images)
  int iterations = 0, accepted = 0, improved = 0;
  std::vector<double> best_cost_trace;  ///< best coarse cost after every move
  int cells_x = 0, cells_y = 0;         ///< the annealing's grid
};

/// Step 1. Anneals every pattern's placement within `spec`'s bounds; the cost is seedCost of
/// the joint pmf's expected fast-model images on a grid of at most spec.resolution cells per
/// axis (noise-free, so the annealing sees the placement, not the sampling). The best state
/// visited is returned, so the annealed cost never increases.
PlacementResult optimizePlacement(const Scene& scene, const std::vector<Target>& targets,
                                  const PlacementSpec& spec, const JointPmfOptions& solver);

struct ShapeResult {
  bool needed = false;        ///< some lit pixel was unreachable before the step
  size_t missing_before = 0;  ///< lit pixels that cannot be reconstructed, all patterns
  size_t missing_after = 0;
  size_t extension_pixels = 0;  ///< pixels added to the patterns' regions (the seed's blue cells)
  double max_radius_px = 0;     ///< the maximum adjustment: farthest projected missing cell
  double radius_px = 0, amount = 0, miss_floor = 0;  ///< the chosen adjustment
  int evaluations = 0;
  struct Trial {
    double radius_px, amount, miss_floor, cost;
    bool allowed;  ///< within max_miss_fraction for every pattern
  };
  std::vector<Trial> trials;                    ///< every evaluation, in order
  std::vector<Target> solve_targets;            ///< the extended patterns the solver uses
  std::vector<std::vector<uint8_t>> extension;  ///< per pattern: 1 where the region was extended
  std::vector<double> dark_before, dark_after;  ///< per pattern (see SolveEvaluation::dark)
  double cost_before = 0, cost_after = 0;
  SolveEvaluation best;  ///< the accepted solve (the unextended one when nothing helped)
};

/// Step 2 on the (placed) scene. Projects every missing pixel through the cells onto the other
/// patterns, extends their regions there, and searches the extension radius, its brightness
/// and the miss floor (spec.iterations evaluations, pattern search) for the lowest cost with no
/// pattern losing more than spec.max_miss_fraction of the light to its dark area. Keeps the
/// unextended solve unless a setting lowers the cost.
ShapeResult optimizeShape(const Scene& scene, const std::vector<Target>& targets,
                          const ShapeSpec& spec, const JointPmfOptions& solver,
                          const SolveEvaluation& start);

}  // namespace caustica
