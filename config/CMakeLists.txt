# Data produced at build time from config/: the bundled synthetic recording that the default
# overstepd configuration replays (build/recordings/cluttered_course), rendered by
# `overstep render` from config/scenes/cluttered_course.yaml. 60 frames: a few seconds.
if(TARGET overstep AND "perception" IN_LIST OVERSTEP_MODULES)
  set(_rec ${PROJECT_BINARY_DIR}/recordings/cluttered_course)
  add_custom_command(
    OUTPUT ${_rec}/depth.txt
    COMMAND ${CMAKE_COMMAND} -E rm -rf ${_rec}
    COMMAND $<TARGET_FILE:overstep> render --scene ${CMAKE_CURRENT_SOURCE_DIR}/scenes/cluttered_course.yaml
            --out ${_rec} --frames 60 --seed 1
    DEPENDS overstep ${CMAKE_CURRENT_SOURCE_DIR}/scenes/cluttered_course.yaml
    COMMENT "Rendering the bundled recording recordings/cluttered_course (60 frames)"
    VERBATIM)
  add_custom_target(overstep_recordings ALL DEPENDS ${_rec}/depth.txt)
endif()
