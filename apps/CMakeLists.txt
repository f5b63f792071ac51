# The command line, and the bench it runs (`caustica bench` starts `caustica design` processes).
add_library(caustica_bench STATIC bench/bench.cpp bench/tracer_fixture.cpp)
target_include_directories(caustica_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(caustica_bench PUBLIC caustica_pipeline
                      PRIVATE caustica_warnings nlohmann_json::nlohmann_json)

add_executable(caustica caustica.cpp)
target_link_libraries(caustica PRIVATE caustica_pipeline caustica_bench caustica_warnings
                      CLI11::CLI11 TBB::tbb)
