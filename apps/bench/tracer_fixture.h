// The tracer throughput fixture the bench and the Google Benchmarks share: a 256 x 256-cell
// faceted sheet with seeded random tilts, lit from inside the glass, one receiver, beside raw
// Embree rtcIntersect1 on the same mesh.
#pragma once

#include <vector>

#include "trace/tracer.h"

namespace caustica {

struct TracerFixture {
  static constexpr int kCells = 256;
  static constexpr double kSize = 50.0;        ///< mm, the sheet's side
  static constexpr int kRawSide = 2 * kCells;  ///< raw rays per side: as many as the tracer's paths

  TracerFixture();
  Tracer tracer;
  std::vector<Receiver> receivers;
  TraceOptions options;

  /// Raw rtcIntersect1 rays straight up through the sheet (kRawSide^2); returns rays hit.
  uint64_t rawRays() const;
};

}  // namespace caustica
