add_executable(caustica caustica.cpp)
target_link_libraries(caustica PRIVATE caustica_core caustica_warnings CLI11::CLI11 TBB::tbb)
