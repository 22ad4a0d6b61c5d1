// Counts every heap allocation a test binary makes, per thread: the C allocator (malloc, calloc,
// realloc, posix_memalign, aligned_alloc, memalign, valloc, pvalloc) and therefore operator new,
// which libstdc++ implements with malloc, and Eigen's dynamic matrices, which call std::malloc
// (or posix_memalign) directly.
//
// Plain builds interpose the allocator: the executable defines the C allocation functions, so the
// dynamic linker resolves every call in the process (libstdc++, Eigen code, our libraries, other
// shared libraries) to these, which count and forward to glibc's implementation (__libc_*).
// Sanitizer builds keep the sanitizer's allocator (interposing it would break its bookkeeping) and
// count through its allocation hook instead, which it calls for every malloc-family call and every
// operator new.
#include "alloc_counter.hpp"

#include <cerrno>
#include <cstddef>
#include <cstdint>

#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
#define OVERSTEP_ALLOC_HOOKS 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer) || __has_feature(memory_sanitizer)
#define OVERSTEP_ALLOC_HOOKS 1
#endif
#endif

namespace {
// Static TLS in the executable: reading it never allocates (no lazy TLS block).
thread_local std::size_t g_allocations = 0;
inline void countOne() noexcept { ++g_allocations; }
}  // namespace

namespace overstep::test {
std::size_t allocationsOnThisThread() { return g_allocations; }
bool allocationsCountedByHook() {
#ifdef OVERSTEP_ALLOC_HOOKS
  return true;
#else
  return false;
#endif
}
}  // namespace overstep::test

#ifdef OVERSTEP_ALLOC_HOOKS
// The sanitizer runtime's hook interface (compiler-rt, in GCC's libasan and clang's alike). Its
// header, <sanitizer/allocator_interface.h>, ships with clang only, so the one function is
// declared here.
extern "C" int __sanitizer_install_malloc_and_free_hooks(void (*malloc_hook)(const volatile void*, std::size_t),
                                                         void (*free_hook)(const volatile void*));

namespace {
void onMalloc(const volatile void*, std::size_t) { countOne(); }
void onFree(const volatile void*) {}
struct InstallHooks {
  InstallHooks() { __sanitizer_install_malloc_and_free_hooks(onMalloc, onFree); }
} g_install;
}  // namespace

#else

extern "C" {
// glibc's own implementations (exported for exactly this purpose: allocators that wrap malloc).
void* __libc_malloc(std::size_t n);
void* __libc_calloc(std::size_t n, std::size_t size);
void* __libc_realloc(void* p, std::size_t n);
void* __libc_memalign(std::size_t align, std::size_t n);
void* __libc_valloc(std::size_t n);
void* __libc_pvalloc(std::size_t n);
void __libc_free(void* p);

void* malloc(std::size_t n) {
  countOne();
  return __libc_malloc(n);
}
void* calloc(std::size_t n, std::size_t size) {
  countOne();
  return __libc_calloc(n, size);
}
void* realloc(void* p, std::size_t n) {
  if (n != 0) countOne();  // realloc(p, 0) frees
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* memalign(std::size_t align, std::size_t n) {
  countOne();
  return __libc_memalign(align, n);
}
void* aligned_alloc(std::size_t align, std::size_t n) {
  countOne();
  return __libc_memalign(align, n);
}
int posix_memalign(void** out, std::size_t align, std::size_t n) {
  countOne();
  if (align < sizeof(void*) || (align & (align - 1)) != 0) return EINVAL;
  void* p = __libc_memalign(align, n);
  if (p == nullptr) return ENOMEM;
  *out = p;
  return 0;
}
void* valloc(std::size_t n) {
  countOne();
  return __libc_valloc(n);
}
void* pvalloc(std::size_t n) {
  countOne();
  return __libc_pvalloc(n);
}
}  // extern "C"

#endif
