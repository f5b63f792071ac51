#include "report/report.h"

#include <algorithm>
#include <cmath>
#include <sstream>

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

/// Ball-end milling of a heightfield from above: the surface a ball of radius r leaves (grey
/// morphology: the tool centre rides at C = dilation of h by the ball, the cut is C's erosion).
std::vector<double> ballCut(const std::vector<double>& h, int n, double pitch, double r) {
  const int R = std::max(1, int(std::ceil(r / pitch)));
  std::vector<double> cap(size_t(2 * R + 1) * (2 * R + 1), -1.0);
  for (int dy = -R; dy <= R; ++dy)
    for (int dx = -R; dx <= R; ++dx) {
      const double d2 = (dx * dx + dy * dy) * pitch * pitch;
      if (d2 <= r * r) cap[size_t(dy + R) * (2 * R + 1) + dx + R] = std::sqrt(r * r - d2);
    }
  std::vector<double> centre(h.size(), -1e300), cut(h.size(), 1e300);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double c = -1e300;
      for (int dy = -R; dy <= R; ++dy)
        for (int dx = -R; dx <= R; ++dx) {
          const int xx = x + dx, yy = y + dy;
          const double k = cap[size_t(dy + R) * (2 * R + 1) + dx + R];
          if (k < 0 || xx < 0 || yy < 0 || xx >= n || yy >= n) continue;
          c = std::max(c, h[size_t(yy) * n + xx] + k);
        }
      centre[size_t(y) * n + x] = c;
    }
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      double s = 1e300;
      for (int dy = -R; dy <= R; ++dy)
        for (int dx = -R; dx <= R; ++dx) {
          const int xx = x + dx, yy = y + dy;
          const double k = cap[size_t(dy + R) * (2 * R + 1) + dx + R];
          if (k < 0 || xx < 0 || yy < 0 || xx >= n || yy >= n) continue;
          s = std::min(s, centre[size_t(yy) * n + xx] - k);
        }
      cut[size_t(y) * n + x] = s;
    }
  return cut;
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
std::vector<double> probe(const TriMesh& mesh, const Box3& b, int N, FabricationReport& f) {
  std::vector<double> top(size_t(N) * N, b.lo.z);
  double min_thick = 1e300;
  const Tracer tracer(mesh);
  std::vector<double> ts;
  for (int j = 0; j < N; ++j)
    for (int i = 0; i < N; ++i) {
      // Off the grid lines caustica's cells lie on (an irrational fraction of the pitch).
      const double x = b.lo.x + (i + 0.5 + 0.0137) * (b.hi.x - b.lo.x) / N;
      const double y = b.lo.y + (j + 0.5 + 0.0291) * (b.hi.y - b.lo.y) / N;
      tracer.hitsAlong({x, y, b.lo.z - 1.0}, {0, 0, 1}, ts);
      if (ts.empty()) continue;
      ++f.probes_hit;
      if (ts.size() != 2) ++f.probes_not_two_crossings;
      if (ts.size() >= 2) min_thick = std::min(min_thick, ts[1] - ts[0]);
      top[size_t(j) * N + i] = b.lo.z - 1.0 + ts.back();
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
  const auto cut = ballCut(coarse, M, pitch * block, r);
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

}  // namespace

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
    const std::vector<double> top = probe(mesh, b, N, f);
    if (f.probes_hit) f.milling = millingCheck(top, N, pitch, opts.tool_radius_mm);
  }
  f.heightfield = probed && f.probes_hit > 0 && f.probes_not_two_crossings == 0;
  f.notes = fabricationNotes(out.check, f);
  return out;
}

}  // namespace caustica
