# Every external dependency, found once, with the Debian package that provides it named when it is
# missing. scripts/setup installs exactly these packages. Modules link only what they use.
include(FindPkgConfig)

function(_overstep_missing what pkg)
  message(FATAL_ERROR "overstep: ${what} not found. Install the Debian package '${pkg}' "
                      "(sudo scripts/setup installs every dependency).")
endfunction()

macro(overstep_find_cmake name pkg)
  find_package(${name} ${ARGN} QUIET)
  if(NOT ${name}_FOUND)
    _overstep_missing(${name} ${pkg})
  endif()
endmacro()

macro(overstep_find_pc prefix module pkg)
  pkg_check_modules(${prefix} QUIET IMPORTED_TARGET ${module})
  if(NOT ${prefix}_FOUND)
    _overstep_missing(${module} ${pkg})
  endif()
endmacro()

set(_mods ${OVERSTEP_MODULES})

# model/
overstep_find_cmake(Eigen3 libeigen3-dev 3.3 NO_MODULE)
overstep_find_cmake(urdfdom liburdfdom-dev)
overstep_find_cmake(yaml-cpp libyaml-cpp-dev)
overstep_find_cmake(fcl libfcl-dev)
overstep_find_cmake(spdlog libspdlog-dev)
overstep_find_cmake(nlohmann_json nlohmann-json3-dev)
overstep_find_cmake(Boost libboost-dev 1.74)
overstep_find_pc(SYSTEMD libsystemd libsystemd-dev)
# daemon/: the `overstep` command line (header-only argument parser)
overstep_find_cmake(CLI11 libcli11-dev CONFIG)

# sim/ (the camera renderer)
if("sim" IN_LIST _mods)
  overstep_find_cmake(embree libembree-dev 3)
  # the physics backend (sim/mujoco_robot.hpp): Debian 12 ships MuJoCo 2.2
  overstep_find_cmake(mujoco libmujoco-dev 2.2)
endif()

# perception/
if("perception" IN_LIST _mods)
  overstep_find_cmake(PCL libpcl-dev 1.12 COMPONENTS common features filters segmentation search kdtree sample_consensus)
  # The recordings' PNG images (perception/png.hpp): libpng, not OpenCV's imgcodecs, which on
  # Debian loads GDAL and ~120 more shared libraries into every program that links perception.
  overstep_find_cmake(PNG libpng-dev)
  overstep_find_cmake(octomap liboctomap-dev)
  pkg_check_modules(OPENNI2 QUIET IMPORTED_TARGET libopenni2)
  if(OPENNI2_FOUND)
    message(STATUS "overstep: OpenNI2 found, live camera source enabled")
  else()
    message(STATUS "overstep: OpenNI2 not found (libopenni2-dev), live camera source disabled")
  endif()
endif()

if(OVERSTEP_BUILD_TESTS)
  overstep_find_cmake(GTest libgtest-dev)
endif()
if(OVERSTEP_BUILD_BENCH AND NOT OVERSTEP_SANITIZE)
  overstep_find_cmake(benchmark libbenchmark-dev)
endif()
find_package(Threads REQUIRED)

# urdfdom's config exports plain variables on Debian; wrap them into one target.
if(NOT TARGET overstep::urdfdom)
  add_library(overstep::urdfdom INTERFACE IMPORTED)
  target_include_directories(overstep::urdfdom INTERFACE ${urdfdom_INCLUDE_DIRS})
  target_link_libraries(overstep::urdfdom INTERFACE ${urdfdom_LIBRARIES})
endif()
if(NOT TARGET overstep::octomap AND octomap_FOUND)
  add_library(overstep::octomap INTERFACE IMPORTED)
  target_include_directories(overstep::octomap INTERFACE ${OCTOMAP_INCLUDE_DIRS})
  target_link_libraries(overstep::octomap INTERFACE ${OCTOMAP_LIBRARIES})
endif()
