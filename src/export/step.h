// STEP (AP214) for machine shops, with OpenCASCADE: the solid as a boundary representation of
// planar faces, one per planar region of the mesh (a facet, a wall piece, a side, the back),
// whose edges and vertices are shared between neighbouring faces, so that the shell is closed
// by construction (no sewing by tolerance), checked by OCCT's BRepCheck_Analyzer before it is
// written, and written as a faceted B-rep (FACETED_BREP of planar faces bounded by POLY_LOOPs).
// Units mm. OCCT types stay in step.cpp.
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
  bool valid = false;     ///< BRepCheck_Analyzer finds no fault
  double seconds = 0;     ///< build, check and write (writeStep) or read (readStep)
  size_t bytes = 0;       ///< file size
};

/// Writes `mesh` (a closed, outward, 2-manifold solid whose `regions` are planarRegions(mesh))
/// as one solid named `name` in an AP214 STEP file, atomically. Throws InternalError when OCCT
/// finds the B-rep invalid (nothing is written), IoError when the file cannot be written.
StepSummary writeStep(const std::string& path, const TriMesh& mesh,
                      const std::vector<PlanarRegion>& regions, const std::string& name);

/// Reads a STEP file with OCCT and counts what it holds; throws InputError when it cannot.
StepSummary readStep(const std::string& path);

}  // namespace caustica
