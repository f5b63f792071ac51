// The design as one typed record: everything `caustica design` decides, builds, traces and
// writes, filled stage by stage (pipeline/design.cpp) and serialised in one place
// (pipeline/serialize.h: metrics.json, report.json; pipeline/report_content.cpp: the report).
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "export/export.h"
#include "geometry/facets.h"
#include "geometry/solid.h"
#include "geometry/validate.h"
#include "image/targets.h"
#include "pipeline/outputs.h"
#include "scene/scene.h"
#include "solver/candidates.h"
#include "solver/solver.h"

namespace caustica {

/// One facet-height mode's solid, for the comparison of the two modes.
struct HeightModeSummary {
  std::string mode;  ///< "equal" or "integrated"
  SolidStats solid;
  double flux_hitting_walls = 0;
  double min_corner_z_mm = 0;
  std::vector<double> closed_rel_l2;  ///< per pattern
};

struct HeightComparison {
  std::string used;
  bool compared = false;                 ///< false above the cell limit unless asked for
  std::vector<HeightModeSummary> modes;  ///< the used mode first
};

/// One smoothing amount tried: its traced fidelity and shape.
struct SmoothingRow {
  double amount = 0, crease_sharpness = 0, max_slope_deg = 0;
  std::vector<double> rel_l2, ssim;  ///< per pattern
  size_t triangles = 0;
  bool within_tolerance = false;
};

struct SmoothingReport {
  double tolerance = 0;
  std::vector<SmoothingRow> table;
  std::optional<double> chosen_amount;  ///< none stays within the tolerance: empty
  std::optional<MeshCheck> mesh;        ///< the chosen solid's CGAL check
  std::vector<ExportedFile> files;      ///< the chosen solid in every format
  std::string plot;                     ///< the trade-off as SVG, relative to the output folder
};

struct DesignRecord {
  // What was asked.
  std::string scene_path;  ///< the scene file designed
  std::string out_dir;
  Scene scene;                  ///< with the receivers where the screens must go
  std::vector<Target> targets;  ///< on those receivers
  std::vector<std::string> warnings;

  // What the solver decided.
  SolveResult solve;
  DirectionGrid grid;  ///< the candidate directions on the final receivers (d_in: light in glass)
  FacetField facets;

  // What was built and traced.
  TriMesh solid;  ///< the closed solid, float32 coordinates, as written
  SolidStats solid_stats;
  MeshCheck check;                  ///< CGAL's check of `solid`
  std::vector<StageResult> stages;  ///< model, facets, closed, stl (and smoothed)
  HeightComparison heights;
  std::optional<SmoothingReport> smoothing;

  // What was written.
  std::vector<ExportedFile> exports;
  HeightmapInfo heightmap;
  double seconds_total = 0;
};

}  // namespace caustica
