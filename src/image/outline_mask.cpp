#include "image/outline_mask.h"

#include <algorithm>
#include <map>

#include "core/error.h"

namespace caustica {
namespace {

/// A point on the doubled lattice: pixel centres at odd coordinates, the midpoints of the
/// edges between them at one odd and one even coordinate.
using Key = std::pair<int, int>;

/// Marching squares over the padded mask: per cell of four pixel centres, segments between the
/// midpoints of the edges whose ends differ; a saddle (lit on one diagonal only) cuts each lit
/// corner off on its own, so diagonal neighbours are never joined.
std::map<Key, std::vector<Key>> contourSegments(const std::vector<uint8_t>& lit, int w, int h) {
  auto at = [&](int i, int j) {
    return i >= 0 && j >= 0 && i < w && j < h && lit[size_t(j) * w + i];
  };
  std::map<Key, std::vector<Key>> links;
  auto link = [&](const Key& a, const Key& b) {
    links[a].push_back(b);
    links[b].push_back(a);
  };
  for (int j = -1; j < h; ++j)
    for (int i = -1; i < w; ++i) {
      // Corners c0 (i, j), c1 (i + 1, j), c2 (i + 1, j + 1), c3 (i, j + 1); edge k joins
      // corner k and k + 1.
      const bool c[4] = {at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)};
      const Key mid[4] = {{2 * i + 2, 2 * j + 1},
                          {2 * i + 3, 2 * j + 2},
                          {2 * i + 2, 2 * j + 3},
                          {2 * i + 1, 2 * j + 2}};
      std::vector<int> cut;
      for (int k = 0; k < 4; ++k)
        if (c[k] != c[(k + 1) % 4]) cut.push_back(k);
      if (cut.size() == 2) {
        link(mid[cut[0]], mid[cut[1]]);
      } else if (cut.size() == 4) {
        for (int k = 0; k < 4; ++k)
          if (c[k]) link(mid[(k + 3) % 4], mid[k]);  // corner k's two edges
      }
    }
  return links;
}

/// The closed rings of the contour, with the points on straight runs dropped.
std::vector<std::vector<Key>> rings(std::map<Key, std::vector<Key>> links) {
  std::vector<std::vector<Key>> out;
  while (!links.empty()) {
    std::vector<Key> ring;
    Key prev = links.begin()->first, cur = links.begin()->second.front();
    ring.push_back(prev);
    links.erase(prev);
    while (links.count(cur)) {
      ring.push_back(cur);
      const std::vector<Key> next = links[cur];
      links.erase(cur);
      const Key n = next[0] == prev ? next[1] : next[0];
      prev = cur;
      cur = n;
    }
    std::vector<Key> simple;
    for (size_t k = 0; k < ring.size(); ++k) {
      const Key &a = ring[(k + ring.size() - 1) % ring.size()], &b = ring[k],
                &c = ring[(k + 1) % ring.size()];
      const long cross = long(b.first - a.first) * (c.second - b.second) -
                         long(b.second - a.second) * (c.first - b.first);
      if (cross != 0) simple.push_back(b);
    }
    out.push_back(simple);
  }
  return out;
}

}  // namespace

std::vector<std::vector<Vec2>> maskRings(const Image& mask, double width, double height,
                                         const std::string& field) {
  const int w = mask.width, h = mask.height;
  std::vector<uint8_t> lit(size_t(w) * h);
  size_t count = 0;
  for (size_t k = 0; k < lit.size(); ++k) count += lit[k] = mask.pixels[k] >= 0.5f;
  if (count == 0)
    throw InputError(field + ": the mask has no lit pixel (inside is luminance at least 0.5)");
  std::vector<std::vector<Vec2>> out;
  for (const std::vector<Key>& r : rings(contourSegments(lit, w, h))) {
    std::vector<Vec2> ring;
    for (const Key& k : r)  // doubled lattice -> pixels -> mm (row 0 at +y)
      ring.push_back({-0.5 * width + (0.5 * k.first) / w * width,
                      0.5 * height - (0.5 * k.second) / h * height});
    if (Outline::signedArea(ring) < 0) std::reverse(ring.begin(), ring.end());
    out.push_back(ring);
  }
  // Nesting: a ring inside an even number of others bounds a piece, an odd number a hole.
  std::vector<int> depth(out.size(), 0);
  for (size_t a = 0; a < out.size(); ++a)
    for (size_t b = 0; b < out.size(); ++b)
      if (a != b && Outline::crosses(out[b], out[a][0].x, out[a][0].y)) ++depth[a];
  const size_t pieces =
      size_t(std::count_if(depth.begin(), depth.end(), [](int d) { return d % 2 == 0; }));
  if (pieces != 1)
    throw InputError(field + ": the mask's lit pixels form " + std::to_string(pieces) +
                     " separate pieces (diagonal neighbours do not join); the object must be one");
  std::vector<std::vector<Vec2>> ordered;  // the outside first, then the holes
  for (size_t k = 0; k < out.size(); ++k)
    if (depth[k] == 0) ordered.push_back(out[k]);
  for (size_t k = 0; k < out.size(); ++k)
    if (depth[k] != 0) ordered.push_back(out[k]);
  return ordered;
}

void loadOutline(Scene& scene) {
  Outline& o = scene.object.outline;
  if (o.kind != Outline::Kind::Mask) return;
  const Image mask = loadLuminance(o.image);
  o.rings = maskRings(mask, scene.object.width, scene.object.height,
                      scene.path + ": object.outline.image ('" + o.image + "')");
}

}  // namespace caustica
