// Fabrication exports, all atomic (temporary file, then rename), all in mm: OBJ and PLY through
// OpenMesh, 3MF through lib3mf (for slicers), and a 16-bit heightmap of the front surface (PNG
// and EXR with its scale beside it) for CNC relief workflows. STL lives in meshio/.
#pragma once

#include <string>

#include "core/mesh.h"
#include "geometry/facets.h"

namespace caustica {

/// OBJ with a "# units: mm" comment (OpenMesh's writer).
void writeObj(const std::string& path, const TriMesh& mesh);

/// Binary little-endian PLY with a "comment units: mm" header line (OpenMesh's writer).
void writePly(const std::string& path, const TriMesh& mesh);

/// 3MF, unit millimetre, one mesh object named `name` (lib3mf).
void write3mf(const std::string& path, const TriMesh& mesh, const std::string& name);

/// Reads every mesh object of a 3MF file into one mesh (lib3mf); for checks and tests.
TriMesh read3mf(const std::string& path);

struct HeightmapInfo {
  int width = 0, height = 0;  ///< pixels
  double pixel_mm = 0;        ///< pixel pitch in x and y
  double z_min_mm = 0, z_max_mm = 0;
};

/// Writes `base`.png (16-bit grey: 0 = z_min, 65535 = z_max), `base`.exr (float, z in mm) and
/// `base`.json (scale and frame) for the facets' front surface seen from above (+z looking
/// down: image right = +x, image up = +y), `samples_per_cell` pixels per cell side.
HeightmapInfo writeHeightmap(const std::string& base, const FacetField& facets,
                             int samples_per_cell);

}  // namespace caustica
