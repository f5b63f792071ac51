// STEP (AP214) for machine shops, with OpenCASCADE: the solid as a boundary representation of
// planar faces, one per planar region of the mesh (a facet, a wall piece, a side, the back),
// whose edges and vertices are shared between neighbouring faces, so that the shell is closed
// by construction (no sewing by tolerance), checked by OCCT (BRepCheck_Analyzer face by face,
// BRepCheck_Shell, BRepCheck_Solid) before it is written, and written as a faceted B-rep
// (FACETED_BREP of planar faces bounded by POLY_LOOPs). Units mm. OCCT types stay in step.cpp.
#pragma once

#include <string>
#include <vector>

#include "core/mesh.h"
#include "geometry/planar_regions.h"

namespace caustica {

/// What a STEP file holds, as OCCT reads it back (or as it was written).
struct StepSummary {
  size_t solids = 0, shells = 0, faces = 0, edges = 0, vertices = 0;
  double volume_mm3 = 0;  ///< OCCT's volume of the solids
  bool valid = false;     ///< OCCT's checks find no fault
  double seconds = 0;     ///< build, check and write (writeStep) or read (readStep)
  size_t bytes = 0;       ///< file size
};

/// Writes `mesh` (a closed, outward, 2-manifold solid whose `regions` are planarRegions(mesh))
/// as one solid named `name` in an AP214 STEP file, atomically. Throws InternalError when OCCT
/// finds the B-rep invalid (nothing is written), IoError when the file cannot be written.
StepSummary writeStep(const std::string& path, const TriMesh& mesh,
                      const std::vector<PlanarRegion>& regions, const std::string& name);

/// Reads a STEP file with OCCT and counts what it holds; throws InputError when it cannot.
/// Its check is BRepCheck_Analyzer of the whole shape; writeStep's makes the same checks face
/// by face (compareBrepChecks).
StepSummary readStep(const std::string& path);

/// For tests: the B-rep writeStep builds of `mesh`, broken as asked, judged by writeStep's
/// face-by-face check and by BRepCheck_Analyzer of the whole solid.
enum class BrepFault {
  None,
  MissingFace,   ///< the shell without its first face (not closed)
  ReversedFace,  ///< its first face turned over (badly oriented)
  MovedVertex,   ///< a vertex of the first face moved 0.1 mm along z, off its edges' lines
};
struct BrepChecks {
  bool face_by_face = false, analyser = false;
};
BrepChecks compareBrepChecks(const TriMesh& mesh, const std::vector<PlanarRegion>& regions,
                             BrepFault fault);

}  // namespace caustica
