# The command line, and the bench it runs (`caustica bench` starts `caustica design` processes).
add_library(caustica_bench STATIC bench/bench.cpp bench/tracer_fixture.cpp)
target_include_directories(caustica_bench PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/bench)
target_link_libraries(caustica_bench PUBLIC caustica_pipeline
                      PRIVATE caustica_warnings nlohmann_json::nlohmann_json)

# The program proper is caustica-main; `caustica` starts it with the allocator's huge pages on
# (launcher.cpp says why), and building either builds both.
add_executable(caustica_main caustica.cpp)
set_target_properties(caustica_main PROPERTIES OUTPUT_NAME caustica-main)
target_link_libraries(caustica_main PRIVATE caustica_pipeline caustica_bench caustica_warnings
                      CLI11::CLI11 TBB::tbb)
add_executable(caustica launcher.cpp)
target_link_libraries(caustica PRIVATE caustica_warnings)
add_dependencies(caustica caustica_main)
