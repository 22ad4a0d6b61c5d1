include(GoogleTest)
# One test binary per module folder in tests/ (tests/<module>/*.cpp), built only when the module is.
# A test binary links its own module; the modules its tests need besides are listed here.
set(OVERSTEP_TEST_LINKS_perception sim)  # synthetic frames and ground truth
set(OVERSTEP_TEST_LINKS_planning sim)    # scenes
foreach(mod IN LISTS OVERSTEP_ALL_MODULES)
  if(mod IN_LIST OVERSTEP_MODULES AND TARGET overstep_${mod})
    file(GLOB_RECURSE _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${mod}/*.cpp)
    if(_srcs)
      add_executable(test_${mod} ${_srcs} ${CMAKE_CURRENT_SOURCE_DIR}/support/alloc_counter.cpp)
      target_link_libraries(test_${mod} PRIVATE overstep_${mod} GTest::gtest GTest::gtest_main GTest::gmock)
      foreach(extra IN LISTS OVERSTEP_TEST_LINKS_${mod})
        target_link_libraries(test_${mod} PRIVATE overstep_${extra})
      endforeach()
      target_include_directories(test_${mod} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
      target_compile_definitions(test_${mod} PRIVATE
        OVERSTEP_SOURCE_DIR="${PROJECT_SOURCE_DIR}" OVERSTEP_BINARY_DIR="${PROJECT_BINARY_DIR}")
      overstep_warnings(test_${mod})
      gtest_discover_tests(test_${mod} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ${mod}
                           TEST_PREFIX "${mod}.")
    endif()
  endif()
endforeach()
