#pragma once
// Where the checkout and the build tree are, for the tests, benchmarks and fuzz targets (the
// shipped configuration, scenes and recordings; the programs built next to them).
//
// The paths are compiled into one small object (build_paths.cpp, library overstep_build_paths)
// and into no other file: a compile definition holding an absolute path differs between two
// clones, and ccache (which rewrites path arguments relative to the checkout, not the values of
// -D definitions) then reused no object of another checkout — a fresh clone with a warm cache
// recompiled every test and benchmark file.
//
// The macros keep the names the test files use: std::string(OVERSTEP_SOURCE_DIR) + "/config".
namespace overstep::test {

const char* sourceDir();  ///< the checkout (PROJECT_SOURCE_DIR)
const char* binaryDir();  ///< the build tree (PROJECT_BINARY_DIR)
const char* udpPeer();    ///< the stand-alone UDP robot peer (tests/support/udp_peer.cpp); "" when not built

}  // namespace overstep::test

#define OVERSTEP_SOURCE_DIR (::overstep::test::sourceDir())
#define OVERSTEP_BINARY_DIR (::overstep::test::binaryDir())
#define OVERSTEP_UDP_PEER (::overstep::test::udpPeer())
