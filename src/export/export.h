// Fabrication exports, all atomic (temporary file, then rename), all in mm: OBJ and PLY through
// OpenMesh, 3MF through lib3mf (for slicers), and a 16-bit heightmap of the front surface (PNG
// and EXR with its scale beside it) for CNC relief workflows. STL lives in meshio/.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "core/mesh.h"
#include "geometry/facets.h"

namespace caustica {

/// A file written for a solid, by format ("stl", "obj", ...), relative to the output folder.
struct ExportedFile {
  std::string format;
  std::string path;
};

struct ExportOptions {
  bool ascii_stl = false;
  std::string name = "caustica caustic object";  ///< the object's name where a format keeps one
};

/// A mesh format: its key, its file extension and its writer (atomic, mm).
struct MeshExporter {
  std::string format;
  std::string extension;
  std::function<void(const std::string& path, const TriMesh& mesh, const ExportOptions& opts)>
      write;
};

/// Every mesh format caustica writes (STL, OBJ, PLY, 3MF). Adding a format is one line here
/// and its writer; every stage that makes a solid writes every format.
const std::vector<MeshExporter>& meshExporters();

/// Writes `mesh` as DIR/STEM.<extension> in every format, in parallel (each writer sequential).
/// Returns the files, relative to `dir`, in the list's order.
std::vector<ExportedFile> exportMesh(const std::string& dir, const std::string& stem,
                                     const TriMesh& mesh, const ExportOptions& opts);

/// OBJ with a "# units: mm" comment; every coordinate reads back as the same float32.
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
/// down: image right = +x, image up = +y), `samples_per_cell` pixels per cell side. With
/// `inside` (the object's outline), pixels outside it are 0 (no material) and `base`_mask.png
/// is white where the object is.
HeightmapInfo writeHeightmap(const std::string& base, const FacetField& facets,
                             int samples_per_cell,
                             const std::function<bool(double, double)>& inside = {});

}  // namespace caustica
