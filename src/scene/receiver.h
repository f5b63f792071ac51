// Where a pattern lives in space: its rectangle on its receiver plane, and the mapping from
// world (x, y) to pixel (col, row). Image columns run towards -x and rows towards -y, so that a
// viewer between object and receiver, facing the receiver (+z), sees the image upright.
#pragma once

#include <cmath>
#include <string>

#include "scene/scene.h"

namespace caustica {

struct Receiver {
  std::string name;
  double z = 0;              ///< mm, receiver plane
  double cx = 0, cy = 0;     ///< mm, rectangle centre
  double w = 0, h = 0;       ///< mm, rectangle size
  int res_x = 1, res_y = 1;  ///< pixels
  double weight = 1;

  double pixelWidth() const { return w / res_x; }
  double pixelHeight() const { return h / res_y; }

  /// Continuous pixel coordinates of world point (x, y) on the plane.
  void toPixel(double x, double y, double& col, double& row) const {
    col = (cx + 0.5 * w - x) / w * res_x;
    row = (cy + 0.5 * h - y) / h * res_y;
  }
  /// The pixel containing (x, y), or false when outside the rectangle.
  bool pixelOf(double x, double y, int& col, int& row) const {
    double c, r;
    toPixel(x, y, c, r);
    if (!(c >= 0 && c < res_x && r >= 0 && r < res_y)) return false;
    col = static_cast<int>(c);
    row = static_cast<int>(r);
    return true;
  }
  /// World (x, y) of continuous pixel coordinates.
  void toWorld(double col, double row, double& x, double& y) const {
    x = cx + 0.5 * w - col / res_x * w;
    y = cy + 0.5 * h - row / res_y * h;
  }
  /// The same plane and centre over `factor` times the extent, at the same pixel count.
  Receiver widened(double factor) const {
    Receiver r = *this;
    r.w *= factor;
    r.h *= factor;
    return r;
  }
};

/// Pattern k's receiver in the scene's frame; its working grid defaults to the cell grid.
inline Receiver receiverFor(const Scene& scene, size_t k) {
  const PatternSpec& p = scene.patterns[k];
  Receiver r;
  r.name = p.name;
  r.z = scene.receiverZ(k);
  r.cx = p.center_x;
  r.cy = p.center_y;
  r.w = p.size_w;
  r.h = p.size_h;
  r.res_x = p.res_x > 0 ? p.res_x : scene.object.nx;
  r.res_y = p.res_y > 0 ? p.res_y : scene.object.ny;
  r.weight = p.weight;
  return r;
}

}  // namespace caustica
