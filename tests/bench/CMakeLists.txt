find_package(benchmark REQUIRED)
add_executable(bench_tracer bench_tracer.cpp)
target_link_libraries(bench_tracer PRIVATE caustica_core caustica_warnings benchmark::benchmark TBB::tbb)
