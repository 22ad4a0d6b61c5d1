# The Debian package (CPack DEB): `cpack --config build/CPackConfig.cmake` in a built release tree
# (or `cmake --build build --target package`) writes build/package/overstep_<version>_<arch>.deb.
# It installs the build tree with the prefix /usr (cmake/OverstepInstall.cmake: /usr/bin,
# /usr/share/overstep, /usr/share/doc/overstep, /lib/systemd/system, /etc/overstep) and adds the
# maintainer scripts of packaging/debian/ (system user, unit registration) and the conffile.
# tests/package/test_installed.sh builds it, lints it and runs what it installs.
set(OVERSTEP_PACKAGE_MAINTAINER "overstep maintainers <maintainers@overstep.invalid>"
    CACHE STRING "Maintainer field of the Debian package")

# The Debian changelog must name the version being packaged.
file(STRINGS ${PROJECT_SOURCE_DIR}/packaging/debian/changelog _first LIMIT_COUNT 1)
if(NOT _first MATCHES "^overstep \\(${PROJECT_VERSION}\\) ")
  message(FATAL_ERROR "packaging/debian/changelog: the first entry must be version ${PROJECT_VERSION} "
                      "(project version), found: ${_first}")
endif()
file(MAKE_DIRECTORY ${PROJECT_BINARY_DIR}/packaging)
find_program(OVERSTEP_GZIP gzip REQUIRED)
execute_process(COMMAND ${OVERSTEP_GZIP} -9 -n -c ${PROJECT_SOURCE_DIR}/packaging/debian/changelog
                OUTPUT_FILE ${PROJECT_BINARY_DIR}/packaging/changelog.gz RESULT_VARIABLE _rc)
if(NOT _rc EQUAL 0)
  message(FATAL_ERROR "gzip of packaging/debian/changelog failed")
endif()
install(FILES ${PROJECT_BINARY_DIR}/packaging/changelog.gz DESTINATION ${OVERSTEP_INSTALL_DOCDIR})

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME overstep)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR "the overstep authors")
set(CPACK_PACKAGE_CONTACT "${OVERSTEP_PACKAGE_MAINTAINER}")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "humanoid walking service through unknown terrain")
set(CPACK_PACKAGE_DESCRIPTION
    "overstep lets a redundant humanoid robot walk through cluttered, unknown\n"
    "terrain in real time: RGB-D frames are turned into step surfaces and\n"
    "swept-sphere obstacles, footsteps are planned by A*, each step is optimised\n"
    "kinematically\n"
    "and a 1 kHz velocity-level controller streams joint targets to the robot\n"
    "(simulated, or real over UDP). The package holds the overstepd service\n"
    "(systemd, HTTP health and Prometheus metrics), the overstep command-line\n"
    "tool, the robot models, scenes and the default configuration.")
string(REPLACE ";" "" CPACK_PACKAGE_DESCRIPTION "${CPACK_PACKAGE_DESCRIPTION}")
# The install runs with DESTDIR and the prefix /usr, so the install script sees the real prefix and
# puts the unit and the conffile in /lib/systemd/system and /etc.
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_SET_DESTDIR ON)
set(CPACK_STRIP_FILES ON)
set(CPACK_INSTALL_DEFAULT_DIRECTORY_PERMISSIONS
    OWNER_READ OWNER_WRITE OWNER_EXECUTE GROUP_READ GROUP_EXECUTE WORLD_READ WORLD_EXECUTE)
set(CPACK_OUTPUT_FILE_PREFIX ${PROJECT_BINARY_DIR}/package)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)  # overstep_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_MAINTAINER "${OVERSTEP_PACKAGE_MAINTAINER}")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)  # dpkg-shlibdeps: the libraries the binaries link
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, init-system-helpers (>= 1.52)")
set(CPACK_DEBIAN_COMPRESSION_TYPE gzip)  # the payload is mostly PNG and code: xz gains little, costs time
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_SOURCE_DIR}/packaging/debian/postinst ${PROJECT_SOURCE_DIR}/packaging/debian/prerm
    ${PROJECT_SOURCE_DIR}/packaging/debian/postrm ${PROJECT_SOURCE_DIR}/packaging/debian/conffiles)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
