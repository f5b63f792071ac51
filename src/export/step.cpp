#include "export/step.h"

#include <tbb/parallel_for.h>

#include <BRepBuilderAPI_MakeEdge.hxx>
#include <BRepCheck.hxx>
#include <BRepCheck_Analyzer.hxx>
#include <BRepCheck_ListOfStatus.hxx>
#include <BRepCheck_Result.hxx>
#include <BRepCheck_Shell.hxx>
#include <BRepCheck_Solid.hxx>
#include <BRepGProp.hxx>
#include <BRepLib.hxx>
#include <BRep_Builder.hxx>
#include <BRep_Tool.hxx>
#include <GProp_GProps.hxx>
#include <Geom_Plane.hxx>
#include <IFSelect_ReturnStatus.hxx>
#include <Interface_InterfaceModel.hxx>
#include <Interface_Static.hxx>
#include <Message.hxx>
#include <Message_Messenger.hxx>
#include <STEPControl_Reader.hxx>
#include <STEPControl_Writer.hxx>
#include <Standard_Failure.hxx>
#include <StepBasic_Product.hxx>
#include <StepData_StepModel.hxx>
#include <TCollection_HAsciiString.hxx>
#include <TopExp.hxx>
#include <TopExp_Explorer.hxx>
#include <TopTools_IndexedMapOfShape.hxx>
#include <TopTools_ListOfShape.hxx>
#include <TopoDS.hxx>
#include <TopoDS_Face.hxx>
#include <TopoDS_Shell.hxx>
#include <TopoDS_Solid.hxx>
#include <TopoDS_Wire.hxx>
#include <atomic>
#include <cctype>
#include <chrono>
#include <filesystem>
#include <gp_Vec.hxx>
#include <mutex>
#include <sstream>
#include <unordered_map>

#include "core/atomic_file.h"
#include "core/error.h"

namespace caustica {
namespace {

/// OCCT prints progress to stdout through its default messenger; the CLI's output stays clean.
/// Its static parameters are global, so every use of the translator is serialised.
std::mutex& occtMutex() {
  static std::mutex m;
  static const bool quiet = [] {
    Message::DefaultMessenger()->ChangePrinters().Clear();
    return true;
  }();
  (void)quiet;
  return m;
}

/// Vertex and edge tolerance (mm): float32 coordinates of a planar facet lie within about 1e-6 mm
/// of its plane at the object sizes caustica builds; OCCT's default (1e-7) is tighter than the
/// file's own precision.
constexpr double kTolerance = 1e-5;

class BrepBuilder {
 public:
  explicit BrepBuilder(const TriMesh& m) : m_(m), vertices_(m.vertices.size()) {}

  TopoDS_Solid build(const std::vector<PlanarRegion>& regions) {
    TopoDS_Shell shell;
    b_.MakeShell(shell);
    for (const PlanarRegion& r : regions) b_.Add(shell, face(r));
    shell.Closed(Standard_True);
    TopoDS_Solid solid;
    b_.MakeSolid(solid);
    b_.Add(solid, shell);
    return solid;
  }

 private:
  const TopoDS_Vertex& vertex(uint32_t v) {
    TopoDS_Vertex& out = vertices_[v];
    if (out.IsNull()) {
      const Vec3& p = m_.vertices[v];
      b_.MakeVertex(out, gp_Pnt(p.x, p.y, p.z), kTolerance);
    }
    return out;
  }

  /// The one edge between mesh vertices a and b, oriented from a to b.
  TopoDS_Edge edge(uint32_t a, uint32_t b) {
    const uint64_t key = (uint64_t(std::min(a, b)) << 32) | std::max(a, b);
    auto it = edges_.find(key);
    if (it == edges_.end()) {
      BRepBuilderAPI_MakeEdge make(vertex(std::min(a, b)), vertex(std::max(a, b)));
      if (!make.IsDone())
        throw InternalError("OCCT cannot make an edge of the solid (zero length)");
      b_.UpdateEdge(make.Edge(), kTolerance);  // the line lies in each face within kTolerance
      it = edges_.emplace(key, make.Edge()).first;
    }
    return TopoDS::Edge(a < b ? it->second : it->second.Reversed());
  }

  /// The region's plane (its area-weighted normal through its centroid) holds every boundary
  /// vertex within the region's tolerance of its first triangle's plane, so a vertex may lie up
  /// to about twice that off it: the face, its edges and their vertices get a tolerance of
  /// twice the farthest vertex's distance, kTolerance at least (OCCT's order: vertex >= edge
  /// >= face). With kTolerance everywhere, the single star cut to an annulus mask at 48²
  /// failed OCCT's check (BRepCheck_InvalidCurveOnSurface).
  TopoDS_Face face(const PlanarRegion& r) {
    const gp_Pnt origin(r.centroid.x, r.centroid.y, r.centroid.z);
    const gp_Dir normal(r.normal.x, r.normal.y, r.normal.z);
    double off = 0;
    for (const auto& loop : r.loops)
      for (uint32_t v : loop) {
        const Vec3& p = m_.vertices[v];
        off = std::max(off, std::abs(gp_Vec(origin, gp_Pnt(p.x, p.y, p.z)).Dot(gp_Vec(normal))));
      }
    const double tol = std::max(kTolerance, 2 * off);
    Handle(Geom_Plane) plane = new Geom_Plane(origin, normal);
    TopoDS_Face f;
    b_.MakeFace(f, plane, tol);
    TopTools_ListOfShape face_edges;
    for (const auto& loop : r.loops) {
      TopoDS_Wire w;
      b_.MakeWire(w);
      for (size_t k = 0; k < loop.size(); ++k) {
        const TopoDS_Edge e = edge(loop[k], loop[(k + 1) % loop.size()]);
        if (tol > BRep_Tool::Tolerance(e)) b_.UpdateEdge(e, tol);
        for (uint32_t v : {loop[k], loop[(k + 1) % loop.size()]})
          if (tol > BRep_Tool::Tolerance(vertex(v))) b_.UpdateVertex(vertex(v), tol);
        b_.Add(w, e);
        face_edges.Append(e);
      }
      w.Closed(Standard_True);
      b_.Add(f, w);
    }
    BRepLib::BuildPCurveForEdgesOnPlane(face_edges, f);
    return f;
  }

  const TriMesh& m_;
  BRep_Builder b_;
  std::vector<TopoDS_Vertex> vertices_;
  std::unordered_map<uint64_t, TopoDS_Shape> edges_;
};

/// Whether a check result's statuses (on its own shape) are all BRepCheck_NoError.
bool noFault(const Handle(BRepCheck_Result) & r) {
  for (BRepCheck_ListIteratorOfListOfStatus it(r->Status()); it.More(); it.Next())
    if (it.Value() != BRepCheck_NoError) return false;
  return true;
}

/// OCCT's checks of a solid of one shell as BRepCheck_Analyzer makes them of the whole solid
/// (with its geometric controls), made face by face in parallel: each face with its wires,
/// edges and vertices in its own context, by BRepCheck_Analyzer of the face; then the shell
/// (connected, closed and oriented in the solid: BRepCheck_Shell, as the analyser asks it)
/// and the solid (BRepCheck_Solid). The whole solid's analyser spends most of its time on the
/// map of every sub-shape and its results, which its parallel mode does not share out: the
/// default design's B-rep (14.9k faces) took 3.3 s so, and takes 0.7 s face by face on two
/// cores (test: Step.FaceByFaceCheckAgreesWithTheAnalyser, valid and broken shells).
bool checksPassFaceByFace(const TopoDS_Shape& solid) {
  std::vector<TopoDS_Shape> faces, shells;
  for (TopExp_Explorer e(solid, TopAbs_SHELL); e.More(); e.Next()) shells.push_back(e.Current());
  if (solid.ShapeType() != TopAbs_SOLID || shells.size() != 1) return false;
  for (TopExp_Explorer e(solid, TopAbs_FACE); e.More(); e.Next()) faces.push_back(e.Current());
  std::atomic<bool> ok{true};
  tbb::parallel_for(size_t(0), faces.size(), [&](size_t i) {
    if (!ok) return;
    try {
      if (!BRepCheck_Analyzer(faces[i], Standard_True, Standard_False).IsValid()) ok = false;
    } catch (const Standard_Failure&) {
      ok = false;
    }
  });
  if (!ok) return false;
  Handle(BRepCheck_Shell) shell = new BRepCheck_Shell(TopoDS::Shell(shells[0]));
  shell->InContext(solid);  // closed, then oriented
  Handle(BRepCheck_Solid) whole = new BRepCheck_Solid(TopoDS::Solid(solid));
  if (!noFault(shell) || !noFault(whole)) return false;
  for (BRepCheck_ListIteratorOfListOfStatus it(shell->StatusOnShape(solid)); it.More(); it.Next())
    if (it.Value() != BRepCheck_NoError) return false;
  return true;
}

StepSummary summarise(const TopoDS_Shape& shape, bool face_by_face = false) {
  StepSummary s;
  for (TopExp_Explorer e(shape, TopAbs_SOLID); e.More(); e.Next()) ++s.solids;
  for (TopExp_Explorer e(shape, TopAbs_SHELL); e.More(); e.Next()) ++s.shells;
  TopTools_IndexedMapOfShape faces, edges, vertices;
  TopExp::MapShapes(shape, TopAbs_FACE, faces);
  TopExp::MapShapes(shape, TopAbs_EDGE, edges);
  TopExp::MapShapes(shape, TopAbs_VERTEX, vertices);
  s.faces = size_t(faces.Extent());
  s.edges = size_t(edges.Extent());
  s.vertices = size_t(vertices.Extent());
  GProp_GProps props;
  BRepGProp::VolumeProperties(shape, props);
  s.volume_mm3 = props.Mass();
  s.valid = face_by_face ? checksPassFaceByFace(shape)
                         : BRepCheck_Analyzer(shape, /*GeomControls=*/Standard_True,
                                              /*parallel=*/Standard_True)
                               .IsValid();
  return s;
}

/// The first fault OCCT's analyser finds, in words ("" when none).
std::string firstFault(const TopoDS_Shape& shape) {
  static const char* const kNames[] = {"compound", "compsolid", "solid", "shell",
                                       "face",     "wire",      "edge",  "vertex"};
  BRepCheck_Analyzer analyzer(shape);
  if (analyzer.IsValid()) return "";
  for (TopAbs_ShapeEnum kind :
       {TopAbs_VERTEX, TopAbs_EDGE, TopAbs_WIRE, TopAbs_FACE, TopAbs_SHELL, TopAbs_SOLID}) {
    TopTools_IndexedMapOfShape all;
    TopExp::MapShapes(shape, kind, all);
    for (int i = 1; i <= all.Extent(); ++i) {
      const Handle(BRepCheck_Result)& res = analyzer.Result(all(i));
      if (res.IsNull()) continue;
      auto fault = [&](const BRepCheck_ListOfStatus& list, const char* where) -> std::string {
        for (BRepCheck_ListIteratorOfListOfStatus it(list); it.More(); it.Next())
          if (it.Value() != BRepCheck_NoError) {
            std::ostringstream os;
            BRepCheck::Print(it.Value(), os);
            std::string text = os.str();
            while (!text.empty() && std::isspace(static_cast<unsigned char>(text.back())))
              text.pop_back();
            return std::string(kNames[kind]) + " " + std::to_string(i) + where + ": " + text;
          }
        return "";
      };
      // A sub-shape's faults in the context of a shape that holds it come first: they are
      // the cause of the holder's (an edge off its face makes the face unorientable).
      for (res->InitContextIterator(); res->MoreShapeInContext(); res->NextShapeInContext()) {
        const std::string f = fault(res->StatusOnShape(), " in its face or shell");
        if (!f.empty()) return f;
      }
      const std::string f = fault(res->Status(), "");
      if (!f.empty()) return f;
    }
  }
  return "unknown fault";
}

/// Names the product the way a shop's CAD shows it (OCCT's own name parameter appends a
/// counter to it).
void nameProducts(STEPControl_Writer& writer, const std::string& name) {
  const Handle(Interface_InterfaceModel) model = writer.Model();
  for (int i = 1; i <= model->NbEntities(); ++i) {
    Handle(StepBasic_Product) p = Handle(StepBasic_Product)::DownCast(model->Value(i));
    if (p.IsNull()) continue;
    p->SetId(new TCollection_HAsciiString(name.c_str()));
    p->SetName(new TCollection_HAsciiString(name.c_str()));
  }
}

double secondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

StepSummary writeStep(const std::string& path, const TriMesh& mesh,
                      const std::vector<PlanarRegion>& regions, const std::string& name) {
  const auto t0 = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(occtMutex());
  StepSummary s;
  try {
    const TopoDS_Solid solid = BrepBuilder(mesh).build(regions);
    s = summarise(solid, /*face_by_face=*/true);
    if (!s.valid)
      throw InternalError(path + ": OCCT finds the solid's B-rep invalid (" + firstFault(solid) +
                          ")");
    STEPControl_Writer writer;
    Interface_Static::SetCVal("write.step.schema", "AP214IS");
    Interface_Static::SetCVal("write.step.unit", "MM");
    // A faceted B-rep (planar faces bounded by polygon loops): an eighth of the size of the
    // same solid as a general B-rep with line edges, written in a fifth of the time.
    if (writer.Transfer(solid, STEPControl_FacetedBrep) != IFSelect_RetDone)
      throw InternalError(path + ": OCCT cannot translate the solid to STEP");
    nameProducts(writer, name);
    TemporaryFile tmp(path);
    if (writer.Write(tmp.path().c_str()) != IFSelect_RetDone)
      throw IoError(path + ": cannot write the STEP file");
    tmp.commit();
  } catch (const Standard_Failure& e) {
    throw InternalError(path + ": OpenCASCADE failed: " + e.GetMessageString());
  }
  s.bytes = size_t(std::filesystem::file_size(path));
  s.seconds = secondsSince(t0);
  return s;
}

StepSummary readStep(const std::string& path) {
  const auto t0 = std::chrono::steady_clock::now();
  std::lock_guard<std::mutex> lock(occtMutex());
  StepSummary s;
  try {
    STEPControl_Reader reader;
    if (reader.ReadFile(path.c_str()) != IFSelect_RetDone)
      throw InputError(path + ": not a readable STEP file");
    if (reader.TransferRoots() == 0) throw InputError(path + ": the STEP file holds no shape");
    s = summarise(reader.OneShape());
  } catch (const Standard_Failure& e) {
    throw InputError(path + ": OpenCASCADE cannot read it: " + e.GetMessageString());
  }
  s.bytes = size_t(std::filesystem::file_size(path));
  s.seconds = secondsSince(t0);
  return s;
}

BrepChecks compareBrepChecks(const TriMesh& mesh, const std::vector<PlanarRegion>& regions,
                             BrepFault fault) {
  std::lock_guard<std::mutex> lock(occtMutex());
  TopoDS_Solid solid = BrepBuilder(mesh).build(regions);
  BRep_Builder b;
  if (fault == BrepFault::MissingFace || fault == BrepFault::ReversedFace) {
    TopoDS_Shell shell;
    b.MakeShell(shell);
    bool first = true;
    for (TopExp_Explorer e(solid, TopAbs_FACE); e.More(); e.Next(), first = false) {
      if (!first)
        b.Add(shell, e.Current());
      else if (fault == BrepFault::ReversedFace)
        b.Add(shell, e.Current().Reversed());
    }
    shell.Closed(fault == BrepFault::ReversedFace);
    b.MakeSolid(solid);
    b.Add(solid, shell);
  } else if (fault == BrepFault::MovedVertex) {
    TopExp_Explorer f(solid, TopAbs_FACE);
    TopExp_Explorer v(f.Current(), TopAbs_VERTEX);
    const TopoDS_Vertex& vertex = TopoDS::Vertex(v.Current());
    const gp_Pnt p = BRep_Tool::Pnt(vertex);
    b.UpdateVertex(vertex, gp_Pnt(p.X(), p.Y(), p.Z() + 0.1), BRep_Tool::Tolerance(vertex));
  }
  BrepChecks c;
  c.face_by_face = checksPassFaceByFace(solid);
  c.analyser = BRepCheck_Analyzer(solid, Standard_True, Standard_True).IsValid();
  return c;
}

}  // namespace caustica
