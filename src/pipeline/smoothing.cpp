#include "pipeline/smoothing.h"

#include <algorithm>
#include <chrono>

#include "core/atomic_file.h"
#include "core/error.h"
#include "meshio/mesh_io.h"
#include "report/chart.h"
#include "report/document.h"
#include "smooth/smooth.h"

namespace caustica {
namespace {

using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

/// The trade-off as a plot: amount against rel_l2 per pattern, with each pattern's limit.
std::string tradeOffSvg(const SmoothingReport& r, const std::vector<Target>& targets,
                        const std::vector<PatternMetrics>& faceted) {
  static const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
  ChartSpec spec;
  spec.title = "Smoothing: fidelity against amount";
  spec.x_label = "smoothing amount (blend width / " + formatNumber(kMaxBlend) + " of a cell side)";
  spec.y_label = "rel_l2 (stl stage)";
  spec.width = 640;
  spec.height = 360;
  std::vector<ChartSeries> series;
  for (size_t k = 0; k < targets.size(); ++k) {
    ChartSeries s;
    s.label = targets[k].receiver.name;
    s.colour = colours[k % 5];
    for (const SmoothingRow& row : r.table) {
      s.x.push_back(row.amount);
      s.y.push_back(row.rel_l2[k]);
    }
    series.push_back(s);
    spec.references.push_back({(1 + r.tolerance) * faceted[k].rel_l2, false,
                               targets[k].receiver.name + " limit", s.colour});
  }
  return lineChartSvg(spec, series);
}

/// One amount: the solid, its trace, and whether it stays within the tolerance.
SmoothingRow tryAmount(double amount, const FacetField& facets, const Scene& scene,
                       const std::vector<Target>& targets, const StageResult& faceted_stage,
                       TriMesh& solid) {
  const std::vector<PatternMetrics>& faceted = faceted_stage.patterns;
  SmoothOptions so;
  so.amount = amount;
  solid = smoothSolid(facets, so);
  roundToFloat(solid);
  weldExact(solid);
  const StageResult st = traceStage("smoothed", solid, scene, targets, tracedLike(faceted_stage));
  SmoothingRow row;
  row.amount = amount;
  row.blend = blendWidth(amount);
  row.max_slope_deg = smoothMaxSlopeDeg(solid);
  row.triangles = solid.triangles.size();
  row.within_tolerance = true;
  const double tol = scene.mesh.smooth_tolerance;
  for (size_t k = 0; k < targets.size(); ++k) {
    const PatternMetrics& m = st.patterns[k];
    row.rel_l2.push_back(m.rel_l2);
    row.ssim.push_back(m.ssim);
    // rel_l2 as the tolerance says, and the structure too: a blur can lower rel_l2 while the
    // pattern's shape is gone, so SSIM may not fall by more than the same fraction.
    row.within_tolerance = row.within_tolerance && m.rel_l2 <= (1 + tol) * faceted[k].rel_l2 &&
                           m.ssim >= (1 - tol) * faceted[k].ssim;
  }
  return row;
}

}  // namespace

SmoothingResult runSmoothing(const FacetField& facets, const Scene& scene,
                             const std::vector<Target>& targets, const StageResult& faceted,
                             const std::string& out_dir, const ExportOptions& exports,
                             std::ostream& log) {
  SmoothingResult out;
  SmoothingReport& rep = out.report;
  rep.tolerance = scene.mesh.smooth_tolerance;
  log << "[smoothed] OpenSubdiv limit surfaces, tolerance +" << 100 * rep.tolerance << "% rel_l2\n";
  TriMesh chosen;
  for (double amount : {1.0, 0.5, 0.25, 0.125, 0.0625, 0.03125, 0.015625}) {
    TriMesh solid;
    rep.table.push_back(tryAmount(amount, facets, scene, targets, faceted, solid));
    if (rep.table.back().within_tolerance && !rep.chosen_amount) {
      rep.chosen_amount = amount;
      chosen = std::move(solid);
    }
  }
  if (rep.chosen_amount) {
    const auto t0 = Clock::now();
    const MeshCheck check = checkMesh(chosen);
    if (!check.validSolid())
      throw InternalError("the smoothed solid failed its CGAL check (" + check.problem() +
                          "); nothing was written");
    rep.mesh = check;
    rep.files = exportMesh(out_dir, "object_smooth", chosen, exports);
    out.stage = traceStage("smoothed", readMesh(out_dir + "/object_smooth.stl"), scene, targets,
                           tracedLike(faceted));
    out.stage->seconds = since(t0);
    log << "        smoothing amount " << *rep.chosen_amount
        << " kept (object_smooth.stl, .obj, .ply, .3mf)\n";
  } else {
    log << "        no smoothing amount stays within the tolerance; only the faceted object is "
           "written\n";
  }
  rep.plot = "smoothing.svg";
  writeSvg(out_dir + "/" + rep.plot, tradeOffSvg(rep, targets, faceted.patterns));
  return out;
}

}  // namespace caustica
