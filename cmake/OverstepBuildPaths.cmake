# overstep_build_paths: the checkout's and the build tree's absolute paths for the tests,
# benchmarks and fuzz targets (tests/support/build_paths.hpp), compiled into this one small
# library and into no other object. An absolute path in a compile definition differs between
# clones, so every object carrying one missed ccache in a fresh clone (ccache's base_dir rewrites
# path arguments, not the values of -D definitions): with the paths here, a fresh clone with a
# warm cache compiles this file and reuses every other object.
add_library(overstep_build_paths STATIC ${PROJECT_SOURCE_DIR}/tests/support/build_paths.cpp)
target_include_directories(overstep_build_paths PUBLIC ${PROJECT_SOURCE_DIR}/tests)
target_compile_definitions(overstep_build_paths PRIVATE
  OVERSTEP_SOURCE_DIR_PATH="${PROJECT_SOURCE_DIR}" OVERSTEP_BINARY_DIR_PATH="${PROJECT_BINARY_DIR}")
target_compile_options(overstep_build_paths PRIVATE ${OVERSTEP_WARNINGS})
