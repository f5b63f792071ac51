// The smoothed stage: OpenSubdiv fronts at several amounts, each traced, the strongest within
// the fidelity tolerance kept (see docs/fabrication.md).
#include <algorithm>
#include <chrono>
#include <sstream>

#include "core/atomic_file.h"
#include "core/error.h"
#include "meshio/mesh_io.h"
#include "pipeline/jobs.h"
#include "smooth/smooth.h"

namespace caustica {
namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}
}  // namespace

SmoothingResult runSmoothing(const FacetField& facets, const Scene& scene,
                             const std::vector<Target>& targets,
                             const std::vector<PatternMetrics>& faceted, const std::string& out_dir,
                             bool ascii, std::ostream& log) {
  std::vector<Receiver> receivers;
  for (const Target& t : targets) receivers.push_back(t.receiver);
  SmoothingResult out;
  nlohmann::json& smoothing_json = out.json;
  {
    log << "[smoothed] OpenSubdiv limit surfaces, tolerance +" << 100 * scene.mesh.smooth_tolerance
        << "% rel_l2\n";
    smoothing_json["tolerance"] = scene.mesh.smooth_tolerance;
    smoothing_json["table"] = nlohmann::json::array();
    double chosen = -1;
    TriMesh chosen_mesh;
    std::string svg_rows;
    for (double amount : {1.0, 0.75, 0.5, 0.25, 0.0}) {
      SmoothOptions so;
      so.amount = amount;
      TriMesh sm = smoothSolid(facets, so);
      roundToFloat(sm);
      weldExact(sm);
      Tracer tracer(sm);
      const StageResult st = evaluateTrace(
          "smoothed", tracer.trace(receivers, traceOptionsFor(scene, false)), targets);
      bool ok = true;
      nlohmann::json pats = nlohmann::json::object();
      nlohmann::json ssims = nlohmann::json::object();
      for (size_t k = 0; k < targets.size(); ++k) {
        pats[targets[k].receiver.name] = st.patterns[k].rel_l2;
        ssims[targets[k].receiver.name] = st.patterns[k].ssim;
        // rel_l2 as the tolerance says, and the structure too: a blur can lower rel_l2 while the
        // pattern's shape is gone, so SSIM may not fall by more than the same fraction.
        ok = ok && st.patterns[k].rel_l2 <= (1 + scene.mesh.smooth_tolerance) * faceted[k].rel_l2 &&
             st.patterns[k].ssim >= (1 - scene.mesh.smooth_tolerance) * faceted[k].ssim;
      }
      smoothing_json["table"].push_back({{"amount", amount},
                                         {"crease_sharpness", creaseSharpness(amount, so.level)},
                                         {"rel_l2", pats},
                                         {"ssim", ssims},
                                         {"max_slope_deg", smoothMaxSlopeDeg(sm)},
                                         {"triangles", sm.triangles.size()},
                                         {"within_tolerance", ok}});
      if (ok && chosen < 0) {
        chosen = amount;
        chosen_mesh = std::move(sm);
      }
    }
    smoothing_json["chosen_amount"] =
        chosen >= 0 ? nlohmann::json(chosen) : nlohmann::json(nullptr);
    if (chosen >= 0) {
      const auto t_s = Clock::now();
      MeshCheck sc = checkMesh(chosen_mesh);
      if (!sc.validSolid())
        throw InternalError("the smoothed solid failed its CGAL check (" + sc.problem() +
                            "); nothing was written");
      writeStl(out_dir + "/object_smooth.stl", chosen_mesh, ascii);
      const TriMesh back = readMesh(out_dir + "/object_smooth.stl");
      Tracer tracer(back);
      StageResult s = evaluateTrace(
          "smoothed", tracer.trace(receivers, traceOptionsFor(scene, false)), targets);
      s.seconds = since(t_s);
      smoothing_json["file"] = "object_smooth.stl";
      smoothing_json["mesh"] = meshJson(sc);
      out.stage = std::move(s);
      log << "        smoothing amount " << chosen << " kept (object_smooth.stl)\n";
    } else {
      log << "        no smoothing amount stays within the tolerance; only the faceted object is "
             "written\n";
    }
    // The trade-off as a plot: amount against rel_l2 per pattern.
    std::ostringstream svg;
    const int W = 420, H = 240, L = 50, B = 30;
    double ymax = 0;
    for (const auto& row : smoothing_json["table"])
      for (const auto& [name, v] : row["rel_l2"].items()) ymax = std::max(ymax, v.get<double>());
    ymax = std::max(ymax, 1e-9) * 1.1;
    svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << W << "\" height=\"" << H << "\">"
        << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>"
        << "<text x=\"" << W / 2 - 60 << "\" y=\"" << H - 4
        << "\" font-size=\"12\">smoothing amount</text>"
        << "<text x=\"4\" y=\"14\" font-size=\"12\">rel_l2</text>";
    const char* colours[] = {"#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e"};
    for (size_t k = 0; k < targets.size(); ++k) {
      std::string pts;
      for (const auto& row : smoothing_json["table"]) {
        const double x = L + row["amount"].get<double>() * (W - L - 20);
        const double y =
            (H - B) - row["rel_l2"][targets[k].receiver.name].get<double>() / ymax * (H - B - 20);
        pts += std::to_string(x) + "," + std::to_string(y) + " ";
      }
      const double limit = (1 + scene.mesh.smooth_tolerance) * faceted[k].rel_l2;
      const double ly = (H - B) - limit / ymax * (H - B - 20);
      svg << "<polyline fill=\"none\" stroke=\"" << colours[k % 5]
          << "\" stroke-width=\"2\" points=\"" << pts << "\"/>"
          << "<line x1=\"" << L << "\" x2=\"" << W - 20 << "\" y1=\"" << ly << "\" y2=\"" << ly
          << "\" stroke=\"" << colours[k % 5] << "\" stroke-dasharray=\"4 3\"/><text x=\"" << L + 4
          << "\" y=\"" << ly - 3 << "\" font-size=\"11\" fill=\"" << colours[k % 5] << "\">"
          << targets[k].receiver.name << " limit</text>";
    }
    svg << "<line x1=\"" << L << "\" y1=\"" << H - B << "\" x2=\"" << W - 20 << "\" y2=\"" << H - B
        << "\" stroke=\"black\"/>"
        << "<line x1=\"" << L << "\" y1=\"10\" x2=\"" << L << "\" y2=\"" << H - B
        << "\" stroke=\"black\"/></svg>\n";
    const std::string svg_text = svg.str();
    writeFileAtomically(out_dir + "/smoothing.svg", [&](std::ostream& o) { o << svg_text; });
    smoothing_json["plot"] = "smoothing.svg";
  }

  return out;
}

}  // namespace caustica
