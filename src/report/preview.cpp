#include "report/preview.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "image/image.h"
#include "trace/tracer.h"

namespace caustica {

double writePreview(const std::string& path, const TriMesh& mesh, const PreviewOptions& o) {
  const double el = o.elevation_deg * M_PI / 180, az = o.azimuth_deg * M_PI / 180;
  // Camera frame: `back` points from the part towards the camera.
  const Vec3 back{std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el)};
  const Vec3 right = normalize(cross(Vec3{0, 0, 1}, back));
  const Vec3 up = cross(back, right);
  const Box3 box = boundingBox(mesh);
  std::vector<float> rgb(size_t(3) * o.width * o.height, 1.f);
  if (mesh.triangles.empty() || box.empty()) {
    writePngRgb(path, o.width, o.height, rgb);
    return 0;
  }
  const Vec3 centre = 0.5 * (box.lo + box.hi);
  double half_w = 0, half_h = 0, depth = 0;
  for (int k = 0; k < 8; ++k) {
    const Vec3 c{k & 1 ? box.hi.x : box.lo.x, k & 2 ? box.hi.y : box.lo.y,
                 k & 4 ? box.hi.z : box.lo.z};
    half_w = std::max(half_w, std::abs(dot(c - centre, right)));
    half_h = std::max(half_h, std::abs(dot(c - centre, up)));
    depth = std::max(depth, std::abs(dot(c - centre, back)));
  }
  // 6% margin; square pixels.
  const double scale = 1.06 * std::max(half_w / (0.5 * o.width), half_h / (0.5 * o.height));
  // The key light grazes the front (25 degrees above it), so that tilts of a degree or two
  // between neighbouring facets show as visibly different shades.
  const Vec3 key = normalize(Vec3{-0.75, 0.55, 0.6});
  std::optional<Tracer> own;
  const Tracer& tracer = o.tracer ? *o.tracer : own.emplace(mesh);
  std::vector<uint8_t> hit(size_t(o.width) * o.height, 0);
  tbb::parallel_for(0, o.height, [&](int row) {
    for (int col = 0; col < o.width; ++col) {
      const double u = (col + 0.5 - 0.5 * o.width) * scale,
                   v = (0.5 * o.height - row - 0.5) * scale;
      const Vec3 origin = centre + u * right + v * up + (2 * depth + 1) * back;
      uint32_t prim = 0;
      const double t = tracer.intersect(origin, -back, &prim);
      float* px = &rgb[3 * (size_t(row) * o.width + col)];
      if (t < 0) {
        // A soft vertical gradient behind the part.
        const float g = 0.97f - 0.07f * float(row) / float(o.height);
        px[0] = px[1] = px[2] = g;
        continue;
      }
      hit[size_t(row) * o.width + col] = 1;
      const auto& tri = mesh.triangles[prim];
      const Vec3& p0 = mesh.vertices[tri[0]];
      Vec3 n = normalize(cross(mesh.vertices[tri[1]] - p0, mesh.vertices[tri[2]] - p0));
      if (dot(n, back) < 0) n = -n;  // seen from inside through a gap: shade the side we see
      const double diffuse = std::max(0.0, dot(n, key));
      const double fill = 0.35 * std::max(0.0, dot(n, back));
      const Vec3 h = normalize(key + back);
      const double spec = 0.35 * std::pow(std::max(0.0, dot(n, h)), 60.0);
      for (int c = 0; c < 3; ++c)
        px[c] = float(std::min(1.0, o.colour[c] * (0.15 + 1.1 * diffuse + fill) + spec));
    }
  });
  writePngRgb(path, o.width, o.height, rgb);
  size_t lit = 0;
  for (uint8_t b : hit) lit += b;
  return double(lit) / double(hit.size());
}

}  // namespace caustica
