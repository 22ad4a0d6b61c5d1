// libFuzzer target: HTTP requests through the server's own parser and limits (parseRequest is
// what every connection runs on the bytes it receives). Any bytes give a request, "need more", or
// one of the documented answers; a parsed request is self-consistent.
#include <cstdint>
#include <cstdlib>
#include <string_view>

#include "overstep/web/http_server.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  namespace w = overstep::web;
  static const w::HttpLimits limits = [] {
    w::HttpLimits l;
    l.header_bytes = 4096;  // small, so that the limits are reached within max_len
    l.body_bytes = 8192;
    return l;
  }();
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  w::HttpRequest r;
  std::size_t used = 0;
  const unsigned status = w::parseRequest(bytes, limits, r, &used);
  if (used > size) std::abort();
  switch (status) {
    case 0: {
      if (r.method.empty() || r.target.empty()) std::abort();
      if (r.target.compare(0, r.path.size(), r.path) != 0) std::abort();
      if (r.body.size() > limits.body_bytes) std::abort();
      (void)r.header("host");
      // Pipelining: what follows is parsed the same way.
      w::HttpRequest next;
      (void)w::parseRequest(bytes.substr(used), limits, next);
      break;
    }
    case 1: case 400: case 413: case 431: break;
    default: std::abort();
  }
  return 0;
}
