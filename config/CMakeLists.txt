# The build tree's data directory, build/share/overstep, has the installed layout (see
# cmake/OverstepInstall.cmake): executables of the build tree (build/daemon/overstepd,
# build/tests/test_*) find it as <prefix>/share/overstep from their own path, exactly like an
# installed /usr/bin/overstepd finds /usr/share/overstep (model/data_path.hpp). The shipped data
# are links into config/, so edits there are live; the bundled recording is rendered into it.
set(OVERSTEP_BUILD_DATA_DIR ${PROJECT_BINARY_DIR}/share/overstep)
file(MAKE_DIRECTORY ${OVERSTEP_BUILD_DATA_DIR})
foreach(_item robots scenes scenarios overstepd.yaml)
  file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/${_item} ${OVERSTEP_BUILD_DATA_DIR}/${_item} SYMBOLIC)
endforeach()
# The dashboard's built assets (web/dist, built by the web front end's own build), when present.
file(CREATE_LINK ${PROJECT_SOURCE_DIR}/web/dist ${OVERSTEP_BUILD_DATA_DIR}/web SYMBOLIC)

# The bundled synthetic recording that the default overstepd configuration replays
# (perception.source: recordings/cluttered_course), rendered by `overstep render` from
# config/scenes/cluttered_course.yaml. 60 frames: a few seconds. Installed with the data.
if(TARGET overstep AND "perception" IN_LIST OVERSTEP_MODULES)
  set(_rec ${OVERSTEP_BUILD_DATA_DIR}/recordings/cluttered_course)
  add_custom_command(
    OUTPUT ${_rec}/depth.txt
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${_rec}
    COMMAND $<TARGET_FILE:overstep> render --scene ${CMAKE_CURRENT_SOURCE_DIR}/scenes/cluttered_course.yaml
            --out ${_rec} --frames 60 --seed 1
    DEPENDS overstep ${CMAKE_CURRENT_SOURCE_DIR}/scenes/cluttered_course.yaml
    COMMENT "Rendering the bundled recording share/overstep/recordings/cluttered_course (60 frames)"
    VERBATIM)
  add_custom_target(overstep_recordings ALL DEPENDS ${_rec}/depth.txt)
endif()
