include(GoogleTest)
# One test binary per module folder in tests/ (tests/<module>/*.cpp), built only when the module is.
# A test binary links its own module; the modules its tests need besides are listed here.
set(OVERSTEP_TEST_LINKS_perception sim planning)  # synthetic frames and ground truth; the foothold check on perceived worlds
set(OVERSTEP_TEST_LINKS_planning sim)    # scenes
foreach(mod IN LISTS OVERSTEP_ALL_MODULES)
  if(mod IN_LIST OVERSTEP_MODULES AND TARGET overstep_${mod})
    file(GLOB_RECURSE _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${mod}/*.cpp)
    if(_srcs)
      add_executable(test_${mod} ${_srcs} ${CMAKE_CURRENT_SOURCE_DIR}/support/alloc_counter.cpp
                     ${CMAKE_CURRENT_SOURCE_DIR}/support/alloc_counter_test.cpp)
      target_link_libraries(test_${mod} PRIVATE overstep_${mod} overstep_build_paths GTest::gtest GTest::gtest_main
                            GTest::gmock)
      foreach(extra IN LISTS OVERSTEP_TEST_LINKS_${mod})
        target_link_libraries(test_${mod} PRIVATE overstep_${extra})
      endforeach()
      target_include_directories(test_${mod} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
      # No absolute path as a compile definition here: the paths are in overstep_build_paths
      # (cmake/OverstepBuildPaths.cmake), so a fresh clone reuses the cached test objects.
      overstep_warnings(test_${mod})
      gtest_discover_tests(test_${mod} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${mod}
                           TEST_PREFIX "${mod}.")
    endif()
  endif()
endforeach()

# The stand-alone robot peer of the UDP joint stream (written from control/UDP_PROTOCOL.md alone,
# with fault injection), run as a child process by the control and runtime tests.
add_executable(overstep_udp_peer ${CMAKE_CURRENT_SOURCE_DIR}/support/udp_peer.cpp)
overstep_warnings(overstep_udp_peer)
target_compile_definitions(overstep_build_paths PRIVATE OVERSTEP_UDP_PEER_PATH="$<TARGET_FILE:overstep_udp_peer>")
foreach(t IN ITEMS test_control test_runtime test_daemon)
  if(TARGET ${t})
    add_dependencies(${t} overstep_udp_peer)
  endif()
endforeach()

# The Debian package, tested as installed (tests/package/test_installed.sh): cpack on this tree,
# lintian, then the unpacked programs run with the source and build trees out of reach. Only in a
# full release tree (the package needs every module and the bundled recording).
if(NOT OVERSTEP_SANITIZE AND TARGET overstepd AND TARGET overstep_recordings)
  add_test(NAME package.installed
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/package/test_installed.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR})
  set_tests_properties(package.installed PROPERTIES LABELS package TIMEOUT 600)
endif()
