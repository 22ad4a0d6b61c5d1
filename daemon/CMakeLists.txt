# The daemon library holds configuration, lifecycle and wiring; the two executables are thin mains.
set(_daemon_deps model control planning runtime web)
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
add_executable(overstep apps/overstep.cpp ${_cli_srcs})
target_link_libraries(overstep PRIVATE overstep_daemon)
overstep_warnings(overstep)

# `cmake --install` puts the programs in <prefix>/bin and the unit where systemd looks for local
# units; the configuration goes to /etc/overstep (the unit's --config) unless it exists already.
include(GNUInstallDirs)
install(TARGETS overstepd overstep RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(FILES ${PROJECT_SOURCE_DIR}/config/systemd/overstepd.service
        DESTINATION ${CMAKE_INSTALL_PREFIX}/lib/systemd/system)
install(CODE "
  if(NOT EXISTS \"\$ENV{DESTDIR}/etc/overstep/overstepd.yaml\")
    file(INSTALL \"${PROJECT_SOURCE_DIR}/config/overstepd.yaml\" DESTINATION \"\$ENV{DESTDIR}/etc/overstep\")
  endif()")
