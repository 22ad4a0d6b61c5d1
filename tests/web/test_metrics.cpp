#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "overstep/web/metrics.hpp"
#include "support/alloc_counter.hpp"
#include "web/test_http.hpp"

using overstep::testing::parseExposition;
using namespace overstep::web;

TEST(Metrics, RendersValidExpositionWithAllTypes) {
  MetricsRegistry reg;
  reg.counter("steps_total", "Steps walked").inc(3);
  reg.counter("http_requests_total", "Requests", {{"code", "200"}}).inc(5);
  reg.counter("http_requests_total", "Requests", {{"code", "404"}}).inc();
  reg.gauge("temperature_celsius", "A gauge").set(-1.5);
  auto& h = reg.histogram("cycle_seconds", "Cycle time", {0.001, 0.002, 0.005});
  h.observe(0.0005);
  h.observe(0.002);  // on a bound: counted in that bucket (le)
  h.observe(0.004);
  h.observe(1.0);  // overflow

  const std::string text = reg.render();
  const auto e = parseExposition(text);
  ASSERT_TRUE(e.errors.empty()) << e.errors.front() << "\n" << text;
  EXPECT_EQ(e.type.at("steps_total"), "counter");
  EXPECT_EQ(e.type.at("temperature_celsius"), "gauge");
  EXPECT_EQ(e.type.at("cycle_seconds"), "histogram");
  EXPECT_EQ(e.help.at("steps_total"), "Steps walked");
  EXPECT_EQ(e.value("steps_total"), 3);
  EXPECT_EQ(e.value("http_requests_total", {{"code", "200"}}), 5);
  EXPECT_EQ(e.value("http_requests_total", {{"code", "404"}}), 1);
  EXPECT_EQ(e.value("temperature_celsius"), -1.5);
  EXPECT_EQ(e.value("cycle_seconds_bucket", {{"le", "0.001"}}), 1);
  EXPECT_EQ(e.value("cycle_seconds_bucket", {{"le", "0.002"}}), 2);
  EXPECT_EQ(e.value("cycle_seconds_bucket", {{"le", "0.005"}}), 3);
  EXPECT_EQ(e.value("cycle_seconds_bucket", {{"le", "+Inf"}}), 4);
  EXPECT_EQ(e.value("cycle_seconds_count"), 4);
  EXPECT_NEAR(e.value("cycle_seconds_sum"), 0.0005 + 0.002 + 0.004 + 1.0, 1e-12);
  // One HELP and one TYPE per family, even with several series.
  EXPECT_EQ(text.find("# TYPE http_requests_total"), text.rfind("# TYPE http_requests_total"));
}

TEST(Metrics, SameSeriesIsReturnedAgain) {
  MetricsRegistry reg;
  auto& a = reg.counter("x_total", "x", {{"k", "v"}});
  auto& b = reg.counter("x_total", "x", {{"k", "v"}});
  auto& c = reg.counter("x_total", "x", {{"k", "w"}});
  EXPECT_EQ(&a, &b);
  EXPECT_NE(&a, &c);
}

TEST(Metrics, RejectsBadNamesTypesAndBuckets) {
  MetricsRegistry reg;
  EXPECT_THROW(reg.counter("1bad", "x"), MetricsError);
  EXPECT_THROW(reg.counter("bad-name", "x"), MetricsError);
  EXPECT_THROW(reg.counter("ok_total", "x", {{"bad-label", "v"}}), MetricsError);
  EXPECT_THROW(reg.counter("ok_total", "x", {{"__reserved", "v"}}), MetricsError);
  reg.counter("clash", "x");
  EXPECT_THROW(reg.gauge("clash", "x"), MetricsError);
  EXPECT_THROW(reg.histogram("h", "x", {0.2, 0.1}), MetricsError);
  EXPECT_THROW(reg.histogram("h", "x", {0.1, NAN}), MetricsError);
  EXPECT_THROW(reg.histogram("h2", "x", {0.1}, {{"le", "1"}}), MetricsError);
  EXPECT_TRUE(parseExposition(reg.render()).errors.empty());
}

TEST(Metrics, EscapesLabelValuesAndHelp) {
  MetricsRegistry reg;
  reg.gauge("g", "help with \\ and\nnewline", {{"path", "a\"b\\c\nd"}}).set(1);
  const auto text = reg.render();
  EXPECT_NE(text.find(R"(g{path="a\"b\\c\nd"} 1)"), std::string::npos) << text;
  EXPECT_NE(text.find("# HELP g help with \\\\ and\\nnewline\n"), std::string::npos) << text;
  const auto e = parseExposition(text);
  ASSERT_TRUE(e.errors.empty()) << e.errors.front();
  EXPECT_EQ(e.value("g", {{"path", "a\"b\\c\nd"}}), 1);
}

TEST(Metrics, SpecialValues) {
  EXPECT_EQ(formatMetricValue(INFINITY), "+Inf");
  EXPECT_EQ(formatMetricValue(-INFINITY), "-Inf");
  EXPECT_EQ(formatMetricValue(NAN), "NaN");
  EXPECT_EQ(formatMetricValue(0.1), "0.1");
  EXPECT_EQ(formatMetricValue(1e-7), "1e-07");
}

TEST(Metrics, CollectorsRunBeforeRender) {
  MetricsRegistry reg;
  auto& g = reg.gauge("calls", "renders so far");
  int n = 0;
  const int id = reg.addCollector([&] { g.set(++n); });
  EXPECT_EQ(parseExposition(reg.render()).value("calls"), 1);
  EXPECT_EQ(parseExposition(reg.render()).value("calls"), 2);
  reg.removeCollector(id);
  EXPECT_EQ(parseExposition(reg.render()).value("calls"), 2);
}

TEST(Metrics, BucketHelpers) {
  EXPECT_EQ(linearBuckets(1, 2, 3), (std::vector<double>{1, 3, 5}));
  const auto e = exponentialBuckets(1e-6, 10, 3);
  ASSERT_EQ(e.size(), 3u);
  EXPECT_DOUBLE_EQ(e[0], 1e-6);
  EXPECT_DOUBLE_EQ(e[1], 1e-5);
  EXPECT_DOUBLE_EQ(e[2], 1e-4);
  EXPECT_THROW(linearBuckets(0, 0, 3), MetricsError);
  EXPECT_THROW(exponentialBuckets(0, 2, 3), MetricsError);
}

// The real-time thread only touches atomics: updates allocate nothing.
TEST(Metrics, UpdatesAllocateNothing) {
  MetricsRegistry reg;
  auto& c = reg.counter("c_total", "c");
  auto& g = reg.gauge("g", "g");
  auto& h = reg.histogram("h_seconds", "h", exponentialBuckets(1e-6, 2, 20));
  overstep::test::AllocationCounter allocs;
  for (int i = 0; i < 1000; ++i) {
    c.inc();
    g.set(i);
    g.add(0.5);
    h.observe(i * 1e-6);
  }
  EXPECT_EQ(allocs.count(), 0u);
  EXPECT_EQ(h.count(), 1000u);
}

// Writers on several threads while another renders: no update is lost, every render parses.
TEST(Metrics, ConcurrentWritersAndRenderer) {
  MetricsRegistry reg;
  auto& c = reg.counter("c_total", "c");
  auto& g = reg.gauge("g", "g");
  auto& h = reg.histogram("h", "h", linearBuckets(0, 10, 10));
  constexpr int kThreads = 4, kPerThread = 20000;
  std::vector<std::thread> ts;
  for (int t = 0; t < kThreads; ++t) {
    ts.emplace_back([&, t] {
      for (int i = 0; i < kPerThread; ++i) {
        c.inc();
        g.add(1.0);
        h.observe((i + t) % 100);
      }
    });
  }
  for (int r = 0; r < 20; ++r) {
    const auto e = parseExposition(reg.render());
    ASSERT_TRUE(e.errors.empty()) << e.errors.front();
  }
  for (auto& t : ts) t.join();
  const auto e = parseExposition(reg.render());
  EXPECT_EQ(e.value("c_total"), kThreads * kPerThread);
  EXPECT_EQ(e.value("g"), kThreads * kPerThread);
  EXPECT_EQ(e.value("h_count"), kThreads * kPerThread);
}
