#include "bench.h"

#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/rng.h"
#include "examples/examples.h"
#include "geometry/facets.h"
#include "image/image.h"
#include "metrics/metrics.h"
#include "pipeline/outputs.h"
#include "pipeline/serialize.h"
#include "report/chart.h"
#include "solver/registry.h"
#include "trace/tracer.h"
#include "tracer_fixture.h"

extern char** environ;

namespace fs = std::filesystem;
using nlohmann::json;

namespace caustica {
namespace {

const std::vector<std::string> kScenes = {"single",        "default", "similar", "four-bars",
                                          "rotating-star", "text",    "qr"};

struct RunResult {
  BenchRun run;
  bool ok = false;
  std::string error;
  double wall_s = 0, peak_mb = 0;
  json metrics;
  // From metrics.json: the STL stage's means over patterns, and seconds.
  double rel_l2 = NAN, ssim = NAN, efficiency = NAN, total_s = NAN, solve_s = NAN, optimize_s = 0;
  double noise = NAN, leak = NAN;  ///< the STL stage's mean noise floor and leak
  int rays_per_cell = 0;           ///< the STL stage's (the design raises it for the noise rule)
  /// The STL stage's mean rel_l2 with render and image both area-resampled to 64 px across
  /// (kCommonPixels): grids compared at one resolution.
  double rel_l2_common = NAN;
  /// The default scene's runs: the STL traced again onto receivers kOffGrid times finer than
  /// the run's own (converged), the mean rel_l2 there: a design the lattice of its own grid
  /// flatters reads badly on any other.
  double rel_l2_off_grid = NAN;
  size_t patterns = 0;
  /// A run with threads set: 1 when its STL is byte for byte the same run's on every core, 0
  /// when it differs, -1 where there is no such run to compare.
  int same_stl = -1;
  /// BenchRun::repeats above 1: every process's wall seconds, in order, and whether every
  /// repeat wrote the first one's STL byte for byte.
  std::vector<double> repeat_walls;
  bool repeats_same_stl = true;
};

constexpr int kCommonPixels = 64;
constexpr int kSpeedRepeats = 3;  ///< processes per speed goal's run (BenchRun::repeats)
constexpr double kOffGrid = 1.5;

/// Mean over the run's patterns of rel_l2 at a common resolution: the STL stage's render and the
/// pattern's own image, each area-resampled to kCommonPixels across.
double commonRelL2(const std::string& scene_path, const std::string& out) {
  const json scene = json::parse(readFileBytes(scene_path));
  double sum = 0;
  size_t n = 0;
  for (const json& p : scene["patterns"]) {
    const std::string name = p["name"].get<std::string>();
    const Image render = loadLuminance(out + "/stl/" + name + "_render.exr");
    const Image image = loadLuminance(p["image"].get<std::string>());
    const int w = kCommonPixels;
    const int h = std::max(1, int(std::lround(double(w) * render.height / render.width)));
    sum += compareImages(resample(render, w, h), resample(image, w, h), 1.0).rel_l2;
    ++n;
  }
  return n ? sum / double(n) : NAN;
}

std::string lastLines(const std::string& text, size_t n) {
  size_t pos = text.size();
  for (size_t k = 0; k <= n && pos > 0; ++k) pos = text.rfind('\n', pos - 1);
  return pos == std::string::npos ? text : text.substr(pos + 1);
}

/// The scene of one run: the bundled example with the run's grid, rays, solver and steps.
std::string writeRunScene(const BenchRun& r, const std::string& scene_dir,
                          const std::string& run_dir) {
  json j = json::parse(readFileBytes(scene_dir + "/scene.json"));
  j["object"]["cells"] = {r.cells, r.cells};
  j["trace"]["rays_per_cell"] = r.rays_per_cell;
  j["solver"] = {{"name", r.solver}};
  if (r.dark_weight > 0) j["solver"]["dark_weight"] = r.dark_weight;
  if (r.optimize) {
    const SolverEntry& e = findSolver(r.solver, "bench run " + r.id());
    if (e.bench_variant_scene.empty())
      throw InputError("bench run " + r.id() + ": solver " + r.solver + " has no bench variant");
    j.merge_patch(json::parse(e.bench_variant_scene));
  }
  for (auto& p : j["patterns"])
    p["image"] = fs::absolute(scene_dir + "/" + p["image"].get<std::string>()).string();
  ensureDirectory(run_dir);
  const std::string path = run_dir + "/scene.json";
  writeFileAtomically(path, [&](std::ostream& o) { o << j.dump(2) << "\n"; });
  return path;
}

/// Runs this caustica binary with `args` as a child process, its output into `log_path`;
/// returns its wait status, its resource use in `ru`.
int runCaustica(std::vector<std::string> args, const std::string& log_path, struct rusage& ru) {
  const std::string exe = fs::read_symlink("/proc/self/exe").string();
  args.insert(args.begin(), exe);
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, exe.c_str(), &fa, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw IoError("bench: cannot start " + exe + ": " + std::strerror(rc));
  int status = 0;
  ru = {};
  while (wait4(pid, &status, 0, &ru) < 0 && errno == EINTR) {
  }
  return status;
}

/// The mean rel_l2 of the run's STL traced onto receivers kOffGrid times finer than the run's
/// own (RunResult::rel_l2_off_grid), where the screens go (scene_adjusted.json, where the run
/// moved them); NAN where the trace fails.
double offGridRelL2(const std::string& scene_path, const std::string& run_dir, int cells) {
  const std::string adjusted = run_dir + "/out/scene_adjusted.json";
  const std::string base = fs::exists(adjusted) ? adjusted : scene_path;
  json j = json::parse(readFileBytes(base));
  const fs::path base_dir = fs::path(base).parent_path();
  for (auto& p : j["patterns"]) {
    p["image"] = fs::absolute(base_dir / p["image"].get<std::string>()).string();
    const int rx = p.contains("resolution") ? p["resolution"][0].get<int>() : cells;
    const int ry = p.contains("resolution") ? p["resolution"][1].get<int>() : cells;
    p["resolution"] = {int(std::lround(kOffGrid * rx)), int(std::lround(kOffGrid * ry))};
  }
  const std::string off_scene = run_dir + "/scene_off_grid.json";
  writeFileAtomically(off_scene, [&](std::ostream& o) { o << j.dump(2) << "\n"; });
  struct rusage ru {};
  const int status = runCaustica(
      {"trace", run_dir + "/out/object.stl", "--scene", off_scene, "-o", run_dir + "/off_grid"},
      run_dir + "/off_grid_log.txt", ru);
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) return NAN;
  const json m = json::parse(readFileBytes(run_dir + "/off_grid/metrics.json"));
  const json& ps = m["stages"].back()["patterns"];
  double sum = 0;
  for (const json& p : ps) sum += p["rel_l2"].get<double>();
  return ps.empty() ? NAN : sum / double(ps.size());
}

/// Runs `caustica design` on the scene as a child process; its output goes to `log_path`.
/// One `caustica design` process of run r into run_dir/out: its seconds, peak memory and
/// metrics.json's numbers.
RunResult runProcess(const BenchRun& r, const std::string& scene_path, const std::string& run_dir) {
  RunResult res;
  res.run = r;
  const std::string out = run_dir + "/out", log_path = run_dir + "/log.txt";
  const auto t0 = std::chrono::steady_clock::now();
  struct rusage ru {};
  std::vector<std::string> args = {"design", scene_path, "-o", out};
  if (r.threads > 0) args.insert(args.begin(), {"--threads", std::to_string(r.threads)});
  const int status = runCaustica(args, log_path, ru);
  res.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  res.peak_mb = double(ru.ru_maxrss) / 1024.0;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    res.error = "exit " +
                std::to_string(WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status)) +
                ": " + lastLines(readFileBytes(log_path), 2);
    return res;
  }
  res.metrics = json::parse(readFileBytes(out + "/metrics.json"));
  res.ok = true;
  res.total_s = res.metrics["seconds_total"].get<double>();
  if (res.metrics.contains("optimization"))
    res.optimize_s = res.metrics["optimization"]["seconds"].get<double>();
  for (const json& s : res.metrics["stages"]) {
    if (s["name"] == "model") res.solve_s = s["seconds"].get<double>();
    if (s["name"] != "stl") continue;
    double e = 0, q = 0, f = 0, n = 0, l = 0;
    for (const json& p : s["patterns"]) {
      e += p["rel_l2"].get<double>();
      q += p["ssim"].get<double>();
      f += p["efficiency"].get<double>();
      n += p["noise_floor"].is_number() ? p["noise_floor"].get<double>() : NAN;
      l += p["leak"].get<double>();
    }
    res.patterns = s["patterns"].size();
    res.rel_l2 = e / res.patterns;
    res.ssim = q / res.patterns;
    res.efficiency = f / res.patterns;
    res.noise = n / res.patterns;
    res.leak = l / res.patterns;
    res.rays_per_cell = s["rays_per_cell"].get<int>();
  }
  return res;
}

/// Run r: its process (BenchRun::repeats of them, the fastest one's seconds and profile
/// kept, the highest peak memory), then the errors at a common resolution and off its grid.
RunResult runOne(const BenchRun& r, const std::string& scene_path, const std::string& run_dir) {
  RunResult res = runProcess(r, scene_path, run_dir);
  if (!res.ok) return res;
  const std::string out = run_dir + "/out";
  if (r.repeats > 1) {
    const std::string stl = readFileBytes(out + "/object.stl");
    res.repeat_walls = {res.wall_s};
    for (int k = 1; k < r.repeats; ++k) {
      RunResult again = runProcess(r, scene_path, run_dir);
      if (!again.ok) return again;
      res.repeat_walls.push_back(again.wall_s);
      res.repeats_same_stl = res.repeats_same_stl && readFileBytes(out + "/object.stl") == stl;
      again.peak_mb = std::max(again.peak_mb, res.peak_mb);
      if (again.wall_s < res.wall_s) {
        again.repeat_walls = std::move(res.repeat_walls);
        again.repeats_same_stl = res.repeats_same_stl;
        res = std::move(again);
      } else {
        res.peak_mb = again.peak_mb;
      }
    }
  }
  res.rel_l2_common = commonRelL2(scene_path, out);
  if (r.scene == "default") res.rel_l2_off_grid = offGridRelL2(scene_path, run_dir, r.cells);
  return res;
}

std::string machineName() {
  std::ifstream in("/proc/cpuinfo");
  std::string line, model = "unknown CPU";
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) {
      model = line.substr(line.find(':') + 2);
      break;
    }
  const double mem =
      double(::sysconf(_SC_PHYS_PAGES)) * double(::sysconf(_SC_PAGE_SIZE)) / 1073741824.0;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%s, %u logical cores, %.0f GiB", model.c_str(),
                std::thread::hardware_concurrency(), mem);
  return buf;
}

/// Least-squares slope of log(y) against log(x).
double logLogSlope(const std::vector<double>& x, const std::vector<double>& y) {
  double sx = 0, sy = 0, sxx = 0, sxy = 0;
  const double n = double(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const double a = std::log(x[i]), b = std::log(y[i]);
    sx += a;
    sy += b;
    sxx += a * a;
    sxy += a * b;
  }
  const double d = n * sxx - sx * sx;
  return d > 0 ? (n * sxy - sx * sy) / d : NAN;
}

struct Throughput {
  double segments_per_s = 0, paths_per_s = 0, raw_rays_per_s = 0;
  double segments_per_path = 0;  ///< a count: what the rates are made of
  double vertical_per_path = 0;  ///< of those, answered by the plan grid (VerticalHits)
};

constexpr int kStartRuns = 5;

/// The fastest of kStartRuns runs of `caustica --help`: what every process pays before the
/// design's own clock starts, and, with its exit, the difference between a run's process
/// time and its design time.
double measureStart(const std::string& dir) {
  double best = INFINITY;
  for (int i = 0; i < kStartRuns; ++i) {
    struct rusage ru {};
    const auto t0 = std::chrono::steady_clock::now();
    const int status = runCaustica({"--help"}, dir + "/start_log.txt", ru);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (WIFEXITED(status) && WEXITSTATUS(status) == 0) best = std::min(best, s);
  }
  return std::isfinite(best) ? best : NAN;
}

/// The tracer on the fixture's faceted sheet beside raw rtcIntersect1 on the same mesh.
Throughput measureTracer() {
  const TracerFixture fx;
  Throughput t;
  double trace_s = 0, raw_s = 0;
  uint64_t segments = 0, vertical = 0, paths = 0, raw = 0;
  // One trace first, untimed: it builds the plan grid for vertical rays, as the fixture built
  // Embree's tree (neither is part of the rays' throughput).
  fx.tracer.trace(fx.receivers, fx.options);
  for (int rep = 0; rep < 3; ++rep) {
    auto t0 = std::chrono::steady_clock::now();
    const TraceResult tr = fx.tracer.trace(fx.receivers, fx.options);
    trace_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    // Every ray the tracer resolved: Embree's and the plan grid's (vertical ones).
    segments += tr.segments + tr.vertical_segments;
    vertical += tr.vertical_segments;
    paths += tr.paths;
    t0 = std::chrono::steady_clock::now();
    fx.rawRays();
    raw_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    raw += uint64_t(TracerFixture::kRawSide) * TracerFixture::kRawSide;
  }
  t.segments_per_s = segments / trace_s;
  t.paths_per_s = paths / trace_s;
  t.raw_rays_per_s = raw / raw_s;
  t.segments_per_path = double(segments) / double(paths);
  t.vertical_per_path = double(vertical) / double(paths);
  return t;
}

/// Every configuration the registry's solvers give: each solver, then its bench variant.
std::vector<std::string> benchConfigs() {
  std::vector<std::string> out;
  for (const SolverEntry& e : solverRegistry()) {
    out.push_back(e.name);
    if (!e.bench_variant.empty()) out.push_back(e.name + e.bench_variant);
  }
  return out;
}

std::string colourOf(const std::string& config) {
  static const char* palette[] = {"#1a73d9", "#1aa64d", "#bf2626", "#e6801a",
                                  "#7b3fb8", "#8c564b", "#e377c2", "#17becf"};
  const std::vector<std::string> configs = benchConfigs();
  const auto it = std::find(configs.begin(), configs.end(), config);
  return palette[size_t(it - configs.begin()) % 8];
}

/// `colour` lightened towards white (a solver's solve-time curve beside its design curve).
std::string lighter(const std::string& colour) {
  unsigned r = 0, g = 0, b = 0;
  std::sscanf(colour.c_str(), "#%02x%02x%02x", &r, &g, &b);
  char buf[8];
  std::snprintf(buf, sizeof buf, "#%02x%02x%02x", unsigned(r * 0.6 + 102), unsigned(g * 0.6 + 102),
                unsigned(b * 0.6 + 102));
  return buf;
}

std::string fmt(double v, int digits = 3) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*g", digits, v);
  return buf;
}

}  // namespace

namespace {

/// The run's configuration without its thread count: "lbfgs", "lbfgs+place+dark", ...
std::string solverConfig(const BenchRun& r) {
  const std::string c = r.optimize ? r.solver + findSolver(r.solver).bench_variant : r.solver;
  return r.dark_weight > 0 ? c + "+dark" : c;
}

}  // namespace

std::string BenchRun::config() const {
  if (threads <= 0) return solverConfig(*this);
  return solverConfig(*this) + " on " + std::to_string(threads) +
         (threads == 1 ? " thread" : " threads");
}

std::string BenchRun::id() const {
  return scene + "_" + solverConfig(*this) + (dark_weight > 0 ? fmt(dark_weight) : "") + "_" +
         std::to_string(cells) + "_r" + std::to_string(rays_per_cell) +
         (threads > 0 ? "_t" + std::to_string(threads) : "");
}

std::vector<BenchRun> benchSuite(const std::string& suite) {
  std::vector<BenchRun> runs;
  auto configs = [&](const std::string& scene, int cells, int rays) {
    for (const SolverEntry& e : solverRegistry()) {
      runs.push_back({scene, e.name, false, cells, rays});
      if (!e.bench_variant.empty()) runs.push_back({scene, e.name, true, cells, rays});
    }
  };
  if (suite == "smoke") {
    runs.push_back({"single", "joint-pmf", false, 16, 4});
    runs.push_back({"single", "lbfgs", false, 16, 4, 0, 0, 2});  // repeated: the fastest kept
    runs.push_back({"single", "lbfgs", false, 16, 4, 0, 1});
    runs.push_back({"default", "joint-pmf", true, 16, 4});
    runs.push_back({"default", "lbfgs", false, 24, 4});
    runs.push_back({"default", "lbfgs", true, 24, 4});
    return runs;
  }
  // Real light sources: the sun's disc (its example's own 48^2 grid, what the sun resolves)
  // and a lamp; a mirror and a disc outline. The lamp and the mirror are lbfgs only
  // (joint-pmf designs for a directional light through a refracting slab).
  auto lights = [&](int cells, int sun_cells) {
    configs("sun", sun_cells, 16);
    configs("disc", cells, 16);
    for (const char* scene : {"lamp", "mirror"}) {
      runs.push_back({scene, "lbfgs", false, cells, 16});
      runs.push_back({scene, "lbfgs", true, cells, 16});
    }
  };
  if (suite == "quick") {
    for (const std::string& s : kScenes) configs(s, 64, 16);
    lights(64, 48);
    // The dark areas' control against rel_l2, on the two-tone patterns (docs/solvers.md).
    for (const char* scene : {"text", "qr"}) runs.push_back({scene, "lbfgs", false, 64, 16, 8.0});
    // The scaling series; joint-pmf's 256^2 run (some 45 s) is left to the full suite.
    runs.push_back({"default", "joint-pmf", false, 128, 16});
    runs.push_back({"default", "lbfgs", false, 128, 16});
    runs.push_back({"default", "lbfgs", false, 256, 16});
    // The speed goals' runs: one pattern and four patterns at 256^2, four at 512^2, the
    // fastest of three processes each (BenchRun::repeats).
    runs.push_back({"single", "lbfgs", false, 256, 16, 0, 0, kSpeedRepeats});
    // The same on one thread: every step's own CPU time, the profile's steps that run beside
    // others (the facets trace, the exports) included.
    runs.push_back({"single", "lbfgs", false, 256, 16, 0, 1});
    runs.push_back({"four-bars", "lbfgs", false, 256, 16, 0, 0, kSpeedRepeats});
    runs.push_back({"four-bars", "lbfgs", false, 512, 16, 0, 0, kSpeedRepeats});
    return runs;
  }
  if (suite == "full") {
    for (int cells : {64, 128, 256})
      for (const std::string& s : kScenes) configs(s, cells, 16);
    lights(128, 48);
    runs.push_back({"default", "joint-pmf", false, 512, 16});
    runs.push_back({"default", "lbfgs", false, 512, 16});
    runs.push_back({"four-bars", "lbfgs", false, 512, 16});
    for (int rays : {4, 64}) {
      runs.push_back({"default", "joint-pmf", false, 128, rays});
      runs.push_back({"default", "lbfgs", false, 128, rays});
    }
    return runs;
  }
  throw InputError("--suite: '" + suite + "' is not allowed: smoke, quick or full");
}

namespace {

/// Every run of the suite, each a `caustica design` process; the bundled scenes written once.
std::vector<RunResult> runSuite(const std::vector<BenchRun>& runs, const std::string& dir,
                                std::ostream& log) {
  std::map<std::string, std::string> scene_dirs;
  std::vector<RunResult> results;
  for (size_t i = 0; i < runs.size(); ++i) {
    const BenchRun& r = runs[i];
    if (!scene_dirs.count(r.scene)) {
      const std::string sd = dir + "/scenes/" + r.scene;
      writeExample(r.scene, sd);
      scene_dirs[r.scene] = sd;
    }
    const std::string run_dir = dir + "/runs/" + r.id();
    const std::string scene_path = writeRunScene(r, scene_dirs[r.scene], run_dir);
    RunResult res = runOne(r, scene_path, run_dir);
    char line[256];
    if (res.ok)
      std::snprintf(line, sizeof line,
                    "[%2zu/%zu] %-40s %7.2f s  rel_l2 %.3f  ssim %.3f  eff %.3f  %6.0f MB\n", i + 1,
                    runs.size(), r.id().c_str(), res.total_s, res.rel_l2, res.ssim, res.efficiency,
                    res.peak_mb);
    else
      std::snprintf(line, sizeof line, "[%2zu/%zu] %-40s FAILED (%s)\n", i + 1, runs.size(),
                    r.id().c_str(), res.error.c_str());
    log << line << std::flush;
    results.push_back(std::move(res));
  }
  return results;
}

/// Every run on a set number of threads against the same run on every core: whether the two
/// wrote the same STL (RunResult::same_stl).
void compareThreadCounts(std::vector<RunResult>& results, const std::string& dir) {
  for (RunResult& r : results) {
    if (!r.ok || r.run.threads <= 0) continue;
    BenchRun all = r.run;
    all.threads = 0;
    for (const RunResult& o : results)
      if (o.ok && o.run.id() == all.id())
        r.same_stl = readFileBytes(dir + "/runs/" + r.run.id() + "/out/object.stl") ==
                     readFileBytes(dir + "/runs/" + all.id() + "/out/object.stl");
  }
}

/// bench.csv: one row per run, stage and pattern.
void writeCsv(const std::string& path, const std::vector<RunResult>& results) {
  std::ostringstream csv;
  csv << "run,scene,config,cells,rays_per_cell,ok,wall_s,total_s,peak_mb,stage,stage_s,"
         "stage_rays_per_cell,pattern,rel_l2,noise_floor,ssim,leak,efficiency\n";
  for (const RunResult& r : results) {
    const std::string head = r.run.id() + "," + r.run.scene + "," + r.run.config() + "," +
                             std::to_string(r.run.cells) + "," +
                             std::to_string(r.run.rays_per_cell) + "," + (r.ok ? "1" : "0") + "," +
                             fmt(r.wall_s, 6) + "," + fmt(r.total_s, 6) + "," + fmt(r.peak_mb, 6);
    if (!r.ok) {
      csv << head << ",,,,,,,,,\n";
      continue;
    }
    for (const json& s : r.metrics["stages"])
      for (const json& p : s["patterns"])
        csv << head << "," << s["name"].get<std::string>() << ","
            << fmt(s["seconds"].get<double>(), 6) << ","
            << (s.contains("rays_per_cell") ? std::to_string(s["rays_per_cell"].get<int>()) : "")
            << "," << p["name"].get<std::string>() << "," << fmt(p["rel_l2"].get<double>(), 6)
            << "," << (p["noise_floor"].is_number() ? fmt(p["noise_floor"].get<double>(), 6) : "")
            << "," << fmt(p["ssim"].get<double>(), 6) << "," << fmt(p["leak"].get<double>(), 6)
            << "," << fmt(p["efficiency"].get<double>(), 6) << "\n";
  }
  const std::string text = csv.str();
  writeFileAtomically(path, [&](std::ostream& o) { o << text; });
}

json runJson(const RunResult& r) {
  json rj = {{"id", r.run.id()},
             {"scene", r.run.scene},
             {"config", r.run.config()},
             {"cells", r.run.cells},
             {"rays_per_cell", r.run.rays_per_cell},
             {"ok", r.ok},
             {"wall_s", r.wall_s},
             {"peak_mb", r.peak_mb}};
  if (!r.ok) {
    rj["error"] = r.error;
    return rj;
  }
  rj["total_s"] = r.total_s;
  if (r.run.dark_weight > 0) rj["dark_weight"] = r.run.dark_weight;
  if (r.run.threads > 0) rj["threads"] = r.run.threads;
  if (r.repeat_walls.size() > 1) {
    rj["repeat_wall_s"] = r.repeat_walls;
    rj["repeats_same_stl"] = r.repeats_same_stl;
  }
  if (r.same_stl >= 0) rj["stl_same_as_all_cores"] = r.same_stl == 1;
  rj["solve_s"] = r.solve_s;
  rj["optimize_s"] = r.optimize_s;
  rj["mean_rel_l2"] = r.rel_l2;
  rj["mean_ssim"] = r.ssim;
  rj["mean_efficiency"] = r.efficiency;
  rj["mean_noise_floor"] = r.noise;
  rj["mean_leak"] = r.leak;
  rj["stl_rays_per_cell"] = r.rays_per_cell;
  rj["mean_rel_l2_at_64px"] = r.rel_l2_common;
  if (!std::isnan(r.rel_l2_off_grid)) rj["mean_rel_l2_off_grid"] = r.rel_l2_off_grid;
  rj["stages"] = r.metrics["stages"];
  return rj;
}

/// What the suite measured beyond the runs: scaling fits, the tracer, the Pareto front, and
/// the series the plots show.
struct Summary {
  json fits = json::object();
  std::vector<ChartSeries> scaling, error_vs_time;
  std::vector<std::string> pareto;
  Throughput tracer;
  double start_s = NAN;  ///< the program's start alone (measureStart)
};

/// Time against cells on the default scene, per solver, with the fitted exponents.
void fitScaling(const std::vector<RunResult>& results, Summary& sum) {
  for (const SolverEntry& e : solverRegistry()) {
    const std::string& cfg = e.name;
    ChartSeries s, solve;
    for (const RunResult& r : results)
      if (r.ok && r.run.scene == "default" && r.run.config() == cfg && r.run.rays_per_cell == 16) {
        s.x.push_back(double(r.run.cells) * r.run.cells);
        s.y.push_back(r.total_s);
        solve.x.push_back(double(r.run.cells) * r.run.cells);
        solve.y.push_back(r.solve_s);
      }
    if (s.x.size() < 2) continue;
    const double k = logLogSlope(s.x, s.y), ks = logLogSlope(solve.x, solve.y);
    sum.fits[cfg] = {{"design_exponent", k},
                     {"solve_exponent", ks},
                     {"cells", s.x},
                     {"design_s", s.y},
                     {"solve_s", solve.y}};
    s.label = cfg + ": design M^" + fmt(k, 2);
    s.colour = colourOf(cfg);
    solve.label = cfg + ": solve M^" + fmt(ks, 2);
    solve.colour = lighter(s.colour);
    solve.dashed = true;
    sum.scaling.push_back(s);
    sum.scaling.push_back(solve);
  }
}

/// Error against time, a point set per configuration; the Pareto front over every run.
void errorAgainstTime(const std::vector<RunResult>& results, Summary& sum) {
  std::vector<const RunResult*> ok;
  for (const RunResult& r : results)
    if (r.ok) ok.push_back(&r);
  std::sort(ok.begin(), ok.end(), [](auto* a, auto* b) { return a->total_s < b->total_s; });
  for (const std::string& cfg : benchConfigs()) {
    ChartSeries s;
    s.label = cfg;
    s.colour = colourOf(cfg);
    s.line = false;
    for (const RunResult* r : ok)
      if (r->run.config() == cfg) {
        s.x.push_back(r->total_s);
        s.y.push_back(r->rel_l2);
      }
    if (!s.x.empty()) sum.error_vs_time.push_back(s);
  }
  ChartSeries front;
  front.label = "Pareto front";
  front.filled = true;
  double best = 1e300;
  for (const RunResult* r : ok)
    if (r->rel_l2 < best) {
      best = r->rel_l2;
      front.x.push_back(r->total_s);
      front.y.push_back(r->rel_l2);
      sum.pareto.push_back(r->run.id());
    }
  sum.error_vs_time.push_back(front);
}

json benchJson(const BenchOptions& opts, const std::string& machine, double seconds,
               const std::vector<RunResult>& results, const Summary& sum) {
  json bj;
  bj["suite"] = opts.suite;
  bj["machine"] = machine;
  bj["seconds"] = seconds;
  bj["runs"] = json::array();
  for (const RunResult& r : results) bj["runs"].push_back(runJson(r));
  bj["scaling"] = sum.fits;
  const Throughput& tp = sum.tracer;
  bj["tracer"] = {{"segments_per_s", tp.segments_per_s},
                  {"paths_per_s", tp.paths_per_s},
                  {"raw_rtcIntersect1_rays_per_s", tp.raw_rays_per_s},
                  {"ratio", tp.segments_per_s / tp.raw_rays_per_s},
                  {"segments_per_path", tp.segments_per_path},
                  {"vertical_segments_per_path", tp.vertical_per_path}};
  bj["pareto_front"] = sum.pareto;
  if (std::isfinite(sum.start_s)) bj["program_start_s"] = sum.start_s;
  return bj;
}

const std::vector<std::string> kPlots = {"error_vs_time.svg", "scaling.svg", "tracer.svg"};

void writePlots(const std::string& dir, const std::string& suite, const Summary& sum) {
  ChartSpec ps;
  ps.title = "Error against time (" + suite + " suite, stl stage)";
  ps.x_label = "design seconds";
  ps.y_label = "mean rel_l2";
  ps.log_x = true;
  writeSvg(dir + "/error_vs_time.svg", lineChartSvg(ps, sum.error_vs_time));
  ChartSpec sc;
  sc.title = "Time against cells, default scene";
  sc.x_label = "cells M";
  sc.y_label = "seconds";
  sc.log_x = sc.log_y = true;
  writeSvg(dir + "/scaling.svg", lineChartSvg(sc, sum.scaling));
  const Throughput& tp = sum.tracer;
  ChartSpec tps;
  tps.title = "Tracer against raw Embree, 256 x 256 faceted sheet";
  tps.x_label = "million per second";
  tps.height = 240;
  tps.notes = {"ratio tracer segments / raw rays: " +
               fmt(tp.segments_per_s / tp.raw_rays_per_s, 3)};
  writeSvg(dir + "/tracer.svg",
           barChartSvg(tps, {{"tracer segments", tp.segments_per_s / 1e6, "#1a73d9"},
                             {"tracer paths", tp.paths_per_s / 1e6, "#66a6f2"},
                             {"raw rtcIntersect1", tp.raw_rays_per_s / 1e6, "#4d4d4d"}}));
}

void docRuns(std::ostream& md, const std::vector<RunResult>& results) {
  md << "## Runs\n\n`solve s` is the model stage: the solve (with the optimisation steps, where "
        "run) and the facet heights; `design s` is the design's own clock (metrics.json's "
        "`seconds_total`), `process s` the whole `caustica design` process (the program's "
        "start and exit too).\n\n| scene | solver | cells | rays/cell | design s | process s | "
        "solve s | rel_l2 | noise floor | ssim | leak | efficiency | stl rays/cell | peak MB |\n"
     << "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n";
  for (const RunResult& r : results) {
    md << "| " << r.run.scene << " | " << r.run.config() << " | " << r.run.cells << "² | "
       << r.run.rays_per_cell << " | ";
    if (!r.ok) {
      md << "failed: " << r.error << " | | | | | | | | | |\n";
      continue;
    }
    md << fmt(r.total_s) << " | " << fmt(r.wall_s) << " | " << fmt(r.solve_s) << " | "
       << fmt(r.rel_l2) << " | " << fmt(r.noise, 2) << " | " << fmt(r.ssim) << " | "
       << fmt(100 * r.leak, 3) << "% | " << fmt(r.efficiency) << " | " << r.rays_per_cell << " | "
       << fmt(r.peak_mb, 4) << " |\n";
  }
  bool repeated = false;
  for (const RunResult& r : results) {
    if (!r.ok || r.repeat_walls.size() < 2) continue;
    if (!repeated)
      md << "\nThe repeated runs (the speed goals', in the quick suite) are each the fastest of "
         << r.repeat_walls.size()
         << " processes (their `design s`, `process s`, `solve s` and profile; the peak memory "
            "the highest): a process on this shared machine can read much slower than the next "
            "one. Every process's seconds, in order:\n\n";
    repeated = true;
    md << "- " << r.run.scene << " " << r.run.config() << " " << r.run.cells << "²:";
    for (size_t i = 0; i < r.repeat_walls.size(); ++i)
      md << (i ? ", " : " ") << fmt(r.repeat_walls[i]) << " s";
    md << (r.repeats_same_stl ? "; the same STL every time" : "; NOT the same STL every time")
       << "\n";
  }
  // lbfgs against joint-pmf + both steps, scene by scene at the same grid.
  md << "\n## lbfgs against joint-pmf with both optimisation steps\n\n`lbfgs+place` also moves "
        "the receivers (`solver.placement`), as joint-pmf's step 1 does.\n\n"
     << "| scene | cells | solver | rel_l2 / joint-pmf+opt's | time / joint-pmf+opt's |\n"
        "| --- | --- | --- | --- | --- |\n";
  for (const std::string cfg : {"lbfgs", "lbfgs+place"})
    for (const RunResult& a : results)
      for (const RunResult& b : results)
        if (a.ok && b.ok && a.run.config() == cfg && b.run.config() == "joint-pmf+opt" &&
            a.run.scene == b.run.scene && a.run.cells == b.run.cells &&
            a.run.rays_per_cell == b.run.rays_per_cell)
          md << "| " << a.run.scene << " | " << a.run.cells << "² | " << cfg << " | "
             << fmt(a.rel_l2 / b.rel_l2) << " | " << fmt(a.total_s / b.total_s) << " |\n";
}

/// Each run with solver.dark_weight beside the same scene's plain lbfgs run: what the weight
/// on dark pixels buys in leak and costs in rel_l2.
void docDark(std::ostream& md, const std::vector<RunResult>& results) {
  md << "\n## Dark areas: `solver.dark_weight`\n\nEvery dark pixel (under 2% of its target's "
        "maximum) weighed 1 + dark_weight times in the lbfgs loss, beside the same scene "
        "without it; means over the patterns, stl stage, converged.\n\n"
     << "| scene | cells | dark_weight | rel_l2 | ssim | leak | design s |\n"
        "| --- | --- | --- | --- | --- | --- | --- |\n";
  for (const RunResult& d : results) {
    if (!d.ok || !(d.run.dark_weight > 0)) continue;
    for (const RunResult& p : results)
      if (p.ok && p.run.config() == d.run.solver && p.run.scene == d.run.scene &&
          p.run.cells == d.run.cells && p.run.rays_per_cell == d.run.rays_per_cell)
        for (const RunResult* r : {&p, &d})
          md << "| " << r->run.scene << " | " << r->run.cells << "² | " << fmt(r->run.dark_weight)
             << " | " << fmt(r->rel_l2) << " | " << fmt(r->ssim) << " | " << fmt(100 * r->leak, 3)
             << "% | " << fmt(r->total_s) << " |\n";
  }
}

/// The resolution sweep: the default scene's runs of each solver by cells, compared at one
/// resolution as well as at their own.
void docSweep(std::ostream& md, const std::vector<RunResult>& results) {
  md << "\n## Resolution sweep\n\nThe default scene at every grid the suite runs, the STL "
        "stage's mean rel_l2 at its own resolution (one pixel per cell) and at a common "
     << kCommonPixels
     << " px (the render and the pattern's own image both area-resampled): a finer grid "
        "must not look worse at the common resolution. `off its grid`: the STL traced again "
        "(converged) onto receivers "
     << kOffGrid
     << " times finer than its own, where a design that only its own pixel grid reads as "
        "the image shows the lattice of its cells (docs/solvers.md).\n\n| solver | cells | "
        "rel_l2 | rel_l2 at "
     << kCommonPixels
     << " px | rel_l2 off its grid | ssim | leak |\n| --- | --- | --- | --- | --- | --- | --- "
        "|\n";
  for (const std::string& cfg : benchConfigs()) {
    std::vector<const RunResult*> v;
    for (const RunResult& r : results)
      if (r.ok && r.run.scene == "default" && r.run.config() == cfg && r.run.rays_per_cell == 16)
        v.push_back(&r);
    std::sort(v.begin(), v.end(), [](auto* a, auto* b) { return a->run.cells < b->run.cells; });
    for (const RunResult* r : v)
      md << "| " << cfg << " | " << r->run.cells << "² | " << fmt(r->rel_l2) << " | "
         << fmt(r->rel_l2_common) << " | " << fmt(r->rel_l2_off_grid) << " | " << fmt(r->ssim)
         << " | " << fmt(100 * r->leak, 3) << "% |\n";
  }
}

/// Where the time of the largest runs goes: metrics.json's profile, step by step.
void docProfile(std::ostream& md, const std::vector<RunResult>& results, double start_s) {
  std::vector<const RunResult*> big;
  for (const RunResult& r : results)
    if (r.ok && r.run.cells >= 256 && r.metrics.contains("profile")) big.push_back(&r);
  if (big.empty()) return;
  std::vector<std::string> steps;  // every step named, in the order first run
  for (const RunResult* r : big)
    for (const json& p : r->metrics["profile"]) {
      const std::string s = p["step"].get<std::string>();
      if (std::find(steps.begin(), steps.end(), s) == steps.end()) steps.push_back(s);
    }
  md << "\n## Profile\n\nEvery run of 256² cells or more, step by step (`profile` in its "
        "metrics.json): seconds and share of the whole design; `other` is what no step "
        "covers. On every core the facets trace runs beside the solid's build and the exports "
        "beside the closed trace, so their rows hold only the time they added; a run `on 1 "
        "thread` has every step one after the other, each its own CPU time: the share of the "
        "work each step is.\n\n| step |";
  for (const RunResult* r : big)
    md << " " << r->run.scene << " " << r->run.config() << " " << r->run.cells << "² |";
  md << "\n| --- |";
  for (size_t i = 0; i < big.size(); ++i) md << " --- |";
  md << "\n";
  auto cell = [](double s, double total) {
    return fmt(s) + " s (" + fmt(100 * s / total, 2) + "%)";
  };
  for (const std::string& step : steps) {
    md << "| " << step << " |";
    for (const RunResult* r : big) {
      double s = 0;
      for (const json& p : r->metrics["profile"])
        if (p["step"] == step) s += p["seconds"].get<double>();
      md << " " << cell(s, r->total_s) << " |";
    }
    md << "\n";
  }
  md << "| other |";
  for (const RunResult* r : big) {
    double covered = 0;
    for (const json& p : r->metrics["profile"]) covered += p["seconds"].get<double>();
    md << " " << cell(std::max(0.0, r->total_s - covered), r->total_s) << " |";
  }
  md << "\n| **design** |";
  for (const RunResult* r : big) md << " " << fmt(r->total_s) << " s |";
  md << "\n| the program's start and exit (outside the design's clock) |";
  for (const RunResult* r : big) md << " " << fmt(std::max(0.0, r->wall_s - r->total_s)) << " s |";
  md << "\n| **process** |";
  for (const RunResult* r : big) md << " " << fmt(r->wall_s) << " s |";
  md << "\n";
  for (const RunResult* r : big) {
    if (r->same_stl < 0) continue;
    BenchRun all = r->run;
    all.threads = 0;
    for (const RunResult* o : big)
      if (o->run.id() == all.id())
        md << "\n"
           << r->run.scene << " " << r->run.config() << " " << r->run.cells << "²: its STL is "
           << (r->same_stl == 1 ? "byte for byte the same as" : "NOT the same as")
           << " the run's on every core; its steps took " << fmt(r->total_s)
           << " s one after the other, " << fmt(r->total_s / o->total_s)
           << " times the design's time on every core.\n";
  }
  md << "\nThe program's start alone (`caustica --help`, the fastest of " << kStartRuns
     << " runs): " << fmt(start_s)
     << " s: the dynamic loader binding the program's 37 shared libraries (OpenImageIO's 261 "
        "load on a thread of their own, beside the solve: docs/architecture.md).\n";
}

void docMeasures(std::ostream& md, const Summary& sum) {
  md << "\n## Scaling\n\nLeast-squares slopes of log(seconds) against log(cells) on the default "
        "scene:\n\n| solver | design exponent | solve exponent |\n| --- | --- | --- |\n";
  for (auto& [cfg, f] : sum.fits.items())
    md << "| " << cfg << " | " << fmt(f["design_exponent"].get<double>()) << " | "
       << fmt(f["solve_exponent"].get<double>()) << " |\n";
  const Throughput& tp = sum.tracer;
  md << "\n![scaling](bench/scaling.svg)\n\n## Error against time\n\nEvery run of the suite; the "
        "Pareto front (no run both faster and more accurate) is marked.\n\n"
        "![error against time](bench/error_vs_time.svg)\n\n"
     << "## Tracer throughput\n\nA 256 x 256-cell faceted sheet (random tilts up to 0.3), 4 rays "
        "per cell from inside the glass, against raw `rtcIntersect1` rays straight up through the "
        "same mesh: tracer "
     << fmt(tp.segments_per_s / 1e6) << " M segments/s (Embree's and, for "
     << fmt(tp.vertical_per_path) << " of its " << fmt(tp.segments_per_path)
     << " segments a path, the plan grid's; " << fmt(tp.paths_per_s / 1e6)
     << " M paths/s), raw Embree " << fmt(tp.raw_rays_per_s / 1e6) << " M rays/s, ratio "
     << fmt(tp.segments_per_s / tp.raw_rays_per_s) << ".\n\n![tracer](bench/tracer.svg)\n\n"
     << "## Kernels (Google Benchmark)\n\n`build/bin/bench_tracer` (tracer against raw Embree) and "
        "`build/bin/bench_kernels` (fast model, joint pmf, lbfgs loss and gradient, wall "
        "construction, CGAL check, the polygon-mesh precondition by sorted arrays against CGAL's "
        "test) measure the hot kernels alone; run them with `--benchmark_min_time=2`.\n";
}

/// The markdown summary (docs/benchmarks.md), with the plots copied beside it.
void writeDoc(const BenchOptions& opts, const std::string& machine, double seconds,
              const std::vector<RunResult>& results, const Summary& sum, std::ostream& log) {
  const fs::path doc(opts.doc);
  const fs::path img_dir = doc.parent_path() / "bench";
  ensureDirectory(img_dir.string());
  for (const std::string& name : kPlots)
    fs::copy_file(opts.out_dir + "/" + name, img_dir / name, fs::copy_options::overwrite_existing);
  std::time_t now = std::time(nullptr);
  char date[32];
  std::strftime(date, sizeof date, "%Y-%m-%d", std::gmtime(&now));
  std::ostringstream md;
  md << "# Benchmarks\n\nGenerated by `build/bin/caustica bench --suite " << opts.suite << " --doc "
     << opts.doc << "` on " << date << ", on " << machine
     << " (Release build). The suite is defined in `apps/bench/bench.cpp`; every run is a "
        "separate `caustica design` process on a bundled scene (`caustica example NAME`) with "
        "the run's cell grid, rays per cell and solver; `joint-pmf+opt` is the seed's joint pmf "
        "with both optimisation steps, `lbfgs+place` lbfgs moving the receivers too. Errors are "
        "the means over the patterns at the `stl` stage (the written STL, re-traced with Embree), "
        "converged: the design raises the rays per cell from the run's `rays/cell` (as many as "
        "the measured noise asks for, `stl rays/cell` is where it stopped) until every pattern's "
        "noise floor (two independent halves of the rays compared) is at most 0.2 of its rel_l2 "
        "(the light that leaves through one front triangle and meets nothing else is computed "
        "exactly where the light allows, and only the rest traced: docs/metrics.md); `leak` is "
        "the share of the light landing where the target is dark. "
        "Seconds are the whole design (solve, mesh, CGAL check, traces, exports, report). The "
        "suite took "
     << fmt(seconds, 4) << " s.\n\n";
  docRuns(md, results);
  docDark(md, results);
  docSweep(md, results);
  docProfile(md, results, sum.start_s);
  docMeasures(md, sum);
  const std::string text = md.str();
  writeFileAtomically(opts.doc, [&](std::ostream& o) { o << text; });
  log << "bench: wrote " << opts.doc << " and " << img_dir.string() << "/*.svg\n";
}

}  // namespace

int runBench(const BenchOptions& opts, std::ostream& log) {
  const std::vector<BenchRun> runs = benchSuite(opts.suite);
  const std::string& dir = opts.out_dir;
  ensureDirectory(dir);
  const std::string machine = machineName();
  log << "bench: suite " << opts.suite << ", " << runs.size() << " runs, on " << machine << "\n";
  const auto t_start = std::chrono::steady_clock::now();
  std::vector<RunResult> results = runSuite(runs, dir, log);
  compareThreadCounts(results, dir);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t_start).count();
  Summary sum;
  sum.tracer = measureTracer();
  sum.start_s = measureStart(dir);
  fitScaling(results, sum);
  errorAgainstTime(results, sum);
  writeCsv(dir + "/bench.csv", results);
  writeJson(dir + "/bench.json", benchJson(opts, machine, seconds, results, sum));
  writePlots(dir, opts.suite, sum);
  int failed = 0;
  for (const RunResult& r : results) failed += !r.ok;
  log << "bench: " << results.size() - failed << " of " << results.size() << " runs ok in "
      << fmt(seconds, 4) << " s; wrote " << dir
      << "/bench.csv, bench.json, error_vs_time.svg, scaling.svg, tracer.svg\n";
  if (!opts.doc.empty()) writeDoc(opts, machine, seconds, results, sum, log);
  return failed;
}

}  // namespace caustica
