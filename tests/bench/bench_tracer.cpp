// Tracer throughput on a 256 x 256-cell faceted sheet, beside raw Embree rtcIntersect1 on the
// same mesh in the same run. Counters: segments/s (Embree's and the plan grid's vertical
// ones) and paths/s of the tracer, rays/s of raw Embree, and their ratio.
#include <benchmark/benchmark.h>

#include <chrono>
#include <functional>

#include "tracer_fixture.h"

namespace caustica {
namespace {

const TracerFixture& fixture() {
  static const TracerFixture* fx = new TracerFixture();
  return *fx;
}

double secondsOf(const std::function<void()>& fn) {
  const auto t0 = std::chrono::steady_clock::now();
  fn();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void BM_TracerVsRawEmbree(benchmark::State& state) {
  const TracerFixture& fx = fixture();
  double trace_s = 0, raw_s = 0;
  uint64_t segments = 0, paths = 0, raw_rays = 0;
  for (auto _ : state) {
    TraceResult r;
    trace_s += secondsOf([&] { r = fx.tracer.trace(fx.receivers, fx.options); });
    segments += r.segments + r.vertical_segments;  // Embree's and the plan grid's
    paths += r.paths;
    raw_s += secondsOf([&] { benchmark::DoNotOptimize(fx.rawRays()); });
    raw_rays += uint64_t(TracerFixture::kRawSide) * TracerFixture::kRawSide;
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
  const TracerFixture& fx = fixture();
  uint64_t segments = 0;
  for (auto _ : state) {
    const TraceResult r = fx.tracer.trace(fx.receivers, fx.options);
    segments += r.segments + r.vertical_segments;
  }
  state.counters["segments_per_s"] =
      benchmark::Counter(double(segments), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_Tracer)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_RawEmbree(benchmark::State& state) {
  const TracerFixture& fx = fixture();
  uint64_t rays = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(fx.rawRays());
    rays += uint64_t(TracerFixture::kRawSide) * TracerFixture::kRawSide;
  }
  state.counters["rays_per_s"] = benchmark::Counter(double(rays), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_RawEmbree)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace caustica

BENCHMARK_MAIN();
