// The milling study: the surface a 3-axis ball-end mill of radius r leaves (the front closed by
// the ball, geometry/milling.h) built as a solid and traced at the stl stage's rays, for tools
// from 0.1 mm up; the largest radius whose error stays within the tolerance is the shop's
// answer, and its solid is written as object_milled.stl (see docs/fabrication.md).
#pragma once

#include <ostream>

#include "pipeline/record.h"

namespace caustica {

/// Runs the study on the design's facets against its stl stage (the last stage); writes
/// out_dir/object_milled.stl (CGAL-checked) and out_dir/milling.svg. Tools whose ball the
/// sampling cannot resolve within 4096 samples across are not tried; when no tool is left the
/// study has no rows and writes nothing.
MillingStudy runMillingStudy(const DesignRecord& r, std::ostream& log);

}  // namespace caustica
