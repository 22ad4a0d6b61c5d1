#pragma once
// overstepd's heap: glibc malloc set up at start so that resident memory follows what is live
// instead of ratcheting up to the largest working set any thread ever had (issue 15's soak: RSS
// grew for minutes while the live heap did not).
//
//   arenas      at most kMallocArenas malloc arenas (glibc's default is 8 per core, one per thread
//               that allocates: the planner, perception, fusion, telemetry and HTTP threads each
//               kept the high-water mark of its own arena);
//   large       blocks of kMallocMmapThreshold bytes and more (walking patterns sampled at 1 kHz,
//               depth frames, clouds, dashboard frames) are mapped on their own and returned to the
//               system when freed — the threshold is fixed (glibc raises it by default after the
//               first such block is freed, after which large blocks stay in the arenas for good).
//
// The environment wins: MALLOC_ARENA_MAX, MALLOC_MMAP_THRESHOLD_ or a GLIBC_TUNABLES naming the
// same setting leaves that setting to glibc.
#include <cstddef>

namespace overstep::daemon {

inline constexpr int kMallocArenas = 2;
inline constexpr std::size_t kMallocMmapThreshold = 128 * 1024;

struct MallocSettings {
  int arena_max = 0;                 ///< 0: left to glibc (the environment's)
  std::size_t mmap_threshold = 0;    ///< 0: left to glibc
};

/// What overstepd sets, given the environment's MALLOC_ARENA_MAX, MALLOC_MMAP_THRESHOLD_ and
/// GLIBC_TUNABLES (nullptr: unset).
MallocSettings mallocSettingsFor(const char* arena_env, const char* mmap_env, const char* tunables);

/// Applies mallocSettingsFor(the environment) with mallopt(3). Call first in main, before any
/// thread. Returns what was applied.
MallocSettings configureMalloc();

}  // namespace overstep::daemon
