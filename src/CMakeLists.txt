# The caustica library: one folder per pipeline stage. Heavy dependencies stay in their folder:
# Embree in trace/, OpenImageIO in image/, CGAL in geometry/cgal_*.cpp, OpenMesh in meshio/.
add_library(caustica_core STATIC
  core/mesh.cpp
  core/atomic_file.cpp
  core/interrupt.cpp
  scene/scene.cpp
  image/image_io.cpp
  image/targets.cpp
  image/plot.cpp
  metrics/metrics.cpp
  meshio/mesh_io.cpp
  trace/tracer.cpp
  solver/candidates.cpp
  solver/joint_pmf.cpp
  solver/fast_model.cpp
  solver/optimize.cpp
  solver/lbfgs_solver.cpp
  geometry/facets.cpp
  geometry/solid.cpp
  geometry/heights.cpp
  export/export.cpp
  report/report.cpp
  smooth/smooth.cpp
  pipeline/outputs.cpp
  pipeline/trace_job.cpp
  pipeline/report_job.cpp
  pipeline/design.cpp
  pipeline/smoothing.cpp
  pipeline/optimization.cpp
  examples/examples.cpp
  bench/bench.cpp
)
target_include_directories(caustica_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caustica_core
  PUBLIC TBB::tbb nlohmann_json::nlohmann_json
  PRIVATE caustica_warnings caustica_cgal embree PkgConfig::OIIO OpenMeshCore Eigen3::Eigen
          PkgConfig::LIB3MF PkgConfig::QRENCODE ${OSD_CPU} Threads::Threads)
target_include_directories(caustica_core PRIVATE ${OSD_INCLUDE})

# CGAL (and its -frounding-math) stays in its own small library, away from the hot code.
add_library(caustica_cgal STATIC geometry/cgal_validate.cpp)
target_include_directories(caustica_cgal PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caustica_cgal PRIVATE caustica_warnings CGAL::CGAL CGAL::TBB_support)
