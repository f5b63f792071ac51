// The mesh quality report: what a fabricator needs to accept a mesh (validity, thickness,
// steps, tilts, triangle quality, millability, printing notes), as typed data. Works on any
// mesh, broken ones too. The report files are written from a Document (report/document.h);
// pipeline/report_content.cpp assembles it, pipeline/serialize.h writes report.json.
#pragma once

#include <optional>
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

/// Front area in one 2-degree bin of facet tilt.
struct TiltBin {
  double from_deg = 0, to_deg = 0, area_fraction = 0;
};

/// What a ball-end tool milling from above leaves (grey morphology on the probed top surface).
struct MillingCheck {
  double tool_radius_mm = 0, probe_pitch_mm = 0, milling_pitch_mm = 0;
  double uncut_area_fraction = 0, max_uncut_depth_mm = 0;
  std::string note;
};

struct FabricationReport {
  std::optional<double> min_thickness_mm;  ///< empty when no probe crossed the mesh twice
  double max_step_mm = 0, mean_step_mm = 0;
  double front_area_mm2 = 0, wall_area_mm2 = 0, wall_area_fraction = 0;
  double critical_angle_deg = 0, front_beyond_critical_fraction = 0;
  std::vector<TiltBin> tilt_histogram;  ///< non-empty bins only
  double min_triangle_angle_deg = 180, max_aspect_ratio = 0;
  size_t zero_area_triangles = 0;
  bool heightfield = false;  ///< every vertical probe that hit crossed the surface twice
  int probe_grid = 0;
  size_t probes_hit = 0, probes_not_two_crossings = 0;
  std::optional<MillingCheck> milling;
  std::vector<std::string> notes;  ///< for the fabricator, in words
};

struct MeshReport {
  MeshCheck check;
  FabricationReport fabrication;
};

/// Mesh and fabrication sections of the report (CGAL checks, probes with Embree).
MeshReport analyseMesh(const TriMesh& mesh, const ReportOptions& opts);

/// "outward", "inward" or "unknown (not closed)".
std::string orientationOf(const MeshCheck& c);

}  // namespace caustica
