#pragma once
// A small fixed pool of worker threads for the optimiser's parallel loops (paper §6 outlook:
// "rollouts of the line search, numeric p-gradients ... spread over several cores"): the trial
// rollouts of one line-search batch, the 2·np columns of a numeric parameter gradient.
//
// run(n, fn) calls fn(task, worker) for every task in [0, n) and returns when all are done. The
// calling thread takes part as worker 0; the pool's own threads are workers 1 .. size()−1, so a
// task can use per-worker workspace (one Shooting replica per worker). Tasks are handed out by an
// atomic counter; nothing is allocated per run or per task (fn is passed by reference, type-erased
// into a function pointer and a context pointer). An exception thrown by a task is rethrown by
// run() in the caller (the first one; the remaining tasks still run). One run at a time: run() is
// not reentrant and not to be called from two threads at once.
#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <mutex>
#include <thread>
#include <type_traits>
#include <vector>

namespace overstep::planning {

class ThreadPool {
 public:
  /// `workers` ≥ 1 in total, the caller included (workers − 1 threads are started). Throws
  /// std::invalid_argument for workers < 1.
  explicit ThreadPool(int workers);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  int size() const noexcept { return static_cast<int>(threads_.size()) + 1; }

  template <class F>
  void run(int tasks, F&& fn) {
    using Fn = std::remove_reference_t<F>;
    runErased(tasks, [](void* ctx, int task, int worker) { (*static_cast<Fn*>(ctx))(task, worker); },
              const_cast<void*>(static_cast<const void*>(&fn)));
  }

 private:
  using Erased = void (*)(void*, int, int);
  void runErased(int tasks, Erased fn, void* ctx);
  void work(int worker);       ///< takes tasks of the current run until none is left
  void loop(int worker);       ///< a pool thread's life

  std::vector<std::thread> threads_;
  std::mutex mutex_;
  std::condition_variable start_cv_, done_cv_;
  std::uint64_t generation_ = 0;  ///< incremented per run (guarded by mutex_)
  int busy_ = 0;                  ///< pool threads still inside the current run (guarded)
  bool stop_ = false;             ///< guarded
  Erased fn_ = nullptr;
  void* ctx_ = nullptr;
  int tasks_ = 0;
  std::atomic<int> next_{0};
  std::exception_ptr error_;      ///< first task exception of the run (guarded)
};

}  // namespace overstep::planning
