#pragma once
// A small Prometheus metrics registry (text exposition format 0.0.4).
//
// Registration (name, help, labels, buckets) takes a mutex and may allocate: do it at configuration
// time. The returned references stay valid for the registry's lifetime; updating them is lock-free
// and allocation-free (relaxed atomics only), so a real-time thread may hold a Counter&, Gauge& or
// Histogram& and write to it every cycle. Rendering (GET /metrics) takes the registry mutex and reads
// the atomics; it never blocks a writer.
#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace overstep::web {

/// Label set of one series, in the order given at registration: {{"code", "200"}}.
using Labels = std::vector<std::pair<std::string, std::string>>;

/// Thrown at registration for invalid names, label names, buckets or a type clash.
class MetricsError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// Monotonic counter (integer increments: events, cycles, bytes).
class Counter {
 public:
  void inc(std::uint64_t n = 1) noexcept { v_.fetch_add(n, std::memory_order_relaxed); }
  std::uint64_t value() const noexcept { return v_.load(std::memory_order_relaxed); }

 private:
  std::atomic<std::uint64_t> v_{0};
};

/// A value that goes up and down.
class Gauge {
 public:
  void set(double v) noexcept { v_.store(v, std::memory_order_relaxed); }
  void add(double d) noexcept {
    double cur = v_.load(std::memory_order_relaxed);
    while (!v_.compare_exchange_weak(cur, cur + d, std::memory_order_relaxed)) {
    }
  }
  double value() const noexcept { return v_.load(std::memory_order_relaxed); }

 private:
  std::atomic<double> v_{0.0};
};

/// Histogram with fixed upper bounds chosen at registration. observe() is a binary search over the
/// bounds plus three relaxed atomic updates: no lock, no allocation.
class Histogram {
 public:
  explicit Histogram(std::vector<double> upper_bounds);
  void observe(double v) noexcept;
  /// Upper bounds without +Inf.
  const std::vector<double>& bounds() const noexcept { return bounds_; }
  /// Per-bucket (non-cumulative) counts; index bounds().size() is the +Inf overflow bucket.
  std::uint64_t bucketCount(std::size_t i) const noexcept {
    return counts_[i].load(std::memory_order_relaxed);
  }
  double sum() const noexcept { return sum_.load(std::memory_order_relaxed); }
  std::uint64_t count() const noexcept;

 private:
  std::vector<double> bounds_;
  std::unique_ptr<std::atomic<std::uint64_t>[]> counts_;
  std::atomic<double> sum_{0.0};
};

/// Bucket helpers.
std::vector<double> linearBuckets(double start, double width, std::size_t count);
std::vector<double> exponentialBuckets(double start, double factor, std::size_t count);

class MetricsRegistry {
 public:
  MetricsRegistry();
  ~MetricsRegistry();
  MetricsRegistry(const MetricsRegistry&) = delete;
  MetricsRegistry& operator=(const MetricsRegistry&) = delete;

  /// Get or create the series `name{labels}`. Registering an existing series returns the same
  /// object (so a stage that is reconfigured re-obtains its figures). The help text and type of a
  /// family are fixed by its first registration; a different type is a MetricsError.
  Counter& counter(std::string_view name, std::string_view help, const Labels& labels = {});
  Gauge& gauge(std::string_view name, std::string_view help, const Labels& labels = {});
  Histogram& histogram(std::string_view name, std::string_view help,
                       std::vector<double> upper_bounds, const Labels& labels = {});

  /// Called (under the registry mutex, on the rendering thread) before every render, to refresh
  /// derived gauges such as uptime. Returns an id for removeCollector().
  int addCollector(std::function<void()> fn);
  void removeCollector(int id);

  /// The whole registry in Prometheus text format 0.0.4.
  std::string render() const;

  static constexpr std::string_view kContentType = "text/plain; version=0.0.4; charset=utf-8";

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Formats a sample value the way Prometheus expects (+Inf, -Inf, NaN, shortest round-trip).
std::string formatMetricValue(double v);
/// Escapes a label value (backslash, double quote, newline).
std::string escapeLabelValue(std::string_view v);
bool validMetricName(std::string_view name);
bool validLabelName(std::string_view name);

}  // namespace overstep::web
