// The mesh quality report: what a fabricator needs to accept a mesh (validity, thickness,
// steps, tilts, triangle quality, millability, printing notes) and, given a scene, how well it
// throws its patterns. Written as report.json, one self-contained report.html (images
// embedded) and report.md. Works on any mesh, broken ones too.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "geometry/validate.h"

namespace caustica {

struct ReportOptions {
  double tool_radius_mm = 1.0;  ///< ball-end tool for the 3-axis milling check
  double ior = 1.49;            ///< for the total-internal-reflection limit of facet tilts
  int probe_grid = 256;         ///< vertical probe rays per side for thickness and heightfield
  /// The CGAL check of this very mesh when the caller has just made it (the design has); null:
  /// the report checks the mesh itself.
  const MeshCheck* check = nullptr;
};

/// Mesh and fabrication sections of the report (CGAL checks, probes with Embree).
nlohmann::json analyseMesh(const TriMesh& mesh, const ReportOptions& opts);

/// One traced stage for the fidelity section: its metrics (as metrics.json holds a stage) and
/// per pattern the image files (target, render, error), relative to the report's folder.
struct FidelityStage {
  nlohmann::json metrics;
  std::vector<std::vector<std::string>> images;  ///< per pattern: target, render, error paths
};

/// Writes DIR/report.json, DIR/report.html and DIR/report.md.
void writeReport(const std::string& dir, const std::string& title,
                 const nlohmann::json& mesh_and_fab, const std::vector<FidelityStage>& fidelity);

}  // namespace caustica
