// libFuzzer target: the mesh readers (caustica's STL, OpenMesh's OBJ/PLY/OFF) on arbitrary
// files, then CGAL's checks on whatever reads as a small mesh.
#include "core/error.h"
#include "fuzz_file.h"
#include "geometry/validate.h"
#include "meshio/mesh_io.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = fuzzFile(data, size, {".stl", ".obj", ".ply", ".off"});
  try {
    caustica::TriMesh m = caustica::readMesh(path);
    if (m.triangles.size() < 256) caustica::checkMesh(m);
  } catch (const caustica::InputError&) {
  }
  std::remove(path.c_str());
  return 0;
}
