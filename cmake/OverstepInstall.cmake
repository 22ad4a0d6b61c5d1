# Install layout (cmake --install build --prefix PREFIX; the Debian package uses PREFIX=/usr):
#
#   PREFIX/bin/overstep, PREFIX/bin/overstepd
#   PREFIX/share/overstep/        the data: robots/ scenes/ (meshes/) scenarios/ recordings/
#                                 web/ (dashboard, when built) and overstepd.yaml (pristine default)
#   PREFIX/share/doc/overstep/    README.md, docs/, copyright
#   PREFIX/lib/systemd/system/overstepd.service     (/lib/systemd/system for PREFIX=/usr)
#   PREFIX/etc/overstep/overstepd.yaml              (/etc/overstep for PREFIX=/usr; an existing,
#                                                    locally edited file is kept)
#
# Every destination follows PREFIX (nothing absolute), so an install into any directory is
# complete and relocatable: the programs find the data as <their directory>/../share/overstep
# (model/data_path.hpp), which is why bin/ and share/overstep are fixed names here. The build tree
# has the same layout in build/share/overstep (config/CMakeLists.txt).
set(OVERSTEP_INSTALL_DATADIR share/overstep)
set(OVERSTEP_INSTALL_DOCDIR share/doc/overstep)

if(TARGET overstepd AND TARGET overstep)
  install(TARGETS overstepd overstep RUNTIME DESTINATION bin)
endif()
install(DIRECTORY ${PROJECT_SOURCE_DIR}/config/robots ${PROJECT_SOURCE_DIR}/config/scenes
                  ${PROJECT_SOURCE_DIR}/config/scenarios
        DESTINATION ${OVERSTEP_INSTALL_DATADIR})
install(FILES ${PROJECT_SOURCE_DIR}/config/overstepd.yaml DESTINATION ${OVERSTEP_INSTALL_DATADIR})
# Rendered by the build (config/CMakeLists.txt); absent in a tree built without perception.
install(DIRECTORY ${PROJECT_BINARY_DIR}/share/overstep/recordings DESTINATION ${OVERSTEP_INSTALL_DATADIR}
        OPTIONAL)
# The dashboard's built assets: the web front end's build writes them to web/dist (index.html and
# what it loads); installed as share/overstep/web when that directory exists at install time.
install(DIRECTORY ${PROJECT_SOURCE_DIR}/web/dist/ DESTINATION ${OVERSTEP_INSTALL_DATADIR}/web OPTIONAL)

install(FILES ${PROJECT_SOURCE_DIR}/README.md ${PROJECT_SOURCE_DIR}/packaging/debian/copyright
        DESTINATION ${OVERSTEP_INSTALL_DOCDIR})
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${OVERSTEP_INSTALL_DOCDIR}/docs)

# The unit and the configuration: where they go depends on the prefix given at install time
# (cmake --install --prefix, CPack), so they are placed by a script that runs then.
configure_file(${PROJECT_SOURCE_DIR}/cmake/install_system_files.cmake.in
               ${PROJECT_BINARY_DIR}/install_system_files.cmake @ONLY)
install(SCRIPT ${PROJECT_BINARY_DIR}/install_system_files.cmake)
