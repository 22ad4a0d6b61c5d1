// Polling with a deadline, for tests that watch another thread or process.
#pragma once

#include <chrono>
#include <thread>

namespace overstep::test {

/// Polls `pred` every 5 ms until it holds (true) or `timeout` has passed (then one last look).
template <class Pred>
bool waitUntil(Pred pred, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return pred();
}

}  // namespace overstep::test
