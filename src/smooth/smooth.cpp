#include "smooth/smooth.h"

#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/topologyDescriptor.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/error.h"

namespace caustica {
namespace {

using namespace OpenSubdiv;

/// The vertex type OpenSubdiv's primvar refiner interpolates.
struct Point3 {
  double p[3] = {0, 0, 0};
  void Clear(void* = nullptr) { p[0] = p[1] = p[2] = 0; }
  void AddWithWeight(const Point3& s, double w) {
    p[0] += w * s.p[0];
    p[1] += w * s.p[1];
    p[2] += w * s.p[2];
  }
};

}  // namespace

double blendWidth(double amount) { return kMaxBlend * std::clamp(amount, 1e-3, 1.0); }

namespace {

/// Control lines per cell along each axis.
constexpr int kLinesPerCell = 7;

/// The control lines' positions along one axis, in cells: cell c has lines at c and at
/// b / 2, b, 3b / 2 from either end of it (kLinesPerCell), the last line is at n. Every line but
/// the cell's boundary holds the facet, so the limit surface over [c + b, c + 1 - b] (whose
/// control points all lie on it) is the facet's plane exactly; the lines are evenly spaced
/// from 3b / 2 before a boundary to 3b / 2 after it, so the blend's limit stays within b of it.
std::vector<double> controlLines(int n, double b) {
  std::vector<double> u;
  for (int c = 0; c < n; ++c)
    for (double o : {0.0, 0.5 * b, b, 1.5 * b, 1 - 1.5 * b, 1 - b, 1 - 0.5 * b}) u.push_back(c + o);
  u.push_back(n);
  return u;
}

/// The control grid on lines ux x uy (in cells): off the cell boundaries on the cell's facet
/// plane; on a cell boundary the mean of the facets meeting there (so the control surface is
/// continuous).
std::vector<Point3> controlGrid(const FacetField& f, const std::vector<double>& ux,
                                const std::vector<double>& uy) {
  const int gx = int(ux.size()), gy = int(uy.size());
  std::vector<Point3> ctrl(size_t(gx) * gy);
  for (int j = 0; j < gy; ++j)
    for (int i = 0; i < gx; ++i) {
      const double x = -0.5 * f.width + ux[size_t(i)] * f.dx(),
                   y = -0.5 * f.height + uy[size_t(j)] * f.dy();
      double z = 0;
      int n = 0;
      const int k = kLinesPerCell;
      const bool on_x = i % k == 0, on_y = j % k == 0;
      for (int dj = (on_y ? -1 : 0); dj <= 0; ++dj)
        for (int di = (on_x ? -1 : 0); di <= 0; ++di) {
          const int ci = i / k + di, cj = j / k + dj;
          if (ci < 0 || cj < 0 || ci >= f.nx || cj >= f.ny) continue;
          z += f.zAt(size_t(cj) * f.nx + ci, x, y);
          ++n;
        }
      ctrl[size_t(j) * gx + i] = {{x, y, z / n}};
    }
  return ctrl;
}

/// OpenSubdiv's description of the control grid's quads. The vectors keep the arrays the
/// descriptor points into.
struct ControlMesh {
  std::vector<int> verts_per_face, face_verts;
  Far::TopologyDescriptor desc;
};

void describe(ControlMesh& cm, int gx, int gy) {
  auto id = [&](int i, int j) { return j * gx + i; };
  for (int j = 0; j + 1 < gy; ++j)
    for (int i = 0; i + 1 < gx; ++i) {
      cm.verts_per_face.push_back(4);
      cm.face_verts.insert(cm.face_verts.end(),
                           {id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  cm.desc.numVertices = gx * gy;
  cm.desc.numFaces = int(cm.verts_per_face.size());
  cm.desc.numVertsPerFace = cm.verts_per_face.data();
  cm.desc.vertIndicesPerFace = cm.face_verts.data();
}

/// The distinct values of `v` (within `tol`), ascending.
std::vector<double> distinct(std::vector<double> v, double tol) {
  std::sort(v.begin(), v.end());
  std::vector<double> out;
  for (double x : v)
    if (out.empty() || x - out.back() > tol) out.push_back(x);
  return out;
}

/// The limit surface on its refined grid: heights (xs.size() x ys.size(), row-major) and the
/// grid's x and y lines.
struct LimitGrid {
  std::vector<double> xs, ys, top;
};

/// The limit surface of the facets' control mesh at opts.amount.
LimitGrid limitSurface(const FacetField& f, const SmoothOptions& opts) {
  const double b = blendWidth(opts.amount);
  const std::vector<double> ux = controlLines(f.nx, b), uy = controlLines(f.ny, b);
  const int gx = int(ux.size()), gy = int(uy.size());
  const std::vector<Point3> ctrl = controlGrid(f, ux, uy);
  ControlMesh cm;
  describe(cm, gx, gy);
  Sdc::Options sdc;
  sdc.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER);
  using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
  std::unique_ptr<Far::TopologyRefiner> refiner(
      Factory::Create(cm.desc, Factory::Options(Sdc::SCHEME_CATMARK, sdc)));
  CAUSTICA_CHECK(refiner != nullptr, "OpenSubdiv could not build the control mesh");
  if (opts.level > 0) {
    Far::TopologyRefiner::UniformOptions uo(opts.level);
    uo.fullTopologyInLastLevel = true;
    refiner->RefineUniform(uo);
  }
  // Interpolate level by level, then take limit positions at the finest level.
  std::vector<Point3> buf(refiner->GetNumVerticesTotal());
  std::copy(ctrl.begin(), ctrl.end(), buf.begin());
  Far::PrimvarRefinerReal<double> pr(*refiner);  // double weights: planar to 1e-12
  Point3* src = buf.data();
  for (int l = 1; l <= opts.level; ++l) {
    Point3* dst = src + refiner->GetLevel(l - 1).GetNumVertices();
    pr.Interpolate(l, src, dst);
    src = dst;
  }
  const Far::TopologyLevel& last = refiner->GetLevel(opts.level);
  std::vector<Point3> limit(last.GetNumVertices());
  Point3* limit_out = limit.data();
  pr.Limit(src, limit_out);

  // The control grid is a tensor product of lines (x depends on the column only, y on the
  // row), and so are Catmull-Clark's rules on it: the limit points lie on a grid of x and y
  // lines. Recover it by position.
  const int m = 1 << opts.level;
  const int rx = (gx - 1) * m + 1, ry = (gy - 1) * m + 1;
  std::vector<double> xv, yv;
  for (const Point3& p : limit) xv.push_back(p.p[0]), yv.push_back(p.p[1]);
  const double tol = 1e-9 * std::max(f.width, f.height);  // lines are at least 1e-4 cells apart
  LimitGrid g;
  g.xs = distinct(xv, tol);
  g.ys = distinct(yv, tol);
  CAUSTICA_CHECK(int(g.xs.size()) == rx && int(g.ys.size()) == ry,
                 "the limit points do not lie on a grid of lines");
  g.top.assign(size_t(rx) * ry, 0.0);
  std::vector<int> seen(size_t(rx) * ry, 0);
  auto index = [&](const std::vector<double>& lines, double v) {
    return int(std::lower_bound(lines.begin(), lines.end(), v - tol) - lines.begin());
  };
  for (const Point3& p : limit) {
    const size_t at = size_t(index(g.ys, p.p[1])) * rx + size_t(index(g.xs, p.p[0]));
    g.top[at] = p.p[2];
    ++seen[at];
  }
  for (int n : seen) CAUSTICA_CHECK(n == 1, "limit points do not form the refined grid");
  return g;
}

/// The solid under the limit grid: the top grid, four sides down to z = 0, the back (fanned
/// from its centre), every triangle tagged.
TriMesh solidUnder(const LimitGrid& g) {
  TriMesh mesh;
  const std::vector<double>& top = g.top;
  const int rx = int(g.xs.size()), ry = int(g.ys.size());
  auto X = [&](int i) { return g.xs[size_t(i)]; };
  auto Y = [&](int j) { return g.ys[size_t(j)]; };
  for (int j = 0; j < ry; ++j)
    for (int i = 0; i < rx; ++i) {
      const double z = top[size_t(j) * rx + i];
      CAUSTICA_CHECK(z > 0 && std::isfinite(z), "smooth surface at or below the back face");
      mesh.vertices.push_back({X(i), Y(j), z});
    }
  auto tv = [&](int i, int j) { return uint32_t(j * rx + i); };
  for (int j = 0; j + 1 < ry; ++j)
    for (int i = 0; i + 1 < rx; ++i) {
      mesh.triangles.push_back({tv(i, j), tv(i + 1, j), tv(i + 1, j + 1)});
      mesh.triangles.push_back({tv(i, j), tv(i + 1, j + 1), tv(i, j + 1)});
    }
  mesh.faces.assign(mesh.triangles.size(), Face::Front);
  // Border loop counter-clockwise from above, with a bottom vertex under each top vertex.
  std::vector<uint32_t> ring;
  for (int i = 0; i < rx - 1; ++i) ring.push_back(tv(i, 0));
  for (int j = 0; j < ry - 1; ++j) ring.push_back(tv(rx - 1, j));
  for (int i = rx - 1; i > 0; --i) ring.push_back(tv(i, ry - 1));
  for (int j = ry - 1; j > 0; --j) ring.push_back(tv(0, j));
  std::vector<uint32_t> below;
  for (uint32_t v : ring) {
    const Vec3& p = mesh.vertices[v];
    below.push_back(uint32_t(mesh.vertices.size()));
    mesh.vertices.push_back({p.x, p.y, 0.0});
  }
  const uint32_t centre = uint32_t(mesh.vertices.size());
  mesh.vertices.push_back({0, 0, 0});
  for (size_t r = 0; r < ring.size(); ++r) {
    const size_t s = (r + 1) % ring.size();
    // Side: outward is to the right of the counter-clockwise ring.
    mesh.triangles.push_back({ring[r], below[r], below[s]});
    mesh.triangles.push_back({ring[r], below[s], ring[s]});
    mesh.triangles.push_back({centre, below[s], below[r]});  // back, facing -z
    mesh.faces.insert(mesh.faces.end(), {Face::Side, Face::Side, Face::Back});
  }
  return mesh;
}

}  // namespace

TriMesh smoothSolid(const FacetField& f, const SmoothOptions& opts) {
  return solidUnder(limitSurface(f, opts));
}

double smoothMaxSlopeDeg(const TriMesh& solid) {
  double m = 0;
  for (const auto& t : solid.triangles) {
    const Vec3 n = cross(solid.vertices[t[1]] - solid.vertices[t[0]],
                         solid.vertices[t[2]] - solid.vertices[t[0]]);
    const double l = length(n);
    if (l > 0 && n.z / l > 1e-6)
      m = std::max(m, std::acos(std::clamp(n.z / l, -1.0, 1.0)) * 180.0 / M_PI);
  }
  return m;
}

}  // namespace caustica
