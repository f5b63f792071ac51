// The object's outline seen from +z: a rectangle (width x height, the default), the ellipse
// inscribed in it ("circle"), a simple polygon (mm), or a mask image over width x height (lit =
// inside; its contour traced into rings by image/outline_mask.h when the scene is loaded). Only the
// cells inside carry light; the solid is cut by the vertical prism over the outline (CGAL
// corefinement, geometry/outline_clip.h), so its side follows the outline exactly.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/vec.h"

namespace caustica {

struct Outline {
  enum class Kind { Rectangle, Circle, Polygon, Mask };
  Kind kind = Kind::Rectangle;
  std::vector<Vec2> points;  ///< polygon: mm, in the scene's frame, as given
  std::string image;         ///< mask: the image file (absolute path)
  /// mask: its contour (mm), counter-clockwise rings: the first the outside, the others holes.
  std::vector<std::vector<Vec2>> rings;

  std::string typeName() const {
    switch (kind) {
      case Kind::Rectangle:
        return "rectangle";
      case Kind::Circle:
        return "circle";
      case Kind::Polygon:
        return "polygon";
      case Kind::Mask:
        return "mask";
    }
    return "rectangle";
  }

  /// Every ring of the boundary, counter-clockwise: the outside first, then any holes.
  std::vector<std::vector<Vec2>> boundaries(double width, double height) const {
    if (kind == Kind::Mask) return rings;
    return {boundary(width, height)};
  }

  /// The boundary as a counter-clockwise polygon: the rectangle's corners, the polygon's points,
  /// or the ellipse's polygon with every vertex on the ellipse and every chord within
  /// `tolerance` mm of it.
  std::vector<Vec2> boundary(double width, double height, double tolerance = 0.005) const {
    std::vector<Vec2> b;
    if (kind == Kind::Rectangle) {
      b = {{-0.5 * width, -0.5 * height},
           {0.5 * width, -0.5 * height},
           {0.5 * width, 0.5 * height},
           {-0.5 * width, 0.5 * height}};
    } else if (kind == Kind::Circle) {
      // A chord of an arc of radius R over angle da is within R da^2 / 8 of it; the ellipse's
      // largest radius of curvature is a^2 / b (a >= b its semi-axes).
      const double a = 0.5 * std::max(width, height), c = 0.5 * std::min(width, height);
      const double radius = a * a / c;
      const int n =
          std::clamp(int(std::ceil(2 * M_PI / std::sqrt(8 * tolerance / radius))), 64, 8192);
      // Half a step off the axes, and a hair inside the rectangle it is inscribed in: no
      // vertex on the cell grid's middle lines, no contact with the slab's sides.
      const double sx = 0.5 * width - 1e-3, sy = 0.5 * height - 1e-3;
      for (int i = 0; i < n; ++i) {
        const double t = 2 * M_PI * (i + 0.5) / n;
        b.push_back({sx * std::cos(t), sy * std::sin(t)});
      }
    } else {
      b = points;
      if (signedArea(b) < 0) std::reverse(b.begin(), b.end());
    }
    return b;
  }

  /// Whether (x, y) lies inside (for a polygon or a mask's rings: by the crossing number).
  bool contains(double x, double y, double width, double height) const {
    if (kind == Kind::Rectangle) return std::abs(x) <= 0.5 * width && std::abs(y) <= 0.5 * height;
    if (kind == Kind::Circle) {
      const double u = x / (0.5 * width), v = y / (0.5 * height);
      return u * u + v * v <= 1.0;
    }
    if (kind == Kind::Polygon) return crosses(points, x, y);
    bool in = false;
    for (const std::vector<Vec2>& r : rings) in ^= crosses(r, x, y);
    return in;
  }

  /// Whether a ray from (x, y) towards +x crosses `ring` an odd number of times.
  static bool crosses(const std::vector<Vec2>& ring, double x, double y) {
    bool in = false;
    for (size_t i = 0, j = ring.size() - 1; i < ring.size(); j = i++) {
      const Vec2 &p = ring[i], &q = ring[j];
      if ((p.y > y) != (q.y > y) && x < (q.x - p.x) * (y - p.y) / (q.y - p.y) + p.x) in = !in;
    }
    return in;
  }

  /// The area of a polygon, positive when counter-clockwise (the shoelace formula).
  static double signedArea(const std::vector<Vec2>& p) {
    double a = 0;
    for (size_t i = 0, j = p.size() - 1; i < p.size(); j = i++)
      a += p[j].x * p[i].y - p[i].x * p[j].y;
    return 0.5 * a;
  }
};

}  // namespace caustica
