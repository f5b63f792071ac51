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
  void AddWithWeight(const Point3& s, float w) {
    p[0] += w * s.p[0];
    p[1] += w * s.p[1];
    p[2] += w * s.p[2];
  }
};

}  // namespace

double creaseSharpness(double amount, int level) {
  return (1.0 - std::clamp(amount, 0.0, 1.0)) * std::max(1, level);
}

namespace {

/// The control grid (k points per cell side): inside a cell on the facet plane; on a cell
/// boundary the mean of the facets meeting there (so the control surface is continuous).
std::vector<Point3> controlGrid(const FacetField& f, int k) {
  const int gx = f.nx * k + 1, gy = f.ny * k + 1;
  std::vector<Point3> ctrl(size_t(gx) * gy);
  for (int j = 0; j < gy; ++j)
    for (int i = 0; i < gx; ++i) {
      const double x = -0.5 * f.width + double(i) / k * f.dx(),
                   y = -0.5 * f.height + double(j) / k * f.dy();
      double z = 0;
      int n = 0;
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

/// OpenSubdiv's description of the control grid's quads, with creases of `sharp` on the
/// interior cell boundaries. The vectors keep the arrays the descriptor points into.
struct ControlMesh {
  std::vector<int> verts_per_face, face_verts, crease_pairs;
  std::vector<float> crease_w;
  Far::TopologyDescriptor desc;
};

void describe(ControlMesh& cm, int gx, int gy, int k, float sharp) {
  auto id = [&](int i, int j) { return j * gx + i; };
  for (int j = 0; j + 1 < gy; ++j)
    for (int i = 0; i + 1 < gx; ++i) {
      cm.verts_per_face.push_back(4);
      cm.face_verts.insert(cm.face_verts.end(),
                           {id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)});
    }
  if (sharp > 0) {
    for (int j = 0; j < gy; ++j)
      for (int i = 0; i + 1 < gx; ++i)
        if (j % k == 0 && j > 0 && j + 1 < gy)
          cm.crease_pairs.insert(cm.crease_pairs.end(), {id(i, j), id(i + 1, j)}),
              cm.crease_w.push_back(sharp);
    for (int i = 0; i < gx; ++i)
      for (int j = 0; j + 1 < gy; ++j)
        if (i % k == 0 && i > 0 && i + 1 < gx)
          cm.crease_pairs.insert(cm.crease_pairs.end(), {id(i, j), id(i, j + 1)}),
              cm.crease_w.push_back(sharp);
  }
  cm.desc.numVertices = gx * gy;
  cm.desc.numFaces = int(cm.verts_per_face.size());
  cm.desc.numVertsPerFace = cm.verts_per_face.data();
  cm.desc.vertIndicesPerFace = cm.face_verts.data();
  cm.desc.numCreases = int(cm.crease_w.size());
  cm.desc.creaseVertexIndexPairs = cm.crease_pairs.data();
  cm.desc.creaseWeights = cm.crease_w.data();
}

/// The limit surface's heights on the refined regular grid (rx x ry points).
std::vector<double> limitHeights(const FacetField& f, const SmoothOptions& opts, int& rx, int& ry) {
  const int k = std::max(1, opts.control_per_cell);
  const int gx = f.nx * k + 1, gy = f.ny * k + 1;  // control points per side
  const std::vector<Point3> ctrl = controlGrid(f, k);
  ControlMesh cm;
  describe(cm, gx, gy, k, float(creaseSharpness(opts.amount, opts.level)));
  Sdc::Options sdc;
  sdc.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER);
  using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
  std::unique_ptr<Far::TopologyRefiner> refiner(
      Factory::Create(cm.desc, Factory::Options(Sdc::SCHEME_CATMARK, sdc)));
  CAUSTICA_CHECK(refiner != nullptr, "OpenSubdiv could not build the control mesh");
  Far::TopologyRefiner::UniformOptions uo(opts.level);
  uo.fullTopologyInLastLevel = true;
  refiner->RefineUniform(uo);
  // Interpolate level by level, then take limit positions at the finest level.
  std::vector<Point3> buf(refiner->GetNumVerticesTotal());
  std::copy(ctrl.begin(), ctrl.end(), buf.begin());
  Far::PrimvarRefiner pr(*refiner);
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

  // The refined grid is regular: recover it by position (xy stay on the uniform grid).
  const int m = 1 << opts.level;
  rx = (gx - 1) * m + 1;
  ry = (gy - 1) * m + 1;
  std::vector<double> top(size_t(rx) * ry, 0.0);
  std::vector<int> seen(size_t(rx) * ry, 0);
  for (int v = 0; v < last.GetNumVertices(); ++v) {
    const Point3& p = limit[v];
    const int i = int(std::lround((p.p[0] + 0.5 * f.width) / f.width * (rx - 1)));
    const int j = int(std::lround((p.p[1] + 0.5 * f.height) / f.height * (ry - 1)));
    CAUSTICA_CHECK(i >= 0 && j >= 0 && i < rx && j < ry, "limit point off the grid");
    top[size_t(j) * rx + i] = p.p[2];
    ++seen[size_t(j) * rx + i];
  }
  for (int s : seen) CAUSTICA_CHECK(s == 1, "limit points do not form the refined grid");
  return top;
}

/// The solid under a heightfield of rx x ry points over the facets' rectangle: the top grid,
/// four sides down to z = 0, the back (fanned from its centre), every triangle tagged.
TriMesh solidUnder(const std::vector<double>& top, int rx, int ry, double width, double height) {
  TriMesh mesh;
  auto X = [&](int i) { return -0.5 * width + double(i) / (rx - 1) * width; };
  auto Y = [&](int j) { return -0.5 * height + double(j) / (ry - 1) * height; };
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
  int rx = 0, ry = 0;
  const std::vector<double> top = limitHeights(f, opts, rx, ry);
  return solidUnder(top, rx, ry, f.width, f.height);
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
