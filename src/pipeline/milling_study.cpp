#include "pipeline/milling_study.h"

#include <tbb/parallel_invoke.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <functional>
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
  // The deciding tool's first trace, on sub-facets twice as wide, beside its refined one.
  ChartSeries coarse;
  coarse.label = "coarser sub-facets";
  coarse.colour = "#888888";
  coarse.line = false;
  for (const MillingRow& row : st.rows)
    if (row.coarse_increase >= 0) {
      coarse.x.push_back(row.radius_mm);
      coarse.y.push_back(100 * row.coarse_increase);
    }
  if (coarse.x.empty()) return lineChartSvg(spec, {s});
  return lineChartSvg(spec, {s, coarse});
}

/// Both tasks at once; the first's exception first when both fail.
void bothAtOnce(const std::function<void()>& a, const std::function<void()>& b) {
  std::exception_ptr failed[2];
  auto guarded = [&failed](int i, const std::function<void()>& f) {
    try {
      f();
    } catch (...) {
      failed[i] = std::current_exception();
    }
  };
  tbb::parallel_invoke([&] { guarded(0, a); }, [&] { guarded(1, b); });
  for (const std::exception_ptr& e : failed)
    if (e) std::rethrow_exception(e);
}

/// The study's tools on one design: each tried tool's cut solid, traced against the stl stage.
class ToolStudy {
 public:
  // Sub-facets per cell side; samples per sub-facet side chosen per radius so that the ball
  // spans at least 4 samples (a smaller ball falls between the samples and cuts nothing).
  // The deciding tool is traced once more on sub-facets half as wide (kSub * 2).
  static constexpr int kSub = 8;
  // At most kMaxSamples samples across (about 400 MB for the cut's three grids at kSub): tools
  // too small to resolve within that are not tried.
  static constexpr int kMaxSamples = 4096;

  ToolStudy(const DesignRecord& r, MillingStudy& st, std::ostream& log)
      : r_(r), st_(st), log_(log), cell_(std::min(r.facets.dx(), r.facets.dy())) {
    for (double radius : kRadii)
      if (fits(radius, kSub)) radii_.push_back(radius);
    rows_.resize(radii_.size());
    solids_.resize(radii_.size());
  }

  const std::vector<double>& radii() const { return radii_; }
  int samplesFor(double radius, int sub) const {
    return std::max(2, int(std::ceil(cell_ / (sub * 0.5 * radius))));
  }
  double cell() const { return cell_; }

  /// Fills st.rows and st.limit, and returns the solid to write (re-cut, checked by CGAL).
  TriMesh run() {
    size_t best = 0, first_out = radii_.size();
    bisect(best, first_out);
    // A plane per sub-facet overstates the fillets the ball leaves, so the error falls as the
    // sub-facets shrink (docs/fabrication.md): by 4x from sub-facets 1.6 radii wide to 0.8,
    // by a tenth more to 0.4. The deciding tool, the smallest past the tolerance, is traced
    // again on sub-facets half as wide where they are wider than 0.4 of its radius: its row
    // then counts, and where it passes there, it is the answer. (A large tool cuts much of the
    // front, and its finer solid is the costliest of the study: a poor design's 1 mm ball
    // took 77 s.)
    const bool refine = first_out < radii_.size() && cell_ / kSub > 0.4 * radii_[first_out] &&
                        fits(radii_[first_out], 2 * kSub);
    // The solid written, on kSub x kSub sub-facets a cell: the answer's tool, or the smallest
    // tool's when none passes. It is re-cut and checked beside the refined trace where that
    // trace cannot change which it is (no tool passes): the finer solid is built on one core,
    // the re-cut and the check run on every core.
    std::optional<MillingRow> refined;
    TriMesh written;
    MeshCheck check;
    auto finish = [&](size_t i) { written = finishedSolid(std::move(solids_[i]), nullptr, check); };
    auto refineRow = [&] {
      TriMesh finer;  // three times the triangles: traced, not kept
      refined = evaluate(radii_[first_out], 2 * kSub, finer);
      refined->coarse_increase = rows_[first_out]->increase;
    };
    if (!refine) {
      finish(best);
    } else if (best == first_out) {
      bothAtOnce(refineRow, [&] { finish(best); });
    } else {
      refineRow();
      finish(refined->within_tolerance ? first_out : best);
    }
    for (size_t i = 0; i < radii_.size(); ++i)
      if (rows_[i]) st_.rows.push_back(i == first_out && refined ? *refined : *rows_[i]);
    st_.limit.tolerance = st_.tolerance;
    st_.limit.smallest_tried_mm = radii_[0];
    st_.limit.error_increase = st_.rows.front().increase;
    for (const MillingRow& row : st_.rows)
      if (row.within_tolerance) {
        st_.limit.radius_mm = row.radius_mm;
        st_.limit.error_increase = row.increase;
      }
    return written;
  }

 private:
  bool fits(double radius, int sub) const {
    return sub * samplesFor(radius, sub) * std::max(r_.facets.nx, r_.facets.ny) <= kMaxSamples;
  }

  /// One tool on sub x sub sub-facets a cell: its cut surface, traced as built (rounded and
  /// welded, as written), and kept in `solid`; only the solid written is re-cut and checked by
  /// CGAL (the same shape: the re-cut moves no vertex).
  MillingRow evaluate(double radius, int sub, TriMesh& solid) {
    const StageResult& stl = r_.stages.back();
    double changed = 0;
    const FacetField milled = millFacets(r_.facets, radius, sub, samplesFor(radius, sub), &changed);
    solid = buildSolid(milled);
    roundToFloat(solid);
    weldExact(solid);
    const StageResult s = traceStage("milled", solid, r_.scene, r_.targets, tracedLike(stl));
    MillingRow row;
    row.radius_mm = radius;
    row.sub_facets = sub;
    row.cut_fraction = changed;
    for (size_t k = 0; k < s.patterns.size(); ++k) {
      row.rel_l2.push_back(s.patterns[k].rel_l2);
      const double ref = stl.patterns[k].rel_l2;
      row.increase = std::max(row.increase, (s.patterns[k].rel_l2 - ref) / std::max(ref, 1e-9));
    }
    row.within_tolerance = row.increase <= st_.tolerance;
    log_ << "        r = " << radius << " mm on " << sub << " x " << sub
         << " sub-facets: " << 100 * changed << "% of the front cut off its facets' planes, +"
         << 100 * row.increase << "% rel_l2\n";
    return row;
  }

  bool within(size_t i) {
    if (!rows_[i]) rows_[i] = evaluate(radii_[i], kSub, solids_[i]);
    return rows_[i]->within_tolerance;
  }

  /// A larger ball cuts more of every facet: the error only grows with the radius, so the
  /// largest tool within tolerance is found by bisection (the smallest first: a design no tool
  /// can cut costs one solid; the largest next: one every tool can cut costs two). `best`: the
  /// largest within tolerance, or the smallest when none is; `first_out`: the smallest past
  /// it, if any. Only their solids are kept (a few hundred MB each at the finest sampling).
  void bisect(size_t& best, size_t& first_out) {
    if (!within(0)) {
      first_out = 0;
      return;
    }
    if (radii_.size() == 1) return;
    size_t lo = 0, hi = radii_.size() - 1;
    if (within(hi)) lo = hi;
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (within(mid) ? lo : hi) = mid;
      for (size_t i = 0; i < solids_.size(); ++i)
        if (i != lo && i != hi) solids_[i] = TriMesh{};
    }
    best = lo;
    if (lo != hi) first_out = hi;
  }

  const DesignRecord& r_;
  MillingStudy& st_;
  std::ostream& log_;
  double cell_;
  std::vector<double> radii_;
  std::vector<std::optional<MillingRow>> rows_;
  std::vector<TriMesh> solids_;  // per tool: its cut solid, while it may still be written
};

}  // namespace

MillingStudy runMillingStudy(const DesignRecord& r, std::ostream& log) {
  const auto t0 = std::chrono::steady_clock::now();
  MillingStudy st;
  ToolStudy tools(r, st, log);
  const std::vector<double>& radii = tools.radii();
  if (radii.empty()) return st;  // cells too large, or too many, for any tool tried
  st.samples_per_cell = ToolStudy::kSub * tools.samplesFor(radii[0], ToolStudy::kSub);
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
