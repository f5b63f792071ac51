find_package(GTest REQUIRED)
include(GoogleTest)

add_library(caustica_test_util STATIC test_util.cpp)
target_link_libraries(caustica_test_util PUBLIC caustica_core nlohmann_json::nlohmann_json)
target_compile_definitions(caustica_test_util PUBLIC CAUSTICA_BINARY="$<TARGET_FILE:caustica>"
                           CAUSTICA_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(caustica_test_util caustica)

set(CAUSTICA_TESTS
  test_scene test_images test_metrics test_meshio test_tracer test_solver test_solid test_cli
  test_corpus test_heights test_export test_report test_smooth test_optimize test_lbfgs test_stability test_bench)
foreach(name ${CAUSTICA_TESTS})
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE caustica_test_util caustica_core caustica_cgal caustica_warnings
                        GTest::gtest_main TBB::tbb PkgConfig::OIIO)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 900)
endforeach()

if(CAUSTICA_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
