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

namespace caustica {

struct DirectionField {
  int nx = 0, ny = 0;
  std::vector<Vec3> dirs;  ///< per cell: unit direction leaving the facet (air)
  /// Cells whose joint pmf is zero everywhere (the seed's missing cells); they fall back to the
  /// weighted sum of the patterns' pmfs.
  size_t missing = 0;
  /// Missing cells that cannot reach a lit pixel of any pattern; they keep a flat facet.
  size_t unreachable = 0;
  std::vector<uint8_t> missing_mask;  ///< per cell: 0 ok, 1 missing, 2 unreachable
};

struct JointPmfOptions {
  bool sample = true;  ///< seeded sampling (the seed's); false: the most probable direction
  uint64_t seed = 1;
};

/// Solves the refraction direction of every cell. Deterministic for a seed, any thread count.
DirectionField solveJointPmf(const Scene& scene, const std::vector<Target>& targets,
                             const DirectionGrid& candidates, const JointPmfOptions& opts);

}  // namespace caustica
