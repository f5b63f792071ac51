# libFuzzer targets (configure with clang-14 and -DCAUSTICA_FUZZ=ON; see README.md here).
foreach(name fuzz_scene fuzz_image fuzz_mesh)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE caustica_pipeline TBB::tbb)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
endforeach()
