// The design as one typed record: everything `caustica design` decides, builds, traces and
// writes, filled stage by stage (pipeline/design.cpp) and serialised in one place
// (pipeline/serialize.h: metrics.json, report.json; pipeline/report_content.cpp: the report).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "export/export.h"
#include "export/step.h"
#include "geometry/facets.h"
#include "geometry/solid.h"
#include "geometry/validate.h"
#include "image/targets.h"
#include "pipeline/outputs.h"
#include "report/precision.h"
#include "report/report.h"
#include "scene/illumination.h"
#include "scene/scene.h"
#include "solver/candidates.h"
#include "solver/pattern_pairs.h"
#include "solver/solver.h"

namespace caustica {

/// One facet-height mode's solid, for the comparison of the two modes.
struct HeightModeSummary {
  std::string mode;  ///< "equal", "integrated" or "sparse"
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
  double amount = 0, blend = 0, max_slope_deg = 0;  ///< blend: blendWidth(amount)
  std::vector<double> rel_l2, ssim;                 ///< per pattern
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

/// One ball-end tool tried: the traced error of the surface it cuts.
struct MillingRow {
  double radius_mm = 0;
  std::vector<double> rel_l2;  ///< per pattern, at the stl stage's rays
  double increase = 0;         ///< worst relative rel_l2 increase over the stl stage
  double cut_fraction = 0;     ///< the front under sub-facets the ball cannot reach whole
  bool within_tolerance = false;
  int sub_facets = 0;  ///< per cell side: the resolution of the cut surface traced
  /// The sub-facets were graded: that fine within reach of the cells' edges, coarser over each
  /// cell's middle, which the ball does not reach (geometry/milling.h).
  bool graded = false;
};

/// Which ball-end tool can cut the part, and what it costs the image (pipeline/milling_study.h).
struct MillingStudy {
  double tolerance = 0.10;  ///< the relative rel_l2 increase allowed
  int samples_per_cell = 0;
  double pitch_mm = 0;  ///< the sampled surface's (and the toolpath's) step
  std::vector<MillingRow> rows;
  ToolLimit limit;
  std::string stl, plot;  ///< object_milled.stl and its curve, relative to the output folder
  double seconds = 0;
};

/// What pattern k's light can show at its receiver: an extended source blurs every detail by
/// the size of the source's image that each cell throws there.
struct SourceBlur {
  std::string pattern, light;  ///< light: its name, or its type for the one light
  double blur_mm = 0;          ///< the source's image (0: a point light or a parallel beam)
  double pixel_mm = 0;         ///< the pattern's pixel (the geometric mean of its sides)
  double cell_mm = 0;          ///< a cell's beam at the receiver (the geometric mean)
  /// The finest detail grid the source resolves over the pattern's width (width / blur);
  /// infinite without blur.
  double resolvable_cells = 0;
};

/// object.step: what OCCT built, checked and wrote, or why it was not written.
struct StepRecord {
  bool written = false;
  std::string skipped;  ///< why not, when not written
  StepSummary summary;
};

/// One step of the design and the wall-clock seconds it took: metrics.json's "profile", the
/// bench's profile table.
struct ProfileStep {
  std::string step;
  double seconds = 0;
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
  std::vector<Illumination> lights;     ///< every scene light at every cell (scene.lights' order)
  std::vector<SourceBlur> source_blur;  ///< per pattern
  std::vector<PatternPair> pattern_pairs;  ///< what patterns lit by one light demand of each other
  FacetField facets;

  // What was built and traced.
  TriMesh solid;  ///< the closed solid, float32 coordinates, as written
  SolidStats solid_stats;
  MeshCheck check;  ///< CGAL's check of `solid`
  /// Embree's BVH of `solid`, built once for the closed trace, the report's probes and the
  /// preview (each build of a 256² solid takes about half a second).
  std::shared_ptr<const Tracer> solid_tracer;
  std::vector<StageResult> stages;  ///< model, facets, closed, stl (and smoothed)
  HeightComparison heights;
  std::optional<SmoothingReport> smoothing;
  std::optional<MillingStudy> milling;
  std::string milling_skipped;  ///< why there is no milling study, when there is none
  /// The surface accuracy the image needs, and the form-error study (pipeline/form_study.h).
  PrecisionReport precision;

  // What was written.
  std::vector<ExportedFile> exports;
  StepRecord step;
  HeightmapInfo heightmap;
  double seconds_total = 0;
  std::vector<ProfileStep> profile;  ///< in the order run; the rest of seconds_total: "other"
};

}  // namespace caustica
