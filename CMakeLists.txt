cmake_minimum_required(VERSION 3.25)
project(overstep VERSION 0.1.0 LANGUAGES C CXX)

# RelWithDebInfo unless the caller chose otherwise.
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
# ccache when present: a warm cache makes a fresh clone's build take a fraction of the time.
find_program(OVERSTEP_CCACHE ccache)
if(OVERSTEP_CCACHE AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_C_COMPILER_LAUNCHER ${OVERSTEP_CCACHE})
  set(CMAKE_CXX_COMPILER_LAUNCHER ${OVERSTEP_CCACHE})
endif()
# lld when it links: overstep's programs carry PCL, VTK and full debug information, and lld links
# them about 3x faster than GNU ld (BENCHMARKS.md, "The test suite's stages"). scripts/setup
# installs it; OVERSTEP_LINKER=default keeps the toolchain's linker.
set(OVERSTEP_LINKER "auto" CACHE STRING "Linker: auto (lld when it links), lld, or default")
set_property(CACHE OVERSTEP_LINKER PROPERTY STRINGS auto lld default)
if(OVERSTEP_LINKER STREQUAL "auto" OR OVERSTEP_LINKER STREQUAL "lld")
  include(CheckLinkerFlag)
  check_linker_flag(CXX "-fuse-ld=lld" OVERSTEP_HAVE_LLD)
  if(OVERSTEP_HAVE_LLD)
    add_link_options(-fuse-ld=lld)
  elseif(OVERSTEP_LINKER STREQUAL "lld")
    message(FATAL_ERROR "OVERSTEP_LINKER=lld, but -fuse-ld=lld does not link: apt-get install lld")
  endif()
elseif(NOT OVERSTEP_LINKER STREQUAL "default")
  message(FATAL_ERROR "OVERSTEP_LINKER must be auto, lld or default, not '${OVERSTEP_LINKER}'")
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(OVERSTEP_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(OVERSTEP_SANITIZE_THREAD "Build with ThreadSanitizer (scripts/tsan)" OFF)
# Which modules to build. The sanitizer tree builds a subset to stay inside the CI budget.
set(OVERSTEP_MODULES "model;control;sim;perception;planning;runtime;viz;web;daemon" CACHE STRING "Modules to build")
option(OVERSTEP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(OVERSTEP_BUILD_BENCH "Build the Google Benchmark programs" ON)
option(OVERSTEP_BUILD_FUZZ "Build libFuzzer targets (needs clang)" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(OverstepDependencies)
include(OverstepModule)

if(OVERSTEP_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  # GCC's -Wmaybe-uninitialized reports false positives inside libstdc++ (std::regex, std::function)
  # once the sanitizers' instrumentation changes inlining; the release tree keeps the warning.
  add_compile_options($<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  add_link_options(-fsanitize=address,undefined)
  add_compile_definitions(OVERSTEP_SANITIZED=1)
endif()
if(OVERSTEP_BUILD_FUZZ)
  # Everything the fuzz targets link is instrumented for coverage and checked by ASan + UBSan.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(OVERSTEP_SANITIZE_THREAD)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_compile_options($<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized>)
  add_compile_options($<$<CXX_COMPILER_ID:GNU>:-Wno-tsan>)  # GCC: atomic_thread_fence is not modelled
  add_link_options(-fsanitize=thread)
  add_compile_definitions(OVERSTEP_SANITIZED=1)
endif()

set(OVERSTEP_SOURCE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
configure_file(cmake/version.hpp.in ${CMAKE_CURRENT_BINARY_DIR}/generated/overstep/version.hpp @ONLY)

# Modules in dependency order (cmake/OverstepModule.cmake lists who may use whom).
set(OVERSTEP_ALL_MODULES model control sim perception planning runtime viz web daemon)
foreach(mod IN LISTS OVERSTEP_ALL_MODULES)
  if(mod IN_LIST OVERSTEP_MODULES AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${mod}/CMakeLists.txt)
    add_subdirectory(${mod})
  endif()
endforeach()

# The build tree's data directory (build/share/overstep) and the bundled recording.
add_subdirectory(config)
# Install rules (relocatable) and the Debian package.
include(OverstepInstall)
include(OverstepPackage)
# The checkout's and the build tree's paths for tests, benchmarks and fuzz targets: one object.
if(OVERSTEP_BUILD_TESTS OR OVERSTEP_BUILD_BENCH OR OVERSTEP_BUILD_FUZZ)
  include(OverstepBuildPaths)
endif()
if(OVERSTEP_BUILD_FUZZ)
  add_subdirectory(fuzz)
endif()

if(OVERSTEP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(OVERSTEP_BUILD_BENCH AND NOT OVERSTEP_SANITIZE AND NOT OVERSTEP_SANITIZE_THREAD)
  add_subdirectory(bench)
endif()

overstep_check_module_dependencies()
