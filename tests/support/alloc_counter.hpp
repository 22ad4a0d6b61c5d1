#pragma once
// Counts heap allocations made by the current thread while a scope is active. Every test binary
// links tests/support/alloc_counter.cpp, which replaces the global operator new/delete.
//
//   overstep::test::AllocationCounter counter;
//   forwardKinematics(model, data, q);
//   EXPECT_EQ(counter.count(), 0);
#include <cstddef>

namespace overstep::test {

/// Number of operator-new calls on this thread since program start (always counted).
std::size_t allocationsOnThisThread();

class AllocationCounter {
 public:
  AllocationCounter() : start_(allocationsOnThisThread()) {}
  std::size_t count() const { return allocationsOnThisThread() - start_; }

 private:
  std::size_t start_;
};

}  // namespace overstep::test
