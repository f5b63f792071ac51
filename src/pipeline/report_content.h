// The quality report's files: report.json (pipeline/serialize.h), and report.html and report.md
// from one Document (report/document.h) with the mesh, fabrication, fidelity, smoothing and
// optimisation sections.
#pragma once

#include <string>

#include "pipeline/serialize.h"

namespace caustica {

/// Writes DIR/report.json, DIR/report.html and DIR/report.md. Fidelity images are read from
/// DIR/targets/<pattern>_target.png and DIR/<stage>/<pattern>_render.png, _error.png.
void writeReport(const std::string& dir, const ReportInput& in);

}  // namespace caustica
