// `caustica bench`: the documented suite of bundled scenes run over solvers, cell grids and
// rays per cell, each run a separate `caustica design` process (so its peak memory is its own);
// writes bench.csv, bench.json, PNG plots and, on request, docs/benchmarks.md.
#pragma once

#include <ostream>
#include <string>
#include <vector>

namespace caustica {

struct BenchOptions {
  std::string suite = "quick";  ///< "smoke" (seconds, for CI), "quick" (minutes) or "full"
  std::string out_dir = "out/bench";
  std::string doc;  ///< when set, also writes this markdown summary (docs/benchmarks.md)
};

/// One run of the suite, as the bench plans it.
struct BenchRun {
  std::string scene;   ///< a bundled example name
  std::string solver;  ///< joint-pmf or lbfgs
  bool optimize =
      false;       ///< the solver's bench variant (its registry entry: joint-pmf+opt, lbfgs+place)
  int cells = 64;  ///< per side
  int rays_per_cell = 16;
  double dark_weight = 0;  ///< lbfgs's solver.dark_weight where above 0 (config "lbfgs+dark")
  /// Worker threads (`caustica --threads`); 0: every core. A run on one thread gives each
  /// step's own CPU time, the steps that run beside others included, and its STL is compared
  /// with the same run's on every core (the same bits whatever the thread count).
  int threads = 0;
  /// Processes run (the speed goals' runs: several); the fastest one's seconds are the run's.
  /// On a shared machine one process can read 30% slow; the errors are the same every time
  /// (one scene, one seed), and so is the STL, which the bench checks.
  int repeats = 1;
  std::string id() const;
  /// "joint-pmf", "joint-pmf+opt", "lbfgs" or "lbfgs+place" (with "+dark", and " on 1 thread"
  /// for a run with threads set).
  std::string config() const;
};

/// The runs of a suite, in order. Throws InputError for an unknown suite.
std::vector<BenchRun> benchSuite(const std::string& suite);

/// Runs the suite; returns the number of runs that failed (their rows say why).
int runBench(const BenchOptions& opts, std::ostream& log);

}  // namespace caustica
