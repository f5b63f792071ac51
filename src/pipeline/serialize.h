// Every JSON file caustica writes about a run (metrics.json, report.json, the trace job's
// metrics) is made here from the typed records, and nowhere else: the one header that names
// JSON. The scene file's own reader and writer live in scene/scene.cpp.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "pipeline/record.h"
#include "report/precision.h"
#include "report/report.h"
#include "solver/seed_optimization.h"

namespace caustica {

nlohmann::json toJson(const MeshCheck& check);
nlohmann::json toJson(const StageResult& stage, const std::vector<Target>& targets);
nlohmann::json toJson(const OptimizationReport& report);
nlohmann::json toJson(const SmoothingReport& report, const std::vector<Target>& targets);
nlohmann::json toJson(const FabricationReport& report);
nlohmann::json toJson(const PrecisionReport& report);
nlohmann::json toJson(const PatternPair& pair, const Scene& scene);

/// metrics.json of a design.
nlohmann::json metricsJson(const DesignRecord& record);

/// What a report is about: the mesh, and optionally its traced stages and the design's steps.
struct ReportInput {
  std::string title;
  MeshReport mesh;
  const std::vector<Target>* targets = nullptr;  ///< with `stages`
  std::vector<const StageResult*> stages;        ///< the fidelity section, in order
  const SmoothingReport* smoothing = nullptr;
  const OptimizationReport* optimization = nullptr;
  const std::vector<SourceBlur>* source_blur = nullptr;     ///< the lights section, per pattern
  const std::vector<PatternPair>* pattern_pairs = nullptr;  ///< with `scene`: what pairs demand
  const std::vector<Light>* lights = nullptr;
  Surface surface = Surface::Refract;       ///< what the front does (which face to polish or coat)
  bool black_sides = false;                 ///< the sides are blackened or framed (blackSides)
  const TriMesh* solid = nullptr;           ///< for the preview (preview.png)
  const Tracer* solid_tracer = nullptr;     ///< Embree's BVH of `solid`, when the caller has one
  const Scene* scene = nullptr;             ///< for the set-up sheet (setup.svg)
  const SolidStats* solid_stats = nullptr;  ///< the solid's merge size and re-cut triangles
  const StepRecord* step = nullptr;         ///< object.step, written or not
  const MillingStudy* milling = nullptr;    ///< which ball-end tool cuts it
  const PrecisionReport* precision = nullptr;  ///< the surface accuracy the image needs
};

/// report.json.
nlohmann::json reportJson(const ReportInput& in);

/// Writes JSON to `path` atomically, pretty-printed.
void writeJson(const std::string& path, const nlohmann::json& j);

}  // namespace caustica
