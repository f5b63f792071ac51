// The `lbfgs` solver: every cell's direction optimised at once against every pattern, by
// L-BFGS on the footprint model, coarse to fine over an image pyramid (docs/solvers.md).
//
// Cell c's beam lands on receiver k as a box of the cell's size centred at x_c + d_k t_c, with
// t_c = (d_x/d_z, d_y/d_z) its direction in air; the images are the boxes' exact overlaps with
// the pixels, so the loss sum_k w_k ||E_k - T_k||^2 / ||T_k||^2 is piecewise quadratic in the
// landing points and its gradient is exact and cheap. Directions are kept inside the cone the
// tilt limit allows by a smooth change of variables. Deterministic for any thread count.
#pragma once

#include <array>
#include <vector>

#include "image/targets.h"
#include "scene/scene.h"
#include "solver/solver.h"

namespace caustica {

struct LbfgsOptions {
  int iterations = 60;  ///< L-BFGS iterations per pyramid level
  int history = 8;      ///< correction pairs kept
  int coarsest_pixels =
      4;  ///< the pyramid starts where the smaller image side has this many pixels
  double smoothness = 0.0;  ///< weight of sum over neighbours |t_c - t_c'|^2 (walls), see docs
  double guide_smoothness = 0.03;  ///< extra neighbour weight of a first pass on the finest level
  /// Extra weight of the squared error where the (level's) target is dark, under
  /// kDarkFraction of its max: 0 weighs every pixel alike; larger keeps dark areas darker at
  /// some cost in rel_l2 (docs/solvers.md).
  double dark_weight = 0.0;
  /// Weight of the mean squared curl of the facets' slopes over the grid's 2 x 2 loops of
  /// cells (in cell sizes): the height that no choice of heights closes, which the walls take
  /// up. 0 leaves the slopes free; larger makes the front closer to one continuous surface,
  /// with lower walls, at some cost in rel_l2 (docs/solvers.md).
  double integrability = 0.0;
  double margin = 0.5;  ///< dark margin around every image, a fraction of its size per side
  /// The solve sees every target on a grid this many times finer per axis than its receiver
  /// (solveLbfgs; the pyramid still stops at twice as many pixels per side as the cells). On
  /// the receiver's own grid the cells settle into a lattice that only that grid and its
  /// divisors read as the image: the single star at 64^2 cells, solved on 64 px and traced on
  /// 100 px, reads 0.218; solved on 128 px, 0.061 (docs/solvers.md).
  int supersample = 2;
  /// With supersample > 1, the finest level also compares its image summed back to the
  /// receivers' own grid, with this weight relative to the fine term: the fine grid keeps the
  /// light even inside every receiver pixel, this term keeps the receiver grid's accuracy.
  double receiver_weight = 1.0;
  /// Every level's images are also compared at coarse_levels coarser copies (each half the
  /// last one's side, tent-filtered), each with weight coarse_weight relative to the level's
  /// own term: their residuals, interpolated back, pull light left in dark areas towards where
  /// it is missing (docs/solvers.md). coarse_weight 0 compares the level's images only; -1
  /// is 16, for any number of patterns.
  int coarse_levels = 4;
  double coarse_weight = -1;
  int refine_levels =
      4;  ///< grids started from their half grid: the finest pyramid levels then run
  int refine_iterations = 20;  ///< L-BFGS iterations per level on those grids
  /// Grids of 65 to 128 cells per side: solved directly and from their half grid, the one with
  /// the better fast-model image kept (Best), or one way only (for tests and studies). Smaller
  /// grids are always solved directly, larger ones from their half grid.
  enum class Start { Best, Direct, HalfGrid } start = Start::Best;
  /// Every straight-through start moved by a deterministic pseudo-random amount, uniform in
  /// +-start_jitter, in every cell variable: how much the result depends on the path.
  double start_jitter = 0.0;
  /// Also solve from this many more jittered starts (each moved +-0.01 beyond start_jitter) and
  /// keep the solve whose fast-model image, on the receiver's own grid, is the closest to the
  /// targets; grids above 128 cells per side restart
  /// their base grid (docs/solvers.md). -1: 4 for one pattern, 2 for several, where the grid
  /// asked for has at most 64 cells per side (a solve there takes under a second), none on
  /// larger grids.
  int restarts = -1;
  /// Also move every receiver, within max_shift of its size in x and y and
  /// max_distance_change of its distance (the screens then go where the report says).
  bool place_receivers = false;
  double max_shift = 0.15;
  double max_distance_change = 0.2;
};

struct LbfgsReport {
  std::vector<double> loss_per_level;  ///< loss at the end of every level, coarse to fine
  int evaluations = 0;                 ///< loss and gradient evaluations in all
  double max_deflection_tan = 0;       ///< radius of the feasible disc of t used
  std::vector<std::array<double, 3>> receiver_moves;  ///< place_receivers: (x, y, distance) mm each
  /// Where several solves were compared (restarts, the half grid's start): their scores in
  /// order (straight through, each restart, from the half grid; the fast model's mean rel_l2,
  /// or the loss with place_receivers) and the one kept. The outermost grid that compared.
  std::vector<double> start_scores;
  int start_kept = 0;
};

/// Solves the refraction direction of every cell. `targets` on their receivers (worked on
/// opts.supersample times finer), the light and the tilt limit from `scene`.
DirectionField solveLbfgs(const Scene& scene, const std::vector<Target>& targets,
                          const LbfgsOptions& opts, LbfgsReport* report = nullptr);

/// The loss the finest pyramid level minimises and its gradient with respect to the solver's
/// variables s (two per cell; s = 0 is straight through; with opts.place_receivers three more
/// per pattern, 0 = in place), for tests and benchmarks (on the supersampled grid, with the
/// receiver grid's term).
double lbfgsFinestLoss(const Scene& scene, const std::vector<Target>& targets,
                       const LbfgsOptions& opts, const std::vector<double>& s,
                       std::vector<double>& grad);

}  // namespace caustica
