# The caustica libraries: one static library per folder, each linking only the folders it
# builds on and its own third-party dependency, so the build enforces the layering:
#
#   core -> scene -> image (libpng; OpenImageIO in a module) -> metrics
#   core -> meshio                        trace (Embree) -> report
#   geometry (Eigen; CGAL in geometry_check) -> smooth (OpenSubdiv),
#                                             export (lib3mf, OpenMesh, OpenCASCADE)
#   solver -> pipeline (the design, its record and its JSON) <- examples (libqrencode)
#
# A folder's headers may include only the headers of the folders it links.
function(caustica_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPENDS;PRIVATE" ${ARGN})
  add_library(caustica_${name} STATIC ${ARG_SOURCES})
  target_include_directories(caustica_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(caustica_${name} PUBLIC ${ARG_DEPENDS} PRIVATE caustica_warnings ${ARG_PRIVATE})
endfunction()

caustica_library(core
  SOURCES core/mesh.cpp core/atomic_file.cpp core/interrupt.cpp core/allocator.cpp
  DEPENDS Threads::Threads PRIVATE TBB::tbb)
caustica_library(scene
  SOURCES scene/scene.cpp scene/illumination.cpp
  DEPENDS caustica_core PRIVATE nlohmann_json::nlohmann_json)
caustica_library(image
  SOURCES image/image_io.cpp image/image_library.cpp image/png_reader.cpp image/targets.cpp
          image/bitmap_font.cpp image/outline_mask.cpp
  DEPENDS caustica_scene PRIVATE PNG::PNG ${CMAKE_DL_LIBS})
# OpenImageIO in a module of its own (image/codec.h says why), built beside the programs, where
# image_library.cpp loads it.
add_library(caustica_oiio MODULE image/oiio_codec.cpp)
set_target_properties(caustica_oiio PROPERTIES PREFIX "" OUTPUT_NAME caustica-oiio
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin CXX_VISIBILITY_PRESET hidden)
target_include_directories(caustica_oiio PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caustica_oiio PRIVATE caustica_warnings PkgConfig::OIIO)
add_dependencies(caustica_image caustica_oiio)
caustica_library(metrics
  SOURCES metrics/metrics.cpp
  DEPENDS caustica_image)
caustica_library(meshio
  SOURCES meshio/mesh_io.cpp
  DEPENDS caustica_core)
caustica_library(trace
  SOURCES trace/tracer.cpp trace/coverage.cpp trace/vertical_hits.cpp trace/beam_shadows.cpp
  DEPENDS caustica_image TBB::tbb PRIVATE embree)
# CGAL (and its -frounding-math) stays in its own small library, away from the hot code.
caustica_library(geometry_check
  SOURCES geometry/cgal_validate.cpp geometry/outline_clip.cpp geometry/retriangulate.cpp
          geometry/planar_regions.cpp
  DEPENDS caustica_core PRIVATE CGAL::CGAL CGAL::TBB_support)
caustica_library(geometry
  SOURCES geometry/facets.cpp geometry/solid.cpp geometry/heights.cpp geometry/milling.cpp
  DEPENDS caustica_scene caustica_geometry_check PRIVATE Eigen3::Eigen TBB::tbb)
caustica_library(smooth
  SOURCES smooth/smooth.cpp
  DEPENDS caustica_geometry PRIVATE ${OSD_CPU})
target_include_directories(caustica_smooth PRIVATE ${OSD_INCLUDE})
caustica_library(export
  SOURCES export/export.cpp export/step.cpp
  DEPENDS caustica_geometry caustica_meshio caustica_image TBB::tbb
  PRIVATE PkgConfig::LIB3MF OpenMeshCore nlohmann_json::nlohmann_json ${CAUSTICA_OCCT_LIBS})
target_include_directories(caustica_export SYSTEM PRIVATE ${OpenCASCADE_INCLUDE_DIR})
caustica_library(report
  SOURCES report/report.cpp report/document.cpp report/chart.cpp report/preview.cpp
          report/setup_sheet.cpp report/precision.cpp
  DEPENDS caustica_geometry caustica_trace)
caustica_library(solver
  SOURCES solver/candidates.cpp solver/joint_pmf.cpp solver/fast_model.cpp solver/optimize.cpp
          solver/lbfgs_solver.cpp solver/seed_optimization.cpp solver/joint_pmf_entry.cpp
          solver/registry.cpp solver/pillbox.cpp solver/pattern_pairs.cpp solver/tent.cpp
  DEPENDS caustica_geometry caustica_metrics TBB::tbb)
caustica_library(examples
  SOURCES examples/examples.cpp
  DEPENDS caustica_image PRIVATE PkgConfig::QRENCODE nlohmann_json::nlohmann_json)
caustica_library(pipeline
  SOURCES pipeline/outputs.cpp pipeline/serialize.cpp pipeline/report_content.cpp
          pipeline/trace_job.cpp pipeline/report_job.cpp pipeline/design.cpp
          pipeline/smoothing.cpp pipeline/milling_study.cpp pipeline/form_study.cpp
  DEPENDS caustica_solver caustica_trace caustica_export caustica_report caustica_smooth
          caustica_examples nlohmann_json::nlohmann_json TBB::tbb)
