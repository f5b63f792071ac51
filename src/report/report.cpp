#include "report/report.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <sstream>

#include "core/error.h"
#include "geometry/milling.h"
#include "geometry/planar_regions.h"
#include "geometry/validate.h"
#include "trace/tracer.h"

namespace caustica {
namespace {

double triArea(const TriMesh& m, const std::array<uint32_t, 3>& t, Vec3* normal) {
  const Vec3 n = cross(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]);
  const double l = length(n);
  if (normal) *normal = l > 0 ? n / l : Vec3{0, 0, 0};
  return 0.5 * l;
}

/// Triangle classes (from the builder's tags), tilts, steps, triangle quality.
void measureTriangles(const TriMesh& mesh, double ior, FabricationReport& f) {
  const double critical = std::asin(1.0 / ior) * 180.0 / M_PI;
  std::vector<double> tilt_hist(45, 0.0);  // 2-degree bins of front area
  double beyond_critical = 0, step_weighted = 0;
  const std::vector<Face> kinds = faceKinds(mesh);
  for (size_t t = 0; t < mesh.triangles.size(); ++t) {
    const auto& tri = mesh.triangles[t];
    Vec3 n;
    const double area = triArea(mesh, tri, &n);
    const Vec3 &p0 = mesh.vertices[tri[0]], &p1 = mesh.vertices[tri[1]],
               &p2 = mesh.vertices[tri[2]];
    const double e[3] = {length(p1 - p0), length(p2 - p1), length(p0 - p2)};
    const double longest = std::max({e[0], e[1], e[2]});
    if (area > 0) {
      f.max_aspect_ratio = std::max(f.max_aspect_ratio, longest * longest / (2 * area));
      for (int k = 0; k < 3; ++k) {
        const double a = e[(k + 1) % 3], bb = e[(k + 2) % 3], opp = e[k];
        const double cosv = std::clamp((a * a + bb * bb - opp * opp) / (2 * a * bb), -1.0, 1.0);
        f.min_triangle_angle_deg =
            std::min(f.min_triangle_angle_deg, std::acos(cosv) * 180.0 / M_PI);
      }
    } else {
      ++f.zero_area_triangles;
    }
    if (area > 0 && kinds[t] == Face::Front && n.z > 1e-6) {
      f.front_area_mm2 += area;
      const double tilt = std::acos(std::clamp(n.z, -1.0, 1.0)) * 180.0 / M_PI;
      tilt_hist[std::min<size_t>(44, size_t(tilt / 2))] += area;
      if (tilt > critical) beyond_critical += area;
    } else if (area > 0 && kinds[t] == Face::Wall) {
      f.wall_area_mm2 += area;
      const double h = std::max({p0.z, p1.z, p2.z}) - std::min({p0.z, p1.z, p2.z});
      f.max_step_mm = std::max(f.max_step_mm, h);
      step_weighted += h * area;
    }
  }
  for (size_t k = 0; k < tilt_hist.size(); ++k)
    if (tilt_hist[k] > 0)
      f.tilt_histogram.push_back({2.0 * k, 2.0 * k + 2, tilt_hist[k] / f.front_area_mm2});
  f.critical_angle_deg = critical;
  f.front_beyond_critical_fraction =
      f.front_area_mm2 > 0 ? beyond_critical / f.front_area_mm2 : 0.0;
  f.mean_step_mm = f.wall_area_mm2 > 0 ? step_weighted / f.wall_area_mm2 : 0.0;
  f.wall_area_fraction = f.front_area_mm2 > 0 ? f.wall_area_mm2 / f.front_area_mm2 : 0.0;
}

/// Vertical probes: thickness, heightfield, and the top surface (for the milling check).
/// One row of probes per task; counts and a minimum, so the same whatever the split.
std::vector<double> probe(const TriMesh& mesh, const Tracer* shared, const Box3& b, int N,
                          FabricationReport& f) {
  std::vector<double> top(size_t(N) * N, b.lo.z);
  std::optional<Tracer> own;
  const Tracer& tracer = shared ? *shared : own.emplace(mesh);
  std::vector<double> row_thick(N, 1e300);
  std::vector<size_t> row_hit(N, 0), row_odd(N, 0);
  tbb::parallel_for(0, N, [&](int j) {
    std::vector<double> ts;
    for (int i = 0; i < N; ++i) {
      // Off the grid lines caustica's cells lie on (an irrational fraction of the pitch).
      const double x = b.lo.x + (i + 0.5 + 0.0137) * (b.hi.x - b.lo.x) / N;
      const double y = b.lo.y + (j + 0.5 + 0.0291) * (b.hi.y - b.lo.y) / N;
      tracer.hitsAlong({x, y, b.lo.z - 1.0}, {0, 0, 1}, ts);
      if (ts.empty()) continue;
      ++row_hit[j];
      if (ts.size() != 2) ++row_odd[j];
      if (ts.size() >= 2) row_thick[j] = std::min(row_thick[j], ts[1] - ts[0]);
      top[size_t(j) * N + i] = b.lo.z - 1.0 + ts.back();
    }
  });
  double min_thick = 1e300;
  for (int j = 0; j < N; ++j) {
    f.probes_hit += row_hit[j];
    f.probes_not_two_crossings += row_odd[j];
    min_thick = std::min(min_thick, row_thick[j]);
  }
  if (min_thick < 1e299) f.min_thickness_mm = min_thick;
  return top;
}

MillingCheck millingCheck(const std::vector<double>& top, int N, double pitch, double r) {
  // A tool much wider than the probe pitch: mill a grid of blocks (each block's highest
  // probe), so that the ball spans at most ~24 probes; the cost stays bounded.
  const int block = std::max(1, int(std::ceil(r / pitch / 24.0)));
  const int M = (N + block - 1) / block;
  std::vector<double> coarse(size_t(M) * M, -1e300);
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) {
      double& c = coarse[size_t(j / block) * M + i / block];
      c = std::max(c, top[size_t(j) * N + i]);
    }
  const auto cut = ballEndCut(coarse, M, M, pitch * block, r);
  double max_left = 0;
  size_t uncut = 0;
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) {
      const double left = cut[size_t(j / block) * M + i / block] - top[size_t(j) * N + i];
      max_left = std::max(max_left, left);
      uncut += left > 0.01;
    }
  return {r,
          pitch,
          pitch * block,
          double(uncut) / double(top.size()),
          max_left,
          "material a ball of this radius cannot remove (more than 0.01 mm), on a " +
              std::to_string(N) + " x " + std::to_string(N) +
              " probe grid; concave corners at the foot of every wall are the usual cause"};
}

std::string shortNumber(double v, int prec) {
  std::ostringstream os;
  os.precision(prec);
  os << v;
  return os.str();
}

std::vector<std::string> fabricationNotes(const MeshCheck& c, const FabricationReport& f) {
  std::vector<std::string> notes;
  if (!c.validSolid())
    notes.push_back("The mesh is not a valid solid (" + c.problem() +
                    "): repair it before slicing.");
  if (f.heightfield)
    notes.push_back(
        "The front is a heightfield: 3-axis millable from above, and printable with no overhang.");
  else
    notes.push_back(
        "Some vertical lines cross the surface more than twice: not a heightfield, overhangs need "
        "support.");
  notes.push_back(
      "Print or mill with the flat back face down; clear resin or acrylic needs polishing of the "
      "front to refract as designed.");
  if (f.max_step_mm > 0 && f.max_step_mm < 0.05)
    notes.push_back("The largest step (" + shortNumber(f.max_step_mm, 3) +
                    " mm) is below a typical 0.05 mm layer: a printer will round the steps away.");
  if (f.front_beyond_critical_fraction > 0)
    notes.push_back(shortNumber(100 * f.front_beyond_critical_fraction, 3) +
                    "% of the front is tilted past the critical angle: no light leaves there.");
  return notes;
}

/// Tilted front regions rising less than one layer, and the layer that keeps them under 5%.
void measureLayers(const TriMesh& mesh, const std::vector<PlanarRegion>* known, double layer,
                   FabricationReport& f) {
  f.layer_height_mm = layer;
  std::vector<PlanarRegion> found;
  if (!known || known->empty()) {
    try {
      found = planarRegions(mesh);
    } catch (const InternalError&) {
      return;  // not a closed 2-manifold: no regions to speak of
    }
  }
  const std::vector<PlanarRegion>& regions = known && !known->empty() ? *known : found;
  std::vector<std::pair<double, double>> rise_area;  // per front region
  double total = 0;
  for (const PlanarRegion& r : regions) {
    if (r.face != Face::Front) continue;
    double lo = 1e300, hi = -1e300, area = 0;
    for (uint32_t v : r.loops[0])
      lo = std::min(lo, mesh.vertices[v].z), hi = std::max(hi, mesh.vertices[v].z);
    for (uint32_t t : r.triangles) area += triArea(mesh, mesh.triangles[t], nullptr);
    // An untilted facet prints flat as designed: its rise counts as none.
    const bool tilted = std::acos(std::clamp(r.normal.z, -1.0, 1.0)) > 0.1 * M_PI / 180;
    rise_area.push_back({tilted ? hi - lo : 0.0, area});
    total += area;
  }
  if (!(total > 0)) return;
  std::sort(rise_area.begin(), rise_area.end());
  double flat = 0, cum = 0;
  for (const auto& [rise, area] : rise_area) flat += rise > 0 && rise < layer ? area : 0.0;
  f.flat_in_print_fraction = flat / total;
  for (const auto& [rise, area] : rise_area) {
    // The 5% area quantile of the tilted facets' rise: any thinner layer leaves at most 5%
    // of the front printed flat where it should tilt.
    if (rise == 0) continue;
    if (cum + area > 0.05 * total) {
      f.layer_for_5_percent_mm = rise;
      break;
    }
    cum += area;
  }
}

MaterialReport material(const MeshCheck& c, const ReportOptions& o) {
  MaterialReport m;
  m.material = o.material;
  m.density_g_cm3 = o.density_g_cm3;
  m.volume_mm3 = c.volume_mm3;
  m.mass_g = c.volume_mm3 * 1e-3 * o.density_g_cm3;
  if (!c.bounds.empty()) {
    m.size_mm = c.bounds.hi - c.bounds.lo;
    auto stock = [&](double size) { return std::ceil(size + 2 * o.stock_margin_mm); };
    m.stock_mm = {stock(m.size_mm.x), stock(m.size_mm.y), stock(m.size_mm.z)};
  }
  return m;
}

std::string mm(double v) { return shortNumber(v, 3) + " mm"; }

/// What both processes need: a valid solid, thick enough, light leaving every facet.
std::vector<Reason> commonReasons(const MeshCheck& c, const FabricationReport& f,
                                  const ReportOptions& o) {
  std::vector<Reason> r;
  r.push_back({c.validSolid(), c.validSolid() ? "one closed, 2-manifold solid (CGAL)"
                                              : "not a valid solid: " + c.problem()});
  if (f.min_thickness_mm)
    r.push_back({*f.min_thickness_mm >= o.min_thickness_mm - 1e-9,
                 "thinnest " + mm(*f.min_thickness_mm) + " (at least " + mm(o.min_thickness_mm) +
                     " needed)"});
  else
    r.push_back({false, "no thickness could be probed"});
  const double past = 100 * f.front_beyond_critical_fraction;
  r.push_back({past <= 0.1, shortNumber(past, 2) +
                                "% of the front tilted past the critical angle " +
                                shortNumber(f.critical_angle_deg, 3) + "° (at most 0.1%)"});
  r.push_back({f.heightfield, f.heightfield
                                  ? "a heightfield: reachable from above, no overhang"
                                  : "not a heightfield: overhangs a 3-axis tool cannot reach"});
  return r;
}

bool allOk(const std::vector<Reason>& r) {
  return std::all_of(r.begin(), r.end(), [](const Reason& x) { return x.ok; });
}

}  // namespace

Verdict decideVerdict(const MeshCheck& c, const FabricationReport& f, const ReportOptions& o,
                      const ToolLimit* tool) {
  Verdict v;
  v.mill.reasons = v.print.reasons = commonReasons(c, f, o);
  if (tool) {
    const bool ok = tool->radius_mm > 0;
    v.mill.reasons.push_back(
        {ok, ok ? "mills with a ball-end tool up to " + mm(tool->radius_mm) + " radius at +" +
                      shortNumber(100 * tool->error_increase, 2) + "% error (allowed +" +
                      shortNumber(100 * tool->tolerance, 2) + "%)"
                : "the smallest tool tried, a " + mm(tool->smallest_tried_mm) +
                      " ball-end, costs +" + shortNumber(100 * tool->error_increase, 3) +
                      "% error (allowed +" + shortNumber(100 * tool->tolerance, 2) +
                      "%); a ball cannot reach the feet of the walls: object.heights \"sparse\" "
                      "gathers them into fewer steps, and larger cells make their fillets a "
                      "smaller share of the front (docs/fabrication.md)"});
  } else if (f.milling) {
    const MillingCheck& m = *f.milling;
    v.mill.reasons.push_back(
        {m.uncut_area_fraction <= 0.01, "a " + mm(m.tool_radius_mm) + " ball-end tool leaves " +
                                            shortNumber(100 * m.uncut_area_fraction, 2) +
                                            "% of the top uncut (at most 1%), up to " +
                                            mm(m.max_uncut_depth_mm) + " deep"});
  }
  if (f.flat_in_print_fraction) {
    const double flat = 100 * *f.flat_in_print_fraction;
    std::string text = shortNumber(flat, 2) + "% of the front rises less than one " +
                       mm(f.layer_height_mm) +
                       " layer across its facet and prints flat (at most 5%)";
    if (f.layer_for_5_percent_mm)
      text += "; layers of " + mm(*f.layer_for_5_percent_mm) + " or less keep it under 5%";
    v.print.reasons.push_back({flat <= 5, text});
  }
  v.mill.ready = allOk(v.mill.reasons);
  v.print.ready = allOk(v.print.reasons);
  v.summary = v.mill.ready && v.print.ready ? "ready to mill and to print"
              : v.mill.ready                ? "ready to mill (not to print)"
              : v.print.ready               ? "ready to print (not to mill)"
                                            : "not ready";
  return v;
}

std::string orientationOf(const MeshCheck& c) {
  if (!c.closed) return "unknown (not closed)";
  return c.outward ? "outward" : "inward";
}

MeshReport analyseMesh(const TriMesh& mesh, const ReportOptions& opts) {
  MeshReport out;
  out.check = opts.check ? *opts.check : checkMesh(mesh);
  const Box3& b = out.check.bounds;
  FabricationReport& f = out.fabrication;
  measureTriangles(mesh, opts.ior, f);
  const int N = std::max(8, opts.probe_grid);
  f.probe_grid = N;
  const double pitch = std::max(b.hi.x - b.lo.x, b.hi.y - b.lo.y) / N;
  const bool probed = !mesh.triangles.empty() && pitch > 0;
  if (probed) {
    const std::vector<double> top = probe(mesh, opts.tracer, b, N, f);
    if (f.probes_hit) f.milling = millingCheck(top, N, pitch, opts.tool_radius_mm);
  }
  f.heightfield = probed && f.probes_hit > 0 && f.probes_not_two_crossings == 0;
  measureLayers(mesh, opts.regions, opts.layer_height_mm, f);
  f.notes = fabricationNotes(out.check, f);
  out.material = material(out.check, opts);
  out.verdict = decideVerdict(out.check, f, opts);
  return out;
}

}  // namespace caustica
