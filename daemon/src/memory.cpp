#include "overstep/daemon/memory.hpp"

#include <malloc.h>

#include <cstdlib>
#include <string_view>

namespace overstep::daemon {

MallocSettings mallocSettingsFor(const char* arena_env, const char* mmap_env, const char* tunables) {
  const std::string_view t = tunables ? tunables : "";
  MallocSettings s;
  if (!arena_env && t.find("glibc.malloc.arena_max") == std::string_view::npos) s.arena_max = kMallocArenas;
  if (!mmap_env && t.find("glibc.malloc.mmap_threshold") == std::string_view::npos)
    s.mmap_threshold = kMallocMmapThreshold;
  return s;
}

MallocSettings configureMalloc() {
  MallocSettings s = mallocSettingsFor(std::getenv("MALLOC_ARENA_MAX"), std::getenv("MALLOC_MMAP_THRESHOLD_"),
                                       std::getenv("GLIBC_TUNABLES"));
#if defined(__GLIBC__)
  if (s.arena_max > 0 && mallopt(M_ARENA_MAX, s.arena_max) != 1) s.arena_max = 0;
  // Setting the threshold also stops glibc's dynamic adjustment of it (and of the trim threshold).
  if (s.mmap_threshold > 0 && mallopt(M_MMAP_THRESHOLD, static_cast<int>(s.mmap_threshold)) != 1) s.mmap_threshold = 0;
#else
  s = {};
#endif
  return s;
}

}  // namespace overstep::daemon
