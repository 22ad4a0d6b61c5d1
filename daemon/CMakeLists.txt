# The daemon library holds configuration, lifecycle and wiring; the two executables are thin mains.
set(_daemon_deps model control sim planning runtime web)
if("perception" IN_LIST OVERSTEP_MODULES)
  list(APPEND _daemon_deps perception)
endif()
overstep_module(NAME daemon DEPENDS ${_daemon_deps}
  LIBS PkgConfig::SYSTEMD yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads)
if("perception" IN_LIST OVERSTEP_MODULES)
  # The sanitizer tree builds without perception (PCL is not built for ASan); code that needs it
  # is guarded by this definition.
  target_compile_definitions(overstep_daemon PUBLIC OVERSTEP_HAVE_PERCEPTION=1)
endif()

add_executable(overstepd apps/overstepd.cpp)
target_link_libraries(overstepd PRIVATE overstep_daemon)
overstep_warnings(overstepd)

# Subcommands register themselves; they are compiled into the executable, not the library.
file(GLOB _cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp)
# Only the CLI draws: it links viz, the service does not.
add_executable(overstep apps/overstep.cpp ${_cli_srcs})
target_link_libraries(overstep PRIVATE overstep_daemon overstep_viz CLI11::CLI11)
overstep_warnings(overstep)
# Install rules: cmake/OverstepInstall.cmake.
