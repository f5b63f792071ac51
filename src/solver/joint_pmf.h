// The seed's solver (Tandianus, Johan and Seah, WSCG 2012): every pattern is a pmf over its
// pixels; for cell i and candidate direction x, P_i(x) is proportional to the product over
// patterns k of f_k(g_k(i, x))^w_k, where g_k is the pixel of pattern k the ray hits. Each cell
// takes a direction sampled from P_i (seeded), or P_i's mode.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "image/targets.h"
#include "scene/scene.h"
#include "solver/candidates.h"
#include "solver/solver.h"

namespace caustica {

struct JointPmfOptions {
  bool sample = true;  ///< seeded sampling (the seed's); false: the most probable direction
  uint64_t seed = 1;
  /// Lets light miss patterns (the seed's step 2): a dark or missed pixel of pattern k counts
  /// as `miss_floor` times pattern k's mean lit pmf value in the product instead of zero. The
  /// driver pattern (the one with the fewest candidates on its lit pixels, whose lit pixels the
  /// product is evaluated over) cannot be missed.
  double miss_floor = 0;
  /// When set, receives per pattern a mask (res_x * res_y) of the pixels some candidate with a
  /// positive joint pmf lands on: the pixels the solver can reconstruct. Needs miss_floor = 0.
  std::vector<std::vector<uint8_t>>* reachable = nullptr;
  /// When set, receives per pattern the expected flux image of the sampling: every cell's
  /// light spread over its candidates in proportion to P_i, each landing point's pixel taking
  /// its share (a fraction of the light inside the glass, Fresnel-weighted).
  std::vector<Image>* expected = nullptr;
  /// With `expected`: receives the expected light leaving the object (all receivers' images
  /// count only what lands on them), in the same units.
  double* expected_out = nullptr;
};

/// Solves the refraction direction of every cell. Deterministic for a seed, any thread count.
DirectionField solveJointPmf(const Scene& scene, const std::vector<Target>& targets,
                             const DirectionGrid& candidates, const JointPmfOptions& opts);

}  // namespace caustica
