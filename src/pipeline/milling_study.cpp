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

}  // namespace

MillingStudy runMillingStudy(const DesignRecord& r, std::ostream& log) {
  const auto t0 = std::chrono::steady_clock::now();
  const StageResult& stl = r.stages.back();
  MillingStudy st;
  const FacetField& f = r.facets;
  // Sub-facets per cell side; samples per sub-facet side chosen per radius so that the ball
  // spans at least 4 samples (a smaller ball falls between the samples and cuts nothing).
  // The deciding tool is traced once more on sub-facets half as wide (kSub * 2).
  constexpr int kSub = 8;
  const double cell = std::min(f.dx(), f.dy());
  auto samplesFor = [&](double radius, int sub) {
    return std::max(2, int(std::ceil(cell / (sub * 0.5 * radius))));
  };
  // At most kMaxSamples samples across (about 400 MB for the cut's three grids at kSub): tools
  // too small to resolve within that are not tried.
  constexpr int kMaxSamples = 4096;
  auto fits = [&](double radius, int sub) {
    return sub * samplesFor(radius, sub) * std::max(f.nx, f.ny) <= kMaxSamples;
  };
  std::vector<double> radii;
  for (double radius : kRadii)
    if (fits(radius, kSub)) radii.push_back(radius);
  if (radii.empty()) return st;  // cells too large, or too many, for any tool tried
  st.samples_per_cell = kSub * samplesFor(radii[0], kSub);
  st.pitch_mm = cell / st.samples_per_cell;
  log << "[milling] ball-end tools from " << radii[0] << " mm, the front sampled every "
      << st.pitch_mm << " mm at the smallest\n";
  // One tool on sub x sub sub-facets a cell: its cut surface, traced as built (rounded and
  // welded, as written); only the solid written is re-cut and checked by CGAL, below (the same
  // shape: the re-cut moves no vertex).
  auto evaluate = [&](double radius, int sub, FacetField& milled) {
    double changed = 0;
    milled = millFacets(f, radius, sub, samplesFor(radius, sub), &changed);
    TriMesh solid = buildSolid(milled);
    roundToFloat(solid);
    weldExact(solid);
    const StageResult s =
        traceStage("milled", solid, r.scene, r.targets, {false, nullptr, stl.rays_per_cell});
    MillingRow row;
    row.radius_mm = radius;
    row.sub_facets = sub;
    row.cut_fraction = changed;
    for (size_t k = 0; k < s.patterns.size(); ++k) {
      row.rel_l2.push_back(s.patterns[k].rel_l2);
      const double ref = stl.patterns[k].rel_l2;
      row.increase = std::max(row.increase, (s.patterns[k].rel_l2 - ref) / std::max(ref, 1e-9));
    }
    row.within_tolerance = row.increase <= st.tolerance;
    log << "        r = " << radius << " mm on " << sub << " x " << sub
        << " sub-facets: " << 100 * changed << "% of the front cut off its facets' planes, +"
        << 100 * row.increase << "% rel_l2\n";
    return row;
  };
  std::vector<std::optional<MillingRow>> rows(radii.size());
  std::vector<FacetField> milled(radii.size());
  auto within = [&](size_t i) {
    if (!rows[i]) rows[i] = evaluate(radii[i], kSub, milled[i]);
    return rows[i]->within_tolerance;
  };
  // A larger ball cuts more of every facet: the error only grows with the radius, so the
  // largest tool within tolerance is found by bisection (the smallest first: a design no tool
  // can cut costs one solid; the largest next: one every tool can cut costs two).
  size_t best = 0;                  // the largest within tolerance, or the smallest when none is
  size_t first_out = radii.size();  // the smallest tool past the tolerance, if any
  if (!within(0)) {
    first_out = 0;
  } else if (radii.size() > 1) {
    size_t lo = 0, hi = radii.size() - 1;
    if (within(hi)) lo = hi;
    while (hi - lo > 1) {
      const size_t mid = (lo + hi) / 2;
      (within(mid) ? lo : hi) = mid;
    }
    best = lo;
    if (lo != hi) first_out = hi;
  }
  // A plane per sub-facet overstates the fillets the ball leaves, so the error falls as the
  // sub-facets shrink (docs/fabrication.md): by 4x from sub-facets 1.6 radii wide to 0.8, by
  // a tenth more to 0.4. The deciding tool, the smallest past the tolerance, is traced again
  // on sub-facets half as wide where they are wider than 0.4 of its radius: its row then
  // counts, and where it passes there, it is the answer. (A large tool cuts much of the front,
  // and its finer solid is the costliest of the study: a poor design's 1 mm ball took 77 s.)
  std::optional<MillingRow> refined;
  if (first_out < radii.size() && cell / kSub > 0.4 * radii[first_out] &&
      fits(radii[first_out], 2 * kSub)) {
    FacetField finer;  // three times the triangles: traced, not kept
    refined = evaluate(radii[first_out], 2 * kSub, finer);
    refined->coarse_increase = rows[first_out]->increase;
  }
  for (size_t i = 0; i < radii.size(); ++i)
    if (rows[i]) st.rows.push_back(i == first_out && refined ? *refined : *rows[i]);
  // The solid written, on kSub x kSub sub-facets a cell: the answer's tool, or the smallest
  // tool's when none passes.
  if (refined && refined->within_tolerance) best = first_out;
  const FacetField& kept = milled[best];
  ObjectSpec fine = r.scene.object;
  fine.nx = kept.nx;
  fine.ny = kept.ny;
  st.limit.tolerance = st.tolerance;
  st.limit.smallest_tried_mm = radii[0];
  st.limit.error_increase = st.rows.front().increase;
  for (const MillingRow& row : st.rows)
    if (row.within_tolerance) {
      st.limit.radius_mm = row.radius_mm;
      st.limit.error_increase = row.increase;
    }
  st.stl = "object_milled.stl";
  MeshCheck check;
  writeStl(r.out_dir + "/" + st.stl, outlinedSolid(kept, fine, nullptr, check), false);
  st.plot = "milling.svg";
  const std::string svg = plotSvg(st);
  writeFileAtomically(r.out_dir + "/" + st.plot, [&](std::ostream& o) { o << svg; });
  st.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return st;
}

}  // namespace caustica
