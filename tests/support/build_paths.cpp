// The one object that holds the checkout's and the build tree's absolute paths (build_paths.hpp).
#include "support/build_paths.hpp"

namespace overstep::test {

const char* sourceDir() { return OVERSTEP_SOURCE_DIR_PATH; }
const char* binaryDir() { return OVERSTEP_BINARY_DIR_PATH; }
const char* udpPeer() {
#ifdef OVERSTEP_UDP_PEER_PATH
  return OVERSTEP_UDP_PEER_PATH;
#else
  return "";
#endif
}

}  // namespace overstep::test
