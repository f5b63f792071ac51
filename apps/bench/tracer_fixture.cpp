#include "tracer_fixture.h"

#include "core/rng.h"
#include "geometry/facets.h"

namespace caustica {
namespace {

TriMesh randomSheet() {
  constexpr int n = TracerFixture::kCells;
  FacetField f;
  f.nx = f.ny = n;
  f.width = f.height = TracerFixture::kSize;
  Rng rng(256);
  for (int c = 0; c < n * n; ++c) {
    f.z0.push_back(6.0);
    f.a.push_back(0.6 * rng.uniform() - 0.3);
    f.b.push_back(0.6 * rng.uniform() - 0.3);
  }
  return facetSheet(f);
}

}  // namespace

TracerFixture::TracerFixture() : tracer(randomSheet()) {
  Receiver r;
  r.name = "r";
  r.z = 206;
  r.w = r.h = 100;
  r.res_x = r.res_y = 256;
  receivers = {r};
  options.width = options.height = kSize;
  options.nx = options.ny = kCells;
  options.rays_per_cell = 4;
  options.start_inside = true;
}

uint64_t TracerFixture::rawRays() const { return rawEmbreeUpRays(tracer, kSize, kSize, kRawSide); }

}  // namespace caustica
