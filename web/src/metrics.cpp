#include "overstep/web/metrics.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <map>

namespace overstep::web {

// ---- Histogram -----------------------------------------------------------------------------------

Histogram::Histogram(std::vector<double> upper_bounds) : bounds_(std::move(upper_bounds)) {
  if (!bounds_.empty() && std::isinf(bounds_.back()) && bounds_.back() > 0) bounds_.pop_back();
  for (std::size_t i = 0; i < bounds_.size(); ++i) {
    if (!std::isfinite(bounds_[i])) throw MetricsError("histogram bucket bounds must be finite");
    if (i > 0 && !(bounds_[i] > bounds_[i - 1])) {
      throw MetricsError("histogram bucket bounds must be strictly increasing");
    }
  }
  counts_ = std::make_unique<std::atomic<std::uint64_t>[]>(bounds_.size() + 1);
  for (std::size_t i = 0; i <= bounds_.size(); ++i) counts_[i].store(0, std::memory_order_relaxed);
}

void Histogram::observe(double v) noexcept {
  // First bucket whose upper bound is >= v (Prometheus buckets are "less than or equal").
  const auto it = std::lower_bound(bounds_.begin(), bounds_.end(), v);
  const auto idx = static_cast<std::size_t>(it - bounds_.begin());
  counts_[idx].fetch_add(1, std::memory_order_relaxed);
  double cur = sum_.load(std::memory_order_relaxed);
  while (!sum_.compare_exchange_weak(cur, cur + v, std::memory_order_relaxed)) {
  }
}

std::uint64_t Histogram::count() const noexcept {
  std::uint64_t n = 0;
  for (std::size_t i = 0; i <= bounds_.size(); ++i) n += counts_[i].load(std::memory_order_relaxed);
  return n;
}

std::vector<double> linearBuckets(double start, double width, std::size_t count) {
  if (!(width > 0)) throw MetricsError("linearBuckets: width must be > 0");
  std::vector<double> b(count);
  for (std::size_t i = 0; i < count; ++i) b[i] = start + width * static_cast<double>(i);
  return b;
}

std::vector<double> exponentialBuckets(double start, double factor, std::size_t count) {
  if (!(start > 0) || !(factor > 1)) {
    throw MetricsError("exponentialBuckets: start must be > 0 and factor > 1");
  }
  std::vector<double> b(count);
  double v = start;
  for (std::size_t i = 0; i < count; ++i, v *= factor) b[i] = v;
  return b;
}

// ---- formatting ----------------------------------------------------------------------------------

std::string formatMetricValue(double v) {
  if (std::isnan(v)) return "NaN";
  if (std::isinf(v)) return v > 0 ? "+Inf" : "-Inf";
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}

std::string escapeLabelValue(std::string_view v) {
  std::string out;
  out.reserve(v.size());
  for (char c : v) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '"') {
      out += "\\\"";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

static std::string escapeHelp(std::string_view v) {
  std::string out;
  for (char c : v) {
    if (c == '\\') {
      out += "\\\\";
    } else if (c == '\n') {
      out += "\\n";
    } else {
      out += c;
    }
  }
  return out;
}

static bool isAlpha(char c) { return (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z'); }
static bool isDigit(char c) { return c >= '0' && c <= '9'; }

bool validMetricName(std::string_view n) {
  if (n.empty()) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    if (!(isAlpha(c) || c == '_' || c == ':' || (i > 0 && isDigit(c)))) return false;
  }
  return true;
}

bool validLabelName(std::string_view n) {
  if (n.empty() || n.starts_with("__")) return false;
  for (std::size_t i = 0; i < n.size(); ++i) {
    const char c = n[i];
    if (!(isAlpha(c) || c == '_' || (i > 0 && isDigit(c)))) return false;
  }
  return true;
}

// ---- registry ------------------------------------------------------------------------------------

namespace {
enum class Kind { Counter, Gauge, Histogram };

const char* kindName(Kind k) {
  switch (k) {
    case Kind::Counter:
      return "counter";
    case Kind::Gauge:
      return "gauge";
    case Kind::Histogram:
      return "histogram";
  }
  return "untyped";
}

struct Series {
  Labels labels;
  std::unique_ptr<Counter> counter;
  std::unique_ptr<Gauge> gauge;
  std::unique_ptr<Histogram> histogram;
};

struct Family {
  std::string name;
  std::string help;
  Kind kind;
  std::vector<std::unique_ptr<Series>> series;
};

std::string labelText(const Labels& labels, std::string_view extra_name = {},
                      std::string_view extra_value = {}) {
  if (labels.empty() && extra_name.empty()) return {};
  std::string s = "{";
  bool first = true;
  for (const auto& [k, v] : labels) {
    if (!first) s += ',';
    first = false;
    s += k;
    s += "=\"";
    s += escapeLabelValue(v);
    s += '"';
  }
  if (!extra_name.empty()) {
    if (!first) s += ',';
    s += extra_name;
    s += "=\"";
    s += extra_value;
    s += '"';
  }
  s += '}';
  return s;
}
}  // namespace

struct MetricsRegistry::Impl {
  mutable std::mutex mu;
  std::vector<std::unique_ptr<Family>> families;  // in registration order
  std::map<std::string, Family*, std::less<>> by_name;
  std::map<int, std::function<void()>> collectors;
  int next_collector = 1;

  Series& get(std::string_view name, std::string_view help, Kind kind, const Labels& labels) {
    if (!validMetricName(name)) throw MetricsError("invalid metric name '" + std::string(name) + "'");
    for (const auto& [k, v] : labels) {
      if (!validLabelName(k) || (kind == Kind::Histogram && k == "le")) {
        throw MetricsError("invalid label name '" + k + "' on metric '" + std::string(name) + "'");
      }
    }
    Family* fam = nullptr;
    if (auto it = by_name.find(name); it != by_name.end()) {
      fam = it->second;
      if (fam->kind != kind) {
        throw MetricsError("metric '" + std::string(name) + "' is already registered as a " +
                           kindName(fam->kind));
      }
    } else {
      auto f = std::make_unique<Family>();
      f->name = std::string(name);
      f->help = std::string(help);
      f->kind = kind;
      fam = f.get();
      by_name.emplace(f->name, fam);
      families.push_back(std::move(f));
    }
    for (auto& s : fam->series) {
      if (s->labels == labels) return *s;
    }
    auto s = std::make_unique<Series>();
    s->labels = labels;
    fam->series.push_back(std::move(s));
    return *fam->series.back();
  }
};

MetricsRegistry::MetricsRegistry() : impl_(std::make_unique<Impl>()) {}
MetricsRegistry::~MetricsRegistry() = default;

Counter& MetricsRegistry::counter(std::string_view name, std::string_view help,
                                  const Labels& labels) {
  std::lock_guard lk(impl_->mu);
  auto& s = impl_->get(name, help, Kind::Counter, labels);
  if (!s.counter) s.counter = std::make_unique<Counter>();
  return *s.counter;
}

Gauge& MetricsRegistry::gauge(std::string_view name, std::string_view help, const Labels& labels) {
  std::lock_guard lk(impl_->mu);
  auto& s = impl_->get(name, help, Kind::Gauge, labels);
  if (!s.gauge) s.gauge = std::make_unique<Gauge>();
  return *s.gauge;
}

Histogram& MetricsRegistry::histogram(std::string_view name, std::string_view help,
                                      std::vector<double> upper_bounds, const Labels& labels) {
  auto h = std::make_unique<Histogram>(std::move(upper_bounds));  // validates outside the lock
  std::lock_guard lk(impl_->mu);
  auto& s = impl_->get(name, help, Kind::Histogram, labels);
  if (!s.histogram) s.histogram = std::move(h);
  return *s.histogram;
}

int MetricsRegistry::addCollector(std::function<void()> fn) {
  std::lock_guard lk(impl_->mu);
  const int id = impl_->next_collector++;
  impl_->collectors.emplace(id, std::move(fn));
  return id;
}

void MetricsRegistry::removeCollector(int id) {
  std::lock_guard lk(impl_->mu);
  impl_->collectors.erase(id);
}

std::string MetricsRegistry::render() const {
  std::lock_guard lk(impl_->mu);
  for (auto& [id, fn] : impl_->collectors) fn();
  std::string out;
  out.reserve(4096);
  for (const auto& f : impl_->families) {
    out += "# HELP " + f->name + ' ' + escapeHelp(f->help) + '\n';
    out += "# TYPE " + f->name + ' ' + kindName(f->kind) + '\n';
    for (const auto& s : f->series) {
      switch (f->kind) {
        case Kind::Counter:
          out += f->name + labelText(s->labels) + ' ' + std::to_string(s->counter->value()) + '\n';
          break;
        case Kind::Gauge:
          out += f->name + labelText(s->labels) + ' ' + formatMetricValue(s->gauge->value()) + '\n';
          break;
        case Kind::Histogram: {
          const Histogram& h = *s->histogram;
          std::uint64_t cum = 0;
          for (std::size_t i = 0; i < h.bounds().size(); ++i) {
            cum += h.bucketCount(i);
            out += f->name + "_bucket" +
                   labelText(s->labels, "le", formatMetricValue(h.bounds()[i])) + ' ' +
                   std::to_string(cum) + '\n';
          }
          cum += h.bucketCount(h.bounds().size());
          // _count is the +Inf bucket, so the exposition is consistent even while writers run.
          out += f->name + "_bucket" + labelText(s->labels, "le", "+Inf") + ' ' +
                 std::to_string(cum) + '\n';
          out += f->name + "_sum" + labelText(s->labels) + ' ' + formatMetricValue(h.sum()) + '\n';
          out += f->name + "_count" + labelText(s->labels) + ' ' + std::to_string(cum) + '\n';
          break;
        }
      }
    }
  }
  return out;
}

}  // namespace overstep::web
