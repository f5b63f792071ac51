// The commands' work, callable from the CLI and from tests: trace a mesh, report on a mesh,
// design an object.
#pragma once

#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "pipeline/outputs.h"
#include "pipeline/record.h"
#include "report/report.h"

namespace caustica {

struct TraceJobOptions {
  std::string mesh;       ///< STL, OBJ or PLY
  std::string scene;      ///< scene file: frame, light, receivers, tracing settings
  std::string out_dir;    ///< images and metrics.json go here
  bool progress = false;  ///< show tracing progress on the log (for a terminal)
  /// The direct light: "exact" where the tracer can (a heightfield front), "traced" by the
  /// rays, or "auto": exact when vertical probes find the mesh a heightfield.
  std::string direct = "auto";
};

struct TraceJobResult {
  StageResult stage;
  bool flipped = false;  ///< the mesh was inward-oriented and has been flipped for tracing
};

/// `caustica trace`: traces any mesh in the scene's frame and writes renders and metrics.
TraceJobResult runTraceJob(const TraceJobOptions& opts, std::ostream& log);

struct ReportJobOptions {
  std::string mesh;   ///< any STL, OBJ, PLY or OFF, broken ones too
  std::string scene;  ///< optional: trace the mesh and add the fidelity section
  std::string out_dir;
  double tool_radius_mm = 1.0;
};

/// `caustica report`: report.json, report.html and report.md for any mesh.
MeshReport runReportJob(const ReportJobOptions& opts, std::ostream& log);

/// Largest grid (cells) for which `caustica design` writes object.step without being asked:
/// OCCT takes about 0.4 ms per planar face to build, check and write it (20 s at 128 x 128).
constexpr size_t kStepAutoCells = 128 * 128;

/// Largest grid for which the design runs the milling study unasked: it traces a solid per
/// ball-end radius tried (2 to 9 of them).
constexpr size_t kMillingAutoCells = 64 * 64;

/// Largest grid for which the design runs the form-error study unasked: it traces the open
/// facets up to kFormStudyTraces times.
constexpr size_t kFormStudyAutoCells = 64 * 64;

struct DesignOptions {
  std::string scene;                  ///< empty: the bundled default scene
  std::string out_dir;                ///< empty: out/default, or out/<scene file's stem>
  std::optional<std::string> solver;  ///< overrides solver.name (a name from the registry)
  std::optional<uint64_t> seed;       ///< overrides solver.seed
  /// Overrides of the solver's own string settings, as (field, value), e.g. ("mode", "mode").
  std::vector<std::pair<std::string, std::string>> solver_settings;
  bool ascii_stl = false;
  bool progress = false;         ///< show tracing progress on the log (for a terminal)
  double tool_radius_mm = 1.0;   ///< the report's milling check
  bool smooth = false;           ///< also build the smoothed stage (or mesh.smooth in the scene)
  bool compare_heights = false;  ///< compare the height modes above 128 x 128 cells too
  /// object.step: "auto" (written up to kStepAutoCells cells), "on" or "off".
  std::string step = "auto";
  /// The milling study: "auto" (up to kMillingAutoCells cells), "on" or "off".
  std::string milling = "auto";
  /// The form-error study: "auto" (up to kFormStudyAutoCells cells), "on" or "off".
  std::string form_study = "auto";
  /// Overrides the scene's optimize.*.enabled: "none", "placement", "shape" or "both".
  std::optional<std::string> optimize;
};

/// `caustica design`: solve, build the facets and the closed solid, validate, write the STL
/// and the other exports, re-trace every stage, write metrics.json, images and the report.
DesignRecord runDesign(const DesignOptions& opts, std::ostream& log);

}  // namespace caustica
