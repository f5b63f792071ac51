// The mesh quality report: what a fabricator needs to accept a mesh (validity, thickness,
// steps, tilts, triangle quality, millability, printing notes), as typed data. Works on any
// mesh, broken ones too. The report files are written from a Document (report/document.h);
// pipeline/report_content.cpp assembles it, pipeline/serialize.h writes report.json.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "geometry/planar_regions.h"
#include "geometry/validate.h"

namespace caustica {

class Tracer;

struct ReportOptions {
  double tool_radius_mm = 1.0;  ///< ball-end tool for the 3-axis milling check
  double ior = 1.49;            ///< for the total-internal-reflection limit of facet tilts
  int probe_grid = 256;         ///< vertical probe rays per side for thickness and heightfield
  /// The CGAL check of this very mesh when the caller has just made it (the design has); null:
  /// the report checks the mesh itself.
  const MeshCheck* check = nullptr;
  /// Embree's BVH of this very mesh when the caller has one (the design has); null: the report
  /// builds its own for its probes.
  const Tracer* tracer = nullptr;
  /// The planar regions of this very mesh when the caller has them (the design's solid
  /// carries its re-cut's); null or empty: the report finds them itself.
  const std::vector<PlanarRegion>* regions = nullptr;
  double min_thickness_mm = 1.0;   ///< the thinnest the part may be (the scene's min_thickness)
  double layer_height_mm = 0.025;  ///< the printer's layer (a fine resin print)
  double density_g_cm3 = 1.18;     ///< PMMA (cast acrylic)
  std::string material = "PMMA (acrylic)";
  double stock_margin_mm = 2.0;  ///< stock to order: the bounding box plus this on every side
};

/// One thing that decides a verdict, passed or failed, in words with its numbers.
struct Reason {
  bool ok = true;
  std::string text;
};

/// Whether a process can make the part as designed, and why.
struct ProcessVerdict {
  bool ready = false;
  std::vector<Reason> reasons;
};

/// The fabricator's answer first: ready to mill, ready to print, both, or not ready.
struct Verdict {
  ProcessVerdict mill, print;
  std::string summary;  ///< "ready to mill and to print", "ready to mill", ..., "not ready"
};

/// What to order and what the part weighs.
struct MaterialReport {
  std::string material;
  double density_g_cm3 = 0, volume_mm3 = 0, mass_g = 0;
  Vec3 size_mm;   ///< bounding box
  Vec3 stock_mm;  ///< bounding box plus the margin on every side, rounded up to whole mm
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
  /// Printing with the back face down: the front area whose tilted planar facets rise less than
  /// one layer across themselves (they print as flat terraces, their tilt lost), and the
  /// largest layer that keeps that under 5% of the front. Empty when the mesh has no planar
  /// regions (not a closed 2-manifold).
  double layer_height_mm = 0;
  std::optional<double> flat_in_print_fraction, layer_for_5_percent_mm;
  std::vector<std::string> notes;  ///< for the fabricator, in words
};

/// The largest ball-end tool whose cut surface keeps the traced error within the tolerance
/// (the design's milling study, pipeline/milling.h), for the verdict.
struct ToolLimit {
  double radius_mm = 0;       ///< 0: even the smallest tool tried costs more than the tolerance
  double error_increase = 0;  ///< relative rel_l2 increase at that radius (worst pattern)
  double tolerance = 0;       ///< the relative increase allowed
  double smallest_tried_mm = 0;
};

struct MeshReport {
  MeshCheck check;
  FabricationReport fabrication;
  MaterialReport material;
  Verdict verdict;
};

/// The verdict from the checks (validity, thickness, critical angle, heightfield), the tool's
/// reach (the fidelity study's tool limit when given, else the geometric milling check) and
/// the print's layers.
Verdict decideVerdict(const MeshCheck& check, const FabricationReport& f, const ReportOptions& o,
                      const ToolLimit* tool = nullptr);

/// Mesh and fabrication sections of the report (CGAL checks, probes with Embree).
MeshReport analyseMesh(const TriMesh& mesh, const ReportOptions& opts);

/// "outward", "inward" or "unknown (not closed)".
std::string orientationOf(const MeshCheck& c);

}  // namespace caustica
