# One benchmark program per bench/<module>_*.cpp file, linked to its module (and the modules it
# needs besides, listed here).
set(_bench_links_perception overstep_sim)  # rendered frames of a scene
set(_bench_links_planning overstep_sim)   # scenes
foreach(mod IN ITEMS model sim perception control planning web daemon)
  if(mod IN_LIST OVERSTEP_MODULES)
    file(GLOB _srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${mod}_*.cpp)
    foreach(src IN LISTS _srcs)
      get_filename_component(name ${src} NAME_WE)
      add_executable(bench_${name} ${src})
      # overstep_build_paths: the checkout's path (support/build_paths.hpp), in one object.
      target_link_libraries(bench_${name} PRIVATE overstep_${mod} ${_bench_links_${mod}} overstep_build_paths
                            benchmark::benchmark)
      overstep_warnings(bench_${name})
    endforeach()
  endif()
endforeach()
