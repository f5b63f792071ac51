# Unit tests mirror src/ (tests/<folder>/ for src/<folder>/); tests/cli/ holds the end-to-end
# tests that run the `caustica` executable.
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(caustica_test_util STATIC test_util.cpp)
target_include_directories(caustica_test_util PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(caustica_test_util PUBLIC caustica_pipeline nlohmann_json::nlohmann_json GTest::gtest
                      PRIVATE caustica_warnings)
target_compile_definitions(caustica_test_util PUBLIC CAUSTICA_BINARY="$<TARGET_FILE:caustica>"
                           CAUSTICA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(caustica_test_util caustica)

set(CAUSTICA_TESTS
  core/test_allocator scene/test_scene image/test_images metrics/test_metrics meshio/test_meshio trace/test_tracer
  solver/test_solver solver/test_lbfgs solver/test_optimize solver/test_pattern_pairs geometry/test_solid
  geometry/test_heights geometry/test_milling export/test_export report/test_report smooth/test_smooth
  cli/test_cli cli/test_corpus cli/test_stability cli/test_bench cli/test_qr cli/test_lights
  cli/test_mirror cli/test_outline cli/test_report_browser)
foreach(path ${CAUSTICA_TESTS})
  get_filename_component(name ${path} NAME)
  add_executable(${name} ${path}.cpp)
  target_link_libraries(${name} PRIVATE caustica_test_util caustica_warnings GTest::gtest_main
                        TBB::tbb)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()
target_link_libraries(test_bench PRIVATE caustica_bench)
target_link_libraries(test_images PRIVATE PkgConfig::OIIO PNG::PNG)  # fixtures, and both readers
target_link_libraries(test_qr PRIVATE PkgConfig::ZBAR)
target_link_libraries(test_heights PRIVATE Eigen3::Eigen)  # the sparse reference solve
target_link_libraries(test_export PRIVATE OpenMeshCore)  # OpenMesh's own mesh, for comparison
target_compile_definitions(test_report_browser PRIVATE
                           CAUSTICA_ARTIFACT_DIR="${CMAKE_BINARY_DIR}/artifacts")

if(CAUSTICA_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
