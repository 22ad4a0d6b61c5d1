# libFuzzer targets for the input parsers (built with -DOVERSTEP_BUILD_FUZZ=ON and clang++).
# They link the module libraries of the fuzz tree (instrumented; no perception, so no PCL or
# OpenCV), except the TUM index target, which compiles its parser directly; scripts/fuzz
# configures the tree (build-fuzz/) and runs each target for a bounded time.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "overstep: OVERSTEP_BUILD_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++), "
                      "got ${CMAKE_CXX_COMPILER_ID}. Install the Debian packages 'clang libclang-rt-14-dev'.")
endif()
set(_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -O1)

function(overstep_fuzzer name)
  cmake_parse_arguments(F "" "" "SOURCES;INCLUDES;LIBS" ${ARGN})
  add_executable(${name} ${F_SOURCES})
  target_include_directories(${name} PRIVATE ${F_INCLUDES})
  target_link_libraries(${name} PRIVATE ${F_LIBS})
  target_compile_options(${name} PRIVATE ${_fuzz_flags} ${OVERSTEP_WARNINGS})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endfunction()

# TUM RGB-D rgb.txt / depth.txt / groundtruth.txt parsers.
overstep_fuzzer(fuzz_tum_index
  SOURCES fuzz_tum_index.cpp ${PROJECT_SOURCE_DIR}/perception/src/tum_index.cpp
  INCLUDES ${PROJECT_SOURCE_DIR}/perception/include ${PROJECT_SOURCE_DIR}/model/include
  LIBS Eigen3::Eigen)

# Scene files (YAML) and the OBJ meshes they reference: the sim module's own parser.
# (The shipped scenes' directory comes from overstep_build_paths: no path in a compile definition.)
overstep_fuzzer(fuzz_scene SOURCES fuzz_scene.cpp LIBS overstep_sim overstep_build_paths)

# OBJ meshes on their own.
overstep_fuzzer(fuzz_obj SOURCES fuzz_obj.cpp LIBS overstep_sim)

# UDP datagrams of the hardware link (control/UDP_PROTOCOL.md).
overstep_fuzzer(fuzz_udp SOURCES fuzz_udp.cpp LIBS overstep_control)

# HTTP requests through the server's own parser and limits (web/src/http_server.cpp).
overstep_fuzzer(fuzz_http SOURCES fuzz_http.cpp LIBS overstep_web)

# The robot's files (URDF, robot.yaml, collision.yaml, walking.yaml, control.yaml) and the
# service's overstepd.yaml, through the real loaders. These link the module libraries, which the
# fuzz tree builds instrumented (see OVERSTEP_BUILD_FUZZ in the top-level CMakeLists.txt).
if(TARGET overstep_runtime)
  overstep_fuzzer(fuzz_robot_files SOURCES fuzz_robot_files.cpp LIBS overstep_runtime overstep_build_paths)
endif()
if(TARGET overstep_daemon)
  overstep_fuzzer(fuzz_service_config SOURCES fuzz_service_config.cpp LIBS overstep_daemon)
endif()

# Foxglove WebSocket client messages through the sessions' parser (web/src/foxglove_server.cpp).
overstep_fuzzer(fuzz_foxglove SOURCES fuzz_foxglove.cpp LIBS overstep_web)
