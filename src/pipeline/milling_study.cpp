#include "pipeline/milling_study.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <optional>

#include "core/atomic_file.h"
#include "core/error.h"
#include "geometry/milling.h"
#include "geometry/solid.h"
#include "meshio/mesh_io.h"
#include "report/chart.h"

namespace caustica {
namespace {

/// The tools tried, smallest first: common ball-end radii.
constexpr double kRadii[] = {0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0};

std::string plotSvg(const MillingStudy& st) {
  ChartSpec spec;
  spec.title = "Traced error against the ball-end tool";
  spec.x_label = "tool radius (mm)";
  spec.y_label = "rel_l2 increase over the STL (%)";
  spec.width = 560;
  spec.height = 300;
  spec.references.push_back({100 * st.tolerance, false, "tolerance"});
  ChartSeries s;
  s.label = "worst pattern";
  for (const MillingRow& row : st.rows) {
    s.x.push_back(row.radius_mm);
    s.y.push_back(100 * row.increase);
  }
  s.colour = "#1f5fa8";
  return lineChartSvg(spec, {s});
}

/// The study's tools on one design: each tried tool's cut solid, traced against the stl stage.
class ToolStudy {
 public:
  // Sub-facets per cell side at least (subFacetsFor: more for small tools); samples per
  // sub-facet side chosen per radius so that the ball spans at least 4 samples (a smaller ball
  // falls between the samples and cuts nothing).
  static constexpr int kSub = 8;
  // At most kMaxSamples samples across (about 400 MB for the cut's three grids at kSub): tools
  // too small to resolve within that are not tried.
  static constexpr int kMaxSamples = 4096;

  ToolStudy(const DesignRecord& r, MillingStudy& st, std::ostream& log)
      // Sampled and split by the cells' longer side: the shorter is then finer still.
      : r_(r),
        st_(st),
        log_(log),
        cell_(std::max(r.facets.dx(), r.facets.dy())),
        short_(std::min(r.facets.dx(), r.facets.dy())) {
    // The cut never rises above the front's highest corner.
    double top = 0;
    for (size_t c = 0; c < r.facets.cells(); ++c)
      top = std::max(top, r.facets.z0[c] + 0.5 * std::abs(r.facets.a[c]) * r.facets.dx() +
                              0.5 * std::abs(r.facets.b[c]) * r.facets.dy());
    // With a quarter to spare.
    narrowest_ = 1.25 * narrowestCellSide(std::max({r.facets.width, r.facets.height, top}));
    for (double radius : kRadii)
      if (fits(radius, kSub) && buildable(kSub)) radii_.push_back(radius);
    rows_.resize(radii_.size());
  }

  const std::vector<double>& radii() const { return radii_; }
  int samplesFor(double radius, int sub) const {
    return std::max(2, int(std::ceil(cell_ / (sub * 0.5 * radius))));
  }
  double cell() const { return cell_; }

  /// The sub-facets a cell side a tool's row is traced on: a plane per sub-facet overstates
  /// the fillets the ball leaves (a whole sub-facet tilts where only part of it is curved), so
  /// they are at most 0.4 of its radius wide (on the default design's 0.05 mm ball: +174% on
  /// sub-facets 1.6 radii wide, +38% at 0.8, +19% at 0.4, +17.5% at 0.2), and never fewer than
  /// kSub; as many as the sampling cap and the builder (buildable) allow where that is fewer.
  int subFacetsFor(double radius) const {
    int sub = std::max(kSub, int(std::ceil(cell_ / (0.4 * radius) - 1e-9)));
    while (sub > kSub && (!fits(radius, sub) || !buildable(sub))) --sub;
    return sub;
  }

  /// Fills st.rows and st.limit, and returns the solid to write (re-cut, checked by CGAL): the
  /// answer's tool, or the smallest tool's when none passes, on kSub x kSub sub-facets a cell.
  TriMesh run() {
    const size_t best = bisect();
    for (const std::optional<MillingRow>& row : rows_)
      if (row) st_.rows.push_back(*row);
    st_.limit.tolerance = st_.tolerance;
    st_.limit.smallest_tried_mm = radii_[0];
    st_.limit.error_increase = st_.rows.front().increase;
    for (const MillingRow& row : st_.rows)
      if (row.within_tolerance) {
        st_.limit.radius_mm = row.radius_mm;
        st_.limit.error_increase = row.increase;
      }
    const double radius = radii_[best];
    TriMesh solid = buildSolid(millFacets(r_.facets, radius, kSub, samplesFor(radius, kSub)));
    roundToFloat(solid);
    weldExact(solid);
    MeshCheck check;
    return finishedSolid(std::move(solid), nullptr, check);
  }

 private:
  /// Whether the shorter side's sub-facets are wide enough for the solid's builder in float32
  /// (narrowestCellSide): cells much longer than wide, split by their longer side, may not be.
  bool buildable(int sub) const { return short_ / sub >= narrowest_; }

  bool fits(double radius, int sub) const {
    return sub * samplesFor(radius, sub) * std::max(r_.facets.nx, r_.facets.ny) <= kMaxSamples;
  }

  /// One tool's cut surface on subFacetsFor(radius) sub-facets a cell side (graded beyond kSub:
  /// that fine only near the cells' edges, where a ball cuts), traced as built (rounded and
  /// welded, as written).
  MillingRow evaluate(double radius) {
    const StageResult& stl = r_.stages.back();
    const int sub = subFacetsFor(radius);
    const bool graded = sub > kSub;
    double changed = 0;
    const FacetField milled =
        millFacets(r_.facets, radius, sub, samplesFor(radius, sub), &changed, graded);
    TriMesh solid = buildSolid(milled);
    roundToFloat(solid);
    weldExact(solid);
    const StageResult s = traceStage("milled", solid, r_.scene, r_.targets, tracedLike(stl));
    MillingRow row;
    row.radius_mm = radius;
    row.sub_facets = sub;
    row.graded = graded;
    row.cut_fraction = changed;
    for (size_t k = 0; k < s.patterns.size(); ++k) {
      row.rel_l2.push_back(s.patterns[k].rel_l2);
      const double ref = stl.patterns[k].rel_l2;
      row.increase = std::max(row.increase, (s.patterns[k].rel_l2 - ref) / std::max(ref, 1e-9));
    }
    row.within_tolerance = row.increase <= st_.tolerance;
    log_ << "        r = " << radius << " mm on " << sub << " x " << sub << " sub-facets"
         << (graded ? " near the cells' edges (" + std::to_string(milled.cells()) + " in all)" : "")
         << ": " << 100 * changed << "% of the front cut off its facets' planes, +"
         << 100 * row.increase << "% rel_l2\n";
    return row;
  }

  bool within(size_t i) {
    if (!rows_[i]) rows_[i] = evaluate(radii_[i]);
    return rows_[i]->within_tolerance;
  }

  /// A larger ball cuts more of every facet: the error only grows with the radius, so the
  /// largest tool within tolerance is found by bisection (the smallest first: a design no tool
  /// can cut costs one solid; the largest next: one every tool can cut costs two). Returns the
  /// largest within tolerance, or the smallest when none is.
  size_t bisect() {
    if (!within(0) || radii_.size() == 1) return 0;
    size_t lo = 0, hi = radii_.size() - 1;
    if (within(hi)) lo = hi;
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (within(mid) ? lo : hi) = mid;
    }
    return lo;
  }

  const DesignRecord& r_;
  MillingStudy& st_;
  std::ostream& log_;
  double cell_, short_, narrowest_ = 0;
  std::vector<double> radii_;
  std::vector<std::optional<MillingRow>> rows_;
};

}  // namespace

MillingStudy runMillingStudy(const DesignRecord& r, std::ostream& log) {
  const auto t0 = std::chrono::steady_clock::now();
  MillingStudy st;
  ToolStudy tools(r, st, log);
  const std::vector<double>& radii = tools.radii();
  if (radii.empty()) return st;  // cells too large, or too many, for any tool tried
  const int sub = tools.subFacetsFor(radii[0]);
  st.samples_per_cell = sub * tools.samplesFor(radii[0], sub);
  st.pitch_mm = tools.cell() / st.samples_per_cell;
  log << "[milling] ball-end tools from " << radii[0] << " mm, the front sampled every "
      << st.pitch_mm << " mm at the smallest\n";
  const TriMesh written = tools.run();
  st.stl = "object_milled.stl";
  writeStl(r.out_dir + "/" + st.stl, written, false);
  st.plot = "milling.svg";
  const std::string svg = plotSvg(st);
  writeFileAtomically(r.out_dir + "/" + st.plot, [&](std::ostream& o) { o << svg; });
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace caustica
