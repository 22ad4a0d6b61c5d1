// Self-test of the allocation counter, linked into every test binary: each binary proves that its
// "no allocation" assertions would see an allocation of each kind.
#include <gtest/gtest.h>

#include <Eigen/Core>

#include <cstdlib>
#include <memory>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "support/alloc_counter.hpp"

namespace {
using overstep::test::AllocationCounter;

// Keeps the compiler from eliding an allocation/free pair (it may for malloc and new).
template <class T>
void escape(T* p) {
  asm volatile("" : : "g"(p) : "memory");
}

TEST(AllocCounter, CountsTheCAllocator) {
  {
    AllocationCounter c;
    void* p = std::malloc(24);
    escape(p);
    std::free(p);
    EXPECT_EQ(c.count(), 1u) << "malloc";
  }
  {
    AllocationCounter c;
    void* p = std::calloc(3, 8);
    escape(p);
    std::free(p);
    EXPECT_EQ(c.count(), 1u) << "calloc";
  }
  {
    void* p = std::malloc(8);
    escape(p);
    AllocationCounter c;
    p = std::realloc(p, 4096);
    escape(p);
    EXPECT_EQ(c.count(), 1u) << "realloc";
    std::free(p);
  }
  {
    AllocationCounter c;
    void* p = nullptr;
    ASSERT_EQ(posix_memalign(&p, 64, 256), 0);
    escape(p);
    std::free(p);
    EXPECT_EQ(c.count(), 1u) << "posix_memalign";
  }
  {
    AllocationCounter c;
    void* p = std::aligned_alloc(64, 256);
    escape(p);
    std::free(p);
    EXPECT_EQ(c.count(), 1u) << "aligned_alloc";
  }
}

TEST(AllocCounter, CountsOperatorNewOnce) {
  AllocationCounter c;
  auto* a = new int(3);
  escape(a);
  delete a;
  auto* b = new double[16];
  escape(b);
  delete[] b;
  struct alignas(64) Wide {
    double v[8];
  };
  auto* w = new Wide();
  escape(w);
  delete w;
  EXPECT_EQ(c.count(), 3u);
}

TEST(AllocCounter, CountsAnEigenTemporary) {
  Eigen::VectorXd a = Eigen::VectorXd::LinSpaced(100, 0.0, 1.0);
  Eigen::MatrixXd m = Eigen::MatrixXd::Identity(100, 100);
  Eigen::VectorXd out(100);
  {
    AllocationCounter c;
    out.noalias() = m * a;  // no temporary: evaluated into the preallocated vector
    escape(out.data());
    EXPECT_EQ(c.count(), 0u);
  }
  {
    AllocationCounter c;
    // An Eigen temporary: the dynamic vector .eval() creates lives for this expression only and
    // is allocated with malloc (operator new is never involved).
    volatile double sum = (a + a).eval().sum();
    (void)sum;
    EXPECT_GE(c.count(), 1u);
  }
  {
    AllocationCounter c;
    out = m * a;  // without noalias() Eigen evaluates the product into a temporary first
    escape(out.data());
    EXPECT_GE(c.count(), 1u);
  }
}

TEST(AllocCounter, CountsContainersAndOnlyThisThread) {
  AllocationCounter c;
  std::vector<int> v;
  v.push_back(1);
  std::string s(100, 'x');
  escape(v.data());
  escape(s.data());
  EXPECT_GE(c.count(), 2u);
  const std::size_t before = c.count();
  std::size_t other = 0;
  std::thread t([&] {
    AllocationCounter oc;
    std::vector<double> big(1000);
    escape(big.data());
    other = oc.count();
  });
  t.join();
  EXPECT_GE(other, 1u);
  // std::thread allocates its state on this thread; the other thread's vector is not counted here.
  EXPECT_LE(c.count() - before, 2u);
}

}  // namespace
