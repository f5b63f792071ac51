// caustica: the command line. Parses arguments, calls the library, prints; no algorithm here.
// Exit codes: 0 success, 1 internal error, 2 bad input, 3 I/O failure.
#include <tbb/global_control.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>

#include "bench.h"
#include "core/allocator.h"
#include "core/error.h"
#include "core/interrupt.h"
#include "examples/examples.h"
#include "geometry/validate.h"
#include "meshio/mesh_io.h"
#include "pipeline/jobs.h"
#include "solver/registry.h"

namespace {

constexpr int kExitInternal = 1, kExitInput = 2, kExitIo = 3;

/// Every subcommand's options, filled by CLI11.
struct Commands {
  int threads = 0;
  caustica::DesignOptions design;
  uint64_t seed = 0;
  std::string mode, solver, optimize;
  CLI::App *design_cmd = nullptr, *trace_cmd = nullptr, *bench_cmd = nullptr,
           *example_cmd = nullptr, *report_cmd = nullptr, *check_cmd = nullptr;
  CLI::Option *seed_opt = nullptr, *mode_opt = nullptr, *solver_opt = nullptr,
              *optimize_opt = nullptr;
  caustica::TraceJobOptions trace;
  caustica::BenchOptions bench;
  std::string example_name, example_dir;
  caustica::ReportJobOptions report;
  std::string check_path;
};

void addThreads(CLI::App* cmd, Commands& c) {
  cmd->add_option("--threads", c.threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
}

void addDesign(CLI::App& app, Commands& c) {
  CLI::App* cmd =
      app.add_subcommand("design", "solve, build, validate and export a caustic object");
  c.design_cmd = cmd;
  caustica::DesignOptions& d = c.design;
  cmd->add_option("scene", d.scene, "scene file (JSON); default: the bundled scene");
  cmd->add_option("-o,--out", d.out_dir, "output folder (default out/default or out/<scene>)");
  std::vector<std::string> names;
  std::string help = "overrides solver.name:";
  for (const caustica::SolverEntry& e : caustica::solverRegistry()) {
    names.push_back(e.name);
    help += "\n  " + e.name + ": " + e.summary;
  }
  c.solver_opt = cmd->add_option("--solver", c.solver, help)->check(CLI::IsMember(names));
  c.seed_opt = cmd->add_option("--seed", c.seed, "solver seed (overrides solver.seed)");
  c.mode_opt = cmd->add_option(
      "--mode", c.mode, "joint-pmf: sample (seeded) or mode (argmax); overrides solver.mode");
  c.optimize_opt = cmd->add_option("--optimize", c.optimize,
                                   "the seed's two-step optimisation: none, placement, shape or "
                                   "both (overrides optimize.*.enabled)");
  cmd->add_flag("--compare-heights", d.compare_heights,
                "compare both facet-height modes above 128 x 128 cells too (a second solid, "
                "check and trace)");
  cmd->add_flag("--ascii", d.ascii_stl, "write ASCII STL instead of binary");
  cmd->add_option("--step", d.step,
                  "object.step (OpenCASCADE, faceted B-rep): auto (up to 128 x 128 cells), on "
                  "or off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  cmd->add_option("--milling", d.milling,
                  "the milling study (ball-end tools traced, object_milled.stl): auto (up to 64 "
                  "x 64 cells), on or off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  cmd->add_option("--form-study", d.form_study,
                  "the form-error study (facets tilted at random, traced): auto (up to 64 x 64 "
                  "cells), on or off")
      ->check(CLI::IsMember({"auto", "on", "off"}));
  cmd->add_flag("--smooth", d.smooth,
                "also build the smoothed stage (OpenSubdiv) under the fidelity tolerance");
  cmd->add_option("--tool-radius", d.tool_radius_mm,
                  "ball-end tool radius for the report's milling check, mm")
      ->check(CLI::Range(0.001, 1000.0));
  addThreads(cmd, c);
}

void addOthers(CLI::App& app, Commands& c) {
  c.trace_cmd =
      app.add_subcommand("trace", "trace light through a mesh onto the scene's receivers");
  c.trace_cmd->add_option("mesh", c.trace.mesh, "mesh file (STL, OBJ, PLY)")->required();
  c.trace_cmd->add_option("--scene", c.trace.scene, "scene file (JSON)")->required();
  c.trace_cmd->add_option("-o,--out", c.trace.out_dir, "output folder")->default_val("out/trace");
  c.trace_cmd
      ->add_option("--direct", c.trace.direct,
                   "the direct light: exact (each front triangle's beam by exact area coverage; "
                   "for a heightfield front), traced (by the rays), or auto (exact when vertical "
                   "probes find a heightfield)")
      ->check(CLI::IsMember({"auto", "exact", "traced"}))
      ->default_val("auto");
  addThreads(c.trace_cmd, c);

  c.bench_cmd = app.add_subcommand(
      "bench", "run the benchmark suite: speed against error, scaling, tracer throughput");
  c.bench_cmd->add_option("--suite", c.bench.suite, "smoke (seconds), quick (minutes) or full")
      ->check(CLI::IsMember({"smoke", "quick", "full"}));
  c.bench_cmd->add_option("-o,--out", c.bench.out_dir, "output folder")->default_val("out/bench");
  c.bench_cmd->add_option("--doc", c.bench.doc,
                          "also write this markdown summary (docs/benchmarks.md)");

  c.example_cmd = app.add_subcommand("example", "write a bundled scene and its images");
  std::string names;
  for (const std::string& n : caustica::exampleNames()) names += (names.empty() ? "" : ", ") + n;
  c.example_cmd->add_option("name", c.example_name, "scene name: " + names)->required();
  c.example_cmd->add_option("-o,--out", c.example_dir, "output folder")->required();

  c.report_cmd =
      app.add_subcommand("report", "mesh quality report: validity, fabrication, fidelity");
  c.report_cmd->add_option("mesh", c.report.mesh, "mesh file (STL, OBJ, PLY, OFF)")->required();
  c.report_cmd->add_option("--scene", c.report.scene,
                           "scene file: also trace and measure the patterns");
  c.report_cmd->add_option("-o,--out", c.report.out_dir, "output folder")
      ->default_val("out/report");
  c.report_cmd
      ->add_option("--tool-radius", c.report.tool_radius_mm,
                   "ball-end tool radius for the milling check, mm")
      ->check(CLI::Range(0.001, 1000.0));
  addThreads(c.report_cmd, c);

  c.check_cmd =
      app.add_subcommand("check", "check a mesh with CGAL: closed, manifold, outward, ...");
  c.check_cmd->add_option("mesh", c.check_path, "mesh file (STL, OBJ, PLY)")->required();
}

int checkCommand(const std::string& path) {
  const caustica::MeshCheck c = caustica::checkMesh(caustica::readMesh(path));
  std::cout << path << ": " << c.vertices << " vertices, " << c.triangles << " triangles\n"
            << "  polygon mesh " << c.polygon_mesh << ", closed " << c.closed << " ("
            << c.border_edges << " border edges), non-manifold vertices " << c.non_manifold_vertices
            << "\n"
            << "  outward " << c.outward << ", self-intersections " << c.self_intersections
            << ", degenerate faces " << c.degenerate_faces << ", components " << c.components
            << "\n"
            << "  volume " << c.volume_mm3 << " mm^3, area " << c.area_mm2 << " mm^2\n"
            << (c.validSolid() ? "  valid solid\n" : "  NOT a valid solid: " + c.problem() + "\n");
  return c.validSolid() ? 0 : kExitInput;
}

int dispatch(Commands& c) {
  if (*c.design_cmd) {
    caustica::DesignOptions& d = c.design;
    d.progress = ::isatty(STDOUT_FILENO);
    if (*c.seed_opt) d.seed = c.seed;
    if (*c.mode_opt) d.solver_settings.push_back({"mode", c.mode});
    if (*c.optimize_opt) d.optimize = c.optimize;
    if (*c.solver_opt) d.solver = c.solver;
    caustica::runDesign(d, std::cout);
  } else if (*c.trace_cmd) {
    c.trace.progress = ::isatty(STDOUT_FILENO);
    caustica::runTraceJob(c.trace, std::cout);
    std::cout << "wrote " << c.trace.out_dir << "/metrics.json\n";
  } else if (*c.report_cmd) {
    caustica::runReportJob(c.report, std::cout);
  } else if (*c.bench_cmd) {
    return caustica::runBench(c.bench, std::cout) == 0 ? 0 : 1;
  } else if (*c.example_cmd) {
    std::cout << caustica::writeExample(c.example_name, c.example_dir) << '\n';
  } else if (*c.check_cmd) {
    return checkCommand(c.check_path);
  }
  return 0;
}

int run(int argc, char** argv) {
  CLI::App app{"caustica: designs transparent caustic objects that throw chosen images"};
  app.require_subcommand(1);
  Commands c;
  app.add_option("--threads", c.threads, "worker threads (0: all cores)")
      ->check(CLI::Range(0, 1024));
  addDesign(app, c);
  addOthers(app, c);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitInput;
  }
  std::unique_ptr<tbb::global_control> limit;
  if (c.threads > 0)
    limit = std::make_unique<tbb::global_control>(tbb::global_control::max_allowed_parallelism,
                                                  c.threads);
  return dispatch(c);
}

}  // namespace

int main(int argc, char** argv) {
  caustica::installInterruptHandlers();
  caustica::keepFreedMemory();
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
