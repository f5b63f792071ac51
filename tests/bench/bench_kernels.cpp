// The hot kernels alone: the fast footprint model, the joint-pmf solve, the lbfgs loss and
// gradient, wall construction, the planar regions' re-cut, object.step and the CGAL check, on the
// bundled default scene at 128 x 128 cells (or a seeded random facet field of that size).
#include <benchmark/benchmark.h>

#include <filesystem>
#include <memory>

#include "core/rng.h"
#include "examples/examples.h"
#include "export/export.h"
#include "export/step.h"
#include "geometry/facets.h"
#include "geometry/heights.h"
#include "geometry/planar_regions.h"
#include "geometry/retriangulate.h"
#include "geometry/solid.h"
#include "geometry/validate.h"
#include "image/targets.h"
#include "optics/optics.h"
#include "solver/candidates.h"
#include "solver/fast_model.h"
#include "solver/joint_pmf.h"
#include "solver/lbfgs_solver.h"
#include "solver/registry.h"
#include "trace/tracer.h"
#include "trace/vertical_hits.h"

namespace caustica {
namespace {

struct Setup {
  Scene scene;
  std::vector<Target> targets;
  std::vector<Receiver> receivers;
};

const Setup& defaultScene(int cells) {
  static std::map<int, std::unique_ptr<Setup>> cache;
  auto& s = cache[cells];
  if (!s) {
    const std::string dir = (std::filesystem::temp_directory_path() /
                             ("caustica-bench-kernels-" + std::to_string(cells)))
                                .string();
    s = std::make_unique<Setup>();
    s->scene = loadScene(writeExample("default", dir), solverCatalog());
    s->scene.object.nx = s->scene.object.ny = cells;
    s->targets = loadTargets(s->scene);
    for (const Target& t : s->targets) s->receivers.push_back(t.receiver);
  }
  return *s;
}

FacetField randomField(int cells) {
  FacetField f;
  f.nx = f.ny = cells;
  f.width = f.height = 40;
  Rng rng(7);
  for (int c = 0; c < cells * cells; ++c) {
    f.z0.push_back(6.0 + 0.05 * rng.uniform());
    f.a.push_back(0.4 * rng.uniform() - 0.2);
    f.b.push_back(0.4 * rng.uniform() - 0.2);
  }
  return f;
}

void BM_FastModel(benchmark::State& state) {
  const Setup& s = defaultScene(int(state.range(0)));
  const FacetField f = randomField(int(state.range(0)));
  ObjectSpec o = s.scene.object;
  o.nx = f.nx;
  o.ny = f.ny;
  const Illumination light = illuminate(o, s.scene.designLight());
  for (auto _ : state)
    benchmark::DoNotOptimize(fastModel(f, light, s.scene.object.ior, s.receivers));
  state.counters["cells_per_s"] =
      benchmark::Counter(double(f.cells()) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_FastModel)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_JointPmf(benchmark::State& state) {
  const Setup& s = defaultScene(int(state.range(0)));
  const DirectionGrid g = buildCandidates(s.scene, s.receivers);
  for (auto _ : state) benchmark::DoNotOptimize(solveJointPmf(s.scene, s.targets, g, {true, 1}));
}
BENCHMARK(BM_JointPmf)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_LbfgsLossAndGradient(benchmark::State& state) {
  const Setup& s = defaultScene(int(state.range(0)));
  std::vector<double> x(2 * size_t(state.range(0)) * state.range(0), 0.1), g;
  for (auto _ : state) benchmark::DoNotOptimize(lbfgsFinestLoss(s.scene, s.targets, {}, x, g));
}
BENCHMARK(BM_LbfgsLossAndGradient)
    ->Arg(128)
    ->Arg(256)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// The default scene's solve; the second argument is LbfgsOptions::start (0 best of both, 1
/// direct, 2 from the half grid: only grids of 65 to 128 cells try both).
void BM_LbfgsSolve(benchmark::State& state) {
  const Setup& s = defaultScene(int(state.range(0)));
  LbfgsOptions opts;
  opts.start = LbfgsOptions::Start(state.range(1));
  for (auto _ : state) benchmark::DoNotOptimize(solveLbfgs(s.scene, s.targets, opts));
}
BENCHMARK(BM_LbfgsSolve)
    ->Args({64, 0})
    ->Args({128, 0})
    ->Args({128, 1})
    ->Args({128, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The facet heights: the least-squares integration of the slopes (one sparse factorisation,
// then a solve per pass).
void BM_IntegrateHeights(benchmark::State& state) {
  FacetField f = randomField(int(state.range(0)));
  for (auto _ : state) {
    integrateHeights(f, 6.0, 2.0);
    benchmark::DoNotOptimize(f.z0.data());
  }
}
BENCHMARK(BM_IntegrateHeights)->Arg(256)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_BuildSolid(benchmark::State& state) {
  const FacetField f = randomField(int(state.range(0)));
  size_t triangles = 0;
  for (auto _ : state) triangles = buildSolid(f, {}, nullptr).triangles.size();
  state.counters["triangles"] = double(triangles);
}
BENCHMARK(BM_BuildSolid)->Arg(128)->Arg(512)->Unit(benchmark::kMillisecond)->UseRealTime();

// CGAL's whole check; the second argument 0: its self-intersection test as one call on the
// whole mesh, 1: tile by tile (CheckOptions::tile_faces, the default), 2: tile by tile with the
// Surface_mesh built by CGAL's soup functions instead of directly (CheckOptions::direct_build).
void BM_CgalCheck(benchmark::State& state) {
  TriMesh m = buildSolid(randomField(int(state.range(0))), {}, nullptr);
  roundToFloat(m);
  weldExact(m);
  CheckOptions opts;
  if (state.range(1) == 0) opts.tile_faces = 0;
  if (state.range(1) == 2) opts.direct_build = false;
  for (auto _ : state) benchmark::DoNotOptimize(checkMesh(m, opts));
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_CgalCheck)
    ->Args({128, 0})
    ->Args({128, 1})
    ->Args({256, 0})
    ->Args({256, 1})
    ->Args({256, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

/// A random field's solid as the design writes it (rounded, welded, regions re-cut).
TriMesh writtenSolid(int cells) {
  TriMesh m = buildSolid(randomField(cells), {}, nullptr);
  roundToFloat(m);
  weldExact(m);
  return retriangulate(m, planarRegions(m));
}

// The planar regions and their constrained Delaunay re-cut (what the design adds after the
// builder), on the builder's solid.
void BM_RegionsAndRecut(benchmark::State& state) {
  TriMesh m = buildSolid(randomField(int(state.range(0))), {}, nullptr);
  roundToFloat(m);
  weldExact(m);
  size_t triangles = 0;
  for (auto _ : state) triangles = retriangulate(m, planarRegions(m)).triangles.size();
  state.counters["triangles_before"] = double(m.triangles.size());
  state.counters["triangles_after"] = double(triangles);
}
BENCHMARK(BM_RegionsAndRecut)->Arg(64)->Arg(128)->Unit(benchmark::kMillisecond)->UseRealTime();

// The exact weld of a triangle soup (every triangle its own three vertices, as an STL is
// read) of the written solid of a random field (arg cells a side).
void BM_WeldSoup(benchmark::State& state) {
  const TriMesh m = writtenSolid(int(state.range(0)));
  TriMesh soup;
  for (const auto& t : m.triangles) {
    const uint32_t v = uint32_t(soup.vertices.size());
    for (uint32_t c : t) soup.vertices.push_back(m.vertices[c]);
    soup.triangles.push_back({v, v + 1, v + 2});
  }
  for (auto _ : state) {
    state.PauseTiming();
    TriMesh w = soup;
    state.ResumeTiming();
    weldExact(w);
    benchmark::DoNotOptimize(w.vertices.size());
  }
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_WeldSoup)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

// object.step: the B-rep built, checked by OCCT's analyser and written (faceted B-rep).
void BM_WriteStep(benchmark::State& state) {
  const TriMesh m = writtenSolid(int(state.range(0)));
  const std::vector<PlanarRegion> regions = planarRegions(m);
  const std::string path =
      (std::filesystem::temp_directory_path() / "caustica-bench-kernels.step").string();
  StepSummary s;
  for (auto _ : state) s = writeStep(path, m, regions, "bench");
  state.counters["faces"] = double(s.faces);
  state.counters["MB"] = double(s.bytes) / 1e6;
  std::filesystem::remove(path);
}
BENCHMARK(BM_WriteStep)->Arg(32)->Arg(64)->Unit(benchmark::kMillisecond)->UseRealTime();

// Each mesh format alone (arg 1: its index in meshExporters(): STL, OBJ, PLY, 3MF), on the
// written solid of a random field (arg 0 cells a side); the design writes them at once.
void BM_ExportFormat(benchmark::State& state) {
  const TriMesh m = writtenSolid(int(state.range(0)));
  const MeshExporter& format = meshExporters().at(size_t(state.range(1)));
  const std::string path =
      (std::filesystem::temp_directory_path() / ("caustica-bench-kernels." + format.extension))
          .string();
  for (auto _ : state) format.write(path, m, {});
  state.SetLabel(format.format);
  state.counters["triangles"] = double(m.triangles.size());
  state.counters["MB"] = double(std::filesystem::file_size(path)) / 1e6;
  std::filesystem::remove(path);
}
BENCHMARK(BM_ExportFormat)
    ->ArgsProduct({{256}, {0, 1, 2, 3}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The tracer's set-up on the written solid of a random field (arg cells a side): Embree's BVH
// (build quality high) and the per-triangle data every trace, probe and preview needs.
void BM_TracerBuild(benchmark::State& state) {
  const TriMesh m = writtenSolid(int(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(Tracer(m).bounds());
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_TracerBuild)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

// Embree's build of the tracer's scene, done by its first trace (Tracer::prepare), on the
// written solid of a random field (arg 0 cells a side) for arg 1 rays a cell: 1 asks for the
// low build (fewer rays than triangles, as a milled solid's trace), 16 the high one.
void BM_TracerCommit(benchmark::State& state) {
  const int n = int(state.range(0));
  const TriMesh m = writtenSolid(n);
  TraceOptions o;
  o.width = o.height = 40;
  o.nx = o.ny = n;
  o.rays_per_cell = int(state.range(1));
  for (auto _ : state) {
    state.PauseTiming();
    auto tracer = std::make_unique<Tracer>(m);
    state.ResumeTiming();
    tracer->prepare(o);
    state.PauseTiming();
    tracer.reset();
    state.ResumeTiming();
  }
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_TracerCommit)
    ->ArgsProduct({{256}, {1, 16}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// The plan grid a trace answers vertical rays with (trace/vertical_hits.h), built on the
// written solid of a random field, its vertices rounded to float32 as the tracer holds them.
void BM_VerticalHitsBuild(benchmark::State& state) {
  const TriMesh m = writtenSolid(int(state.range(0)));
  std::vector<Vec3> verts;
  for (const Vec3& v : m.vertices) verts.push_back({float(v.x), float(v.y), float(v.z)});
  for (auto _ : state) benchmark::DoNotOptimize(VerticalHits(verts, m.triangles).indexed());
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_VerticalHitsBuild)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

// One closed-stage trace of the written solid of a random field (arg cells a side) as a
// design traces it: a parallel light along z, 16 rays per cell, the exact direct light with
// the walls' shadows, one receiver a pixel per cell. The tracer (its BVH) is built outside the
// timing; the plan grid and the shadows are built inside it, once per trace, as in a design.
void BM_TraceSolid(benchmark::State& state) {
  const int n = int(state.range(0));
  const TriMesh m = writtenSolid(n);
  Receiver r;
  r.name = "r";
  r.z = 206;
  r.w = r.h = 40;
  r.res_x = r.res_y = n;
  TraceOptions o;
  o.width = o.height = 40;
  o.nx = o.ny = n;
  o.direct = DirectLight::Exact;
  o.roulette = 0.05;
  for (auto _ : state) {
    state.PauseTiming();
    auto tracer = std::make_unique<Tracer>(m);
    tracer->prepare(o);
    state.ResumeTiming();
    benchmark::DoNotOptimize(tracer->trace({r}, o).paths);
    state.PauseTiming();
    tracer.reset();
    state.ResumeTiming();
  }
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_TraceSolid)->Arg(256)->Unit(benchmark::kMillisecond)->UseRealTime();

// The polygon-mesh precondition alone: checkMesh's sorted-array test (arg 1) against CGAL's
// is_polygon_soup_a_polygon_mesh (arg 0), on the same solid.
void BM_PolygonMeshTest(benchmark::State& state) {
  TriMesh m = buildSolid(randomField(int(state.range(0))), {}, nullptr);
  roundToFloat(m);
  weldExact(m);
  const bool fast = state.range(1) != 0;
  for (auto _ : state) benchmark::DoNotOptimize(soupIsPolygonMesh(m, fast));
  state.counters["triangles"] = double(m.triangles.size());
}
BENCHMARK(BM_PolygonMeshTest)
    ->Args({128, 0})
    ->Args({128, 1})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace caustica

BENCHMARK_MAIN();
