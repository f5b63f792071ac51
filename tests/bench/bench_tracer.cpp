// Tracer throughput on a 256 x 256-cell faceted sheet, beside raw Embree rtcIntersect1 on the
// same mesh in the same run. Counters: segments/s and paths/s of the tracer, rays/s of raw
// Embree, and their ratio.
#include <benchmark/benchmark.h>

#include <chrono>
#include <functional>

#include "core/rng.h"
#include "geometry/facets.h"
#include "trace/tracer.h"

namespace caustica {
namespace {

constexpr int kCells = 256;
constexpr double kSize = 50.0;

const Tracer& sheetTracer() {
  static const Tracer* tracer = [] {
    FacetField f;
    f.nx = f.ny = kCells;
    f.width = f.height = kSize;
    Rng rng(256);
    for (int c = 0; c < kCells * kCells; ++c) {
      f.z0.push_back(6.0);
      f.a.push_back(0.6 * rng.uniform() - 0.3);
      f.b.push_back(0.6 * rng.uniform() - 0.3);
    }
    return new Tracer(facetSheet(f));
  }();
  return *tracer;
}

std::vector<Receiver> receivers() {
  Receiver r;
  r.name = "r";
  r.z = 206;
  r.w = r.h = 100;
  r.res_x = r.res_y = 256;
  return {r};
}

TraceOptions options() {
  TraceOptions o;
  o.width = o.height = kSize;
  o.nx = o.ny = kCells;
  o.rays_per_cell = 4;
  o.start_inside = true;
  return o;
}

double secondsOf(const std::function<void()>& fn) {
  const auto t0 = std::chrono::steady_clock::now();
  fn();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void BM_TracerVsRawEmbree(benchmark::State& state) {
  const Tracer& tracer = sheetTracer();
  const auto rx = receivers();
  const TraceOptions o = options();
  double trace_s = 0, raw_s = 0;
  uint64_t segments = 0, paths = 0, raw_rays = 0;
  const int raw_side = 2 * kCells;  // as many rays as the tracer's paths
  for (auto _ : state) {
    TraceResult r;
    trace_s += secondsOf([&] { r = tracer.trace(rx, o); });
    segments += r.segments;
    paths += r.paths;
    raw_s += secondsOf(
        [&] { benchmark::DoNotOptimize(rawEmbreeUpRays(tracer, kSize, kSize, raw_side)); });
    raw_rays += uint64_t(raw_side) * raw_side;
  }
  const double seg_rate = segments / trace_s, raw_rate = raw_rays / raw_s;
  state.counters["tracer_segments_per_s"] = seg_rate;
  state.counters["tracer_paths_per_s"] = paths / trace_s;
  state.counters["raw_rtcIntersect1_rays_per_s"] = raw_rate;
  state.counters["ratio"] = seg_rate / raw_rate;
  state.counters["segments_per_path"] = double(segments) / double(paths);
}
BENCHMARK(BM_TracerVsRawEmbree)->Unit(benchmark::kMillisecond)->MinTime(2.0)->UseRealTime();

void BM_Tracer(benchmark::State& state) {
  const Tracer& tracer = sheetTracer();
  const auto rx = receivers();
  const TraceOptions o = options();
  uint64_t segments = 0;
  for (auto _ : state) segments += tracer.trace(rx, o).segments;
  state.counters["segments_per_s"] =
      benchmark::Counter(double(segments), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Tracer)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RawEmbree(benchmark::State& state) {
  const Tracer& tracer = sheetTracer();
  uint64_t rays = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(rawEmbreeUpRays(tracer, kSize, kSize, 2 * kCells));
    rays += uint64_t(4) * kCells * kCells;
  }
  state.counters["rays_per_s"] = benchmark::Counter(double(rays), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RawEmbree)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace caustica

BENCHMARK_MAIN();
