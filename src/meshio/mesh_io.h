// Reading and writing meshes. Readers are caustica's own and strict (STL binary and ASCII, OBJ,
// PLY ASCII and binary, OFF): OpenMesh 9's readers abort or never return on some malformed
// files (found by fuzzing), and a broken file must give a clear error. Every writer is atomic.
#pragma once

#include <string>

#include "core/mesh.h"

namespace caustica {

/// Reads STL (binary or ASCII), OBJ or PLY, chosen by extension, as one welded triangle mesh
/// (polygons fan-triangulated). Throws InputError for missing, truncated, malformed files,
/// non-finite vertices or a triangle count that disagrees with the file size.
TriMesh readMesh(const std::string& path);

/// Writes binary STL (float32, mm), or ASCII STL when `ascii` is true, atomically.
void writeStl(const std::string& path, const TriMesh& mesh, bool ascii = false);

/// True when `path` is a binary STL holding exactly `mesh`'s triangles, in order, every corner's
/// float32 coordinates equal to the mesh's (a mesh already rounded to float32, as written).
/// False for anything else, an ASCII file included; throws IoError when it cannot be read.
bool binaryStlHolds(const std::string& path, const TriMesh& mesh);

}  // namespace caustica
