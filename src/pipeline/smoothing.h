// The smoothed stage: OpenSubdiv fronts at several amounts, each traced, the strongest within
// the fidelity tolerance kept (see docs/fabrication.md).
#pragma once

#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "pipeline/record.h"

namespace caustica {

struct SmoothingResult {
  SmoothingReport report;
  std::optional<StageResult> stage;  ///< the `smoothed` stage, when an amount was kept
};

/// Builds smooth fronts over `facets` at amounts 1 to 0, traces each, and keeps the strongest
/// whose rel_l2 is at most (1 + scene.mesh.smooth_tolerance) times the faceted stage's and whose
/// SSIM is at least (1 - tolerance) times it, for every pattern: CGAL-checked, written to
/// out_dir/object_smooth.* in every export format, the STL read back and traced. Also writes
/// out_dir/smoothing.svg.
SmoothingResult runSmoothing(const FacetField& facets, const Scene& scene,
                             const std::vector<Target>& targets, const StageResult& faceted,
                             const std::string& out_dir, const ExportOptions& exports,
                             std::ostream& log);

}  // namespace caustica
