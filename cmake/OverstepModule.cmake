# overstep_module(NAME <folder> [DEPENDS <module>...] [LIBS <external targets>...])
#
# Defines the library target overstep_<folder> from <folder>/src/*.cpp with public headers in
# <folder>/include. DEPENDS lists the overstep modules it may use; the list must be a subset of the
# allowed dependencies of docs/architecture.md (table below), otherwise configuration fails. At the end of the
# configure step overstep_check_module_dependencies() re-reads every module's link libraries, so a
# target_link_libraries() added later by hand is caught too. Headers of a module that is not linked
# are not on the include path, so including them is a compile error.

# The one-way dependencies (docs/architecture.md, "Modules").
set(OVERSTEP_ALLOWED_model "")
set(OVERSTEP_ALLOWED_control "model")
set(OVERSTEP_ALLOWED_sim "model;control")
set(OVERSTEP_ALLOWED_perception "model")
set(OVERSTEP_ALLOWED_planning "model;control")
set(OVERSTEP_ALLOWED_runtime "model;control;sim;perception;planning")
set(OVERSTEP_ALLOWED_viz "model;control;sim;perception;planning;runtime")
set(OVERSTEP_ALLOWED_web "model")
set(OVERSTEP_ALLOWED_daemon "model;control;sim;perception;planning;runtime;viz;web")

set_property(GLOBAL PROPERTY OVERSTEP_MODULE_LIST "")

set(OVERSTEP_WARNINGS -Wall -Wextra -Werror -Wno-error=deprecated-declarations)
if(OVERSTEP_BUILD_FUZZ)
  # The fuzz tree (clang) looks for crashes, not lint: warnings that the GCC trees do not
  # enforce stay warnings there.
  set(OVERSTEP_WARNINGS -Wall -Wextra)
endif()
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  # GCC 12's flow-based warnings give false positives inside libstdc++/Eigen at -O3 (Release):
  # keep them visible, but not fatal.
  list(APPEND OVERSTEP_WARNINGS -Wno-error=restrict -Wno-error=maybe-uninitialized
       -Wno-error=array-bounds -Wno-error=stringop-overflow)
endif()

function(overstep_module)
  cmake_parse_arguments(M "" "NAME" "DEPENDS;LIBS" ${ARGN})
  set(allowed ${OVERSTEP_ALLOWED_${M_NAME}})
  foreach(dep IN LISTS M_DEPENDS)
    if(NOT dep IN_LIST allowed)
      message(FATAL_ERROR "overstep: module '${M_NAME}' must not depend on '${dep}' "
                          "(allowed: ${allowed}; see docs/architecture.md, section Modules)")
    endif()
  endforeach()
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
  set(tgt overstep_${M_NAME})
  add_library(${tgt} STATIC ${srcs})
  target_include_directories(${tgt} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
                                           ${PROJECT_BINARY_DIR}/generated)
  target_compile_options(${tgt} PRIVATE ${OVERSTEP_WARNINGS})
  foreach(dep IN LISTS M_DEPENDS)
    target_link_libraries(${tgt} PUBLIC overstep_${dep})
  endforeach()
  if(M_LIBS)
    target_link_libraries(${tgt} PUBLIC ${M_LIBS})
  endif()
  set_property(GLOBAL APPEND PROPERTY OVERSTEP_MODULE_LIST ${M_NAME})
endfunction()

function(overstep_check_module_dependencies)
  get_property(mods GLOBAL PROPERTY OVERSTEP_MODULE_LIST)
  set(all model control sim perception planning runtime viz web daemon)
  foreach(mod IN LISTS mods)
    get_target_property(libs overstep_${mod} LINK_LIBRARIES)
    if(NOT libs)
      continue()
    endif()
    foreach(lib IN LISTS libs)
      string(REGEX REPLACE "^overstep_" "" name "${lib}")
      if(NOT name STREQUAL lib AND name IN_LIST all)
        if(NOT name IN_LIST OVERSTEP_ALLOWED_${mod})
          message(FATAL_ERROR "overstep: forbidden dependency ${mod} -> ${name} (docs/architecture.md allows: "
                              "${OVERSTEP_ALLOWED_${mod}})")
        endif()
      endif()
    endforeach()
  endforeach()
endfunction()

# Executables and tests of our own get the same warnings.
function(overstep_warnings tgt)
  target_compile_options(${tgt} PRIVATE ${OVERSTEP_WARNINGS})
endfunction()
