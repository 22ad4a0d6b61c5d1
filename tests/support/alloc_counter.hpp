#pragma once
// Counts heap allocations made by the current thread while a scope is active. Every test binary
// links tests/support/alloc_counter.cpp, which sees every allocation: the C allocator (malloc,
// calloc, realloc, posix_memalign, aligned_alloc, memalign, valloc, pvalloc), operator new (it
// allocates through malloc) and therefore Eigen's dynamic matrices. tests/support/
// test_alloc_counter.cpp proves it for each of them.
//
//   overstep::test::AllocationCounter counter;
//   forwardKinematics(model, data, q);
//   EXPECT_EQ(counter.count(), 0);
#include <cstddef>

namespace overstep::test {

/// Number of heap allocations on this thread since program start (always counted).
std::size_t allocationsOnThisThread();
/// True in sanitizer builds, where the sanitizer's allocation hook counts instead of interposition.
bool allocationsCountedByHook();

class AllocationCounter {
 public:
  AllocationCounter() : start_(allocationsOnThisThread()) {}
  std::size_t count() const { return allocationsOnThisThread() - start_; }

 private:
  std::size_t start_;
};

}  // namespace overstep::test
