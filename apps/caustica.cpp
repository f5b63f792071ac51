// caustica: the command line. Parses arguments, calls the library, prints; no algorithm here.
// Exit codes: 0 success, 1 internal error, 2 bad input, 3 I/O failure.
#include <tbb/global_control.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>

#include "bench/bench.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "examples/examples.h"
#include "geometry/validate.h"
#include "meshio/mesh_io.h"
#include "pipeline/jobs.h"

namespace {

constexpr int kExitInternal = 1, kExitInput = 2, kExitIo = 3;

int run(int argc, char** argv) {
  CLI::App app{"caustica: designs transparent caustic objects that throw chosen images"};
  app.require_subcommand(1);
  int threads = 0;
  app.add_option("--threads", threads, "worker threads (0: all cores)")->check(CLI::Range(0, 1024));

  caustica::DesignOptions design;
  uint64_t seed = 0;
  std::string mode;
  auto* cmd_design =
      app.add_subcommand("design", "solve, build, validate and export a caustic object");
  cmd_design->add_option("scene", design.scene, "scene file (JSON); default: the bundled scene");
  cmd_design->add_option("-o,--out", design.out_dir,
                         "output folder (default out/default or out/<scene>)");
  std::string solver;
  auto* solver_opt =
      cmd_design
          ->add_option("--solver", solver,
                       "lbfgs (default) or joint-pmf (the seed's); overrides solver.name")
          ->check(CLI::IsMember({"joint-pmf", "lbfgs"}));
  auto* seed_opt = cmd_design->add_option("--seed", seed, "solver seed (overrides solver.seed)");
  auto* mode_opt =
      cmd_design->add_option("--mode", mode, "joint-pmf: sample (seeded) or mode (argmax)")
          ->check(CLI::IsMember({"sample", "mode"}));
  std::string optimize;
  auto* optimize_opt =
      cmd_design
          ->add_option("--optimize", optimize,
                       "the seed's two-step optimisation: none, placement, shape or both "
                       "(overrides optimize.*.enabled)")
          ->check(CLI::IsMember({"none", "placement", "shape", "both"}));
  cmd_design->add_flag("--compare-heights", design.compare_heights,
                       "compare both facet-height modes above 128 x 128 cells too (a second solid, "
                       "check and trace)");
  cmd_design->add_flag("--ascii", design.ascii_stl, "write ASCII STL instead of binary");
  cmd_design->add_flag("--smooth", design.smooth,
                       "also build the smoothed stage (OpenSubdiv) under the fidelity tolerance");
  cmd_design->add_option("--threads", threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));

  caustica::TraceJobOptions trace;
  auto* cmd_trace =
      app.add_subcommand("trace", "trace light through a mesh onto the scene's receivers");
  cmd_trace->add_option("mesh", trace.mesh, "mesh file (STL, OBJ, PLY)")->required();
  cmd_trace->add_option("--scene", trace.scene, "scene file (JSON)")->required();
  cmd_trace->add_option("-o,--out", trace.out_dir, "output folder")->default_val("out/trace");
  cmd_trace->add_option("--threads", threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));

  caustica::BenchOptions bench;
  auto* cmd_bench = app.add_subcommand(
      "bench", "run the benchmark suite: speed against error, scaling, tracer throughput");
  cmd_bench->add_option("--suite", bench.suite, "smoke (seconds), quick (minutes) or full")
      ->check(CLI::IsMember({"smoke", "quick", "full"}));
  cmd_bench->add_option("-o,--out", bench.out_dir, "output folder")->default_val("out/bench");
  cmd_bench->add_option("--doc", bench.doc,
                        "also write this markdown summary (docs/benchmarks.md)");

  std::string example_name, example_dir;
  auto* cmd_example = app.add_subcommand("example", "write a bundled scene and its images");
  cmd_example->add_option("name", example_name, "scene name")->required();
  cmd_example->add_option("-o,--out", example_dir, "output folder")->required();

  caustica::ReportJobOptions report;
  auto* cmd_report =
      app.add_subcommand("report", "mesh quality report: validity, fabrication, fidelity");
  cmd_report->add_option("mesh", report.mesh, "mesh file (STL, OBJ, PLY, OFF)")->required();
  cmd_report->add_option("--scene", report.scene,
                         "scene file: also trace and measure the patterns");
  cmd_report->add_option("-o,--out", report.out_dir, "output folder")->default_val("out/report");
  cmd_report
      ->add_option("--tool-radius", report.tool_radius_mm,
                   "ball-end tool radius for the milling check, mm")
      ->check(CLI::Range(0.001, 1000.0));
  cmd_report->add_option("--threads", threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  cmd_design
      ->add_option("--tool-radius", design.tool_radius_mm,
                   "ball-end tool radius for the report's milling check, mm")
      ->check(CLI::Range(0.001, 1000.0));

  std::string check_path;
  auto* cmd_check =
      app.add_subcommand("check", "check a mesh with CGAL: closed, manifold, outward, ...");
  cmd_check->add_option("mesh", check_path, "mesh file (STL, OBJ, PLY)")->required();

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitInput;
  }

  std::unique_ptr<tbb::global_control> limit;
  if (threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  threads);

  if (*cmd_design) {
    design.progress = ::isatty(STDOUT_FILENO);
    if (*seed_opt) design.seed = seed;
    if (*mode_opt) design.mode = mode;
    if (*optimize_opt) design.optimize = optimize;
    if (*solver_opt) design.solver = solver;
    caustica::runDesign(design, std::cout);
  } else if (*cmd_trace) {
    trace.progress = ::isatty(STDOUT_FILENO);
    caustica::runTraceJob(trace, std::cout);
    std::cout << "wrote " << trace.out_dir << "/metrics.json\n";
  } else if (*cmd_report) {
    caustica::runReportJob(report, std::cout);
  } else if (*cmd_bench) {
    return caustica::runBench(bench, std::cout) == 0 ? 0 : 1;
  } else if (*cmd_example) {
    std::cout << caustica::writeExample(example_name, example_dir) << '\n';
  } else if (*cmd_check) {
    const caustica::MeshCheck c = caustica::checkMesh(caustica::readMesh(check_path));
    std::cout << check_path << ": " << c.vertices << " vertices, " << c.triangles << " triangles\n"
              << "  polygon mesh " << c.polygon_mesh << ", closed " << c.closed << " ("
              << c.border_edges << " border edges), non-manifold vertices "
              << c.non_manifold_vertices << "\n"
              << "  outward " << c.outward << ", self-intersections " << c.self_intersections
              << ", degenerate faces " << c.degenerate_faces << ", components " << c.components
              << "\n"
              << "  volume " << c.volume_mm3 << " mm^3, area " << c.area_mm2 << " mm^2\n"
              << (c.validSolid() ? "  valid solid\n"
                                 : "  NOT a valid solid: " + c.problem() + "\n");
    return c.validSolid() ? 0 : kExitInput;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  caustica::installInterruptHandlers();
  try {
    return run(argc, argv);
  } catch (const caustica::InputError& e) {
    std::cerr << "error: " << e.what() << '\n';
    return kExitInput;
  } catch (const caustica::IoError& e) {
    std::cerr << "error: " << e.what() << '\n';
    return kExitIo;
  } catch (const std::bad_alloc&) {
    std::cerr << "error: out of memory\n";
    return kExitInternal;
  } catch (const std::exception& e) {
    std::cerr << "internal error: " << e.what() << '\n';
    return kExitInternal;
  }
}
