#include <gtest/gtest.h>

#include <memory>
#include <string>
#include <vector>

#include "overstep/daemon/daemon_schema.hpp"
#include "overstep/daemon/stage.hpp"
#include "overstep/web/metrics.hpp"

using namespace overstep::daemon;

namespace {

// A stage that records every call into a shared journal and can be told to fail one transition.
class RecordingStage : public Stage {
 public:
  RecordingStage(std::string name, std::vector<std::string>& journal, std::string fail_in = {})
      : name_(std::move(name)), journal_(journal), fail_in_(std::move(fail_in)) {}
  std::string_view name() const override { return name_; }
  void configure(const StageContext& ctx) override {
    step("configure");
    counter_ = &ctx.metrics.counter("test_configured_total", "configures", {{"stage", name_}});
    counter_->inc();
  }
  void activate() override { step("activate"); }
  void deactivate() override { step("deactivate"); }
  void shutdown() override { step("shutdown"); }
  void reload(const Config& c, const std::vector<std::string>& changed) override {
    journal_.push_back(name_ + ".reload:" + c.getString("log.level") + ":" +
                       std::to_string(changed.size()));
  }
  bool ready() const override { return ready_; }
  std::string status() const override { return "status of " + name_; }
  bool ready_ = true;

 private:
  void step(const std::string& what) {
    journal_.push_back(name_ + "." + what);
    if (what == fail_in_) throw std::runtime_error(name_ + " cannot " + what + ": data missing");
  }
  std::string name_;
  std::vector<std::string>& journal_;
  std::string fail_in_;
  overstep::web::Counter* counter_ = nullptr;
};

struct Fixture {
  Config config = Config::defaults(overstepdSchema());
  overstep::web::MetricsRegistry metrics;
  RealtimeSettings rt;
  StageContext ctx{config, metrics, rt};
  std::vector<std::string> journal;
};

}  // namespace

TEST(Lifecycle, TransitionsRunInOrderAndStopInReverse) {
  Fixture f;
  {
    Lifecycle lc;
    auto* a = new RecordingStage("a", f.journal);
    lc.add(std::unique_ptr<Stage>(a));
    lc.add(std::make_unique<RecordingStage>("b", f.journal));
    EXPECT_EQ(lc.state(), DaemonState::Unconfigured);
    EXPECT_FALSE(lc.ready());
    EXPECT_TRUE(lc.configure(f.ctx));
    EXPECT_EQ(a->state(), StageState::Inactive);
    EXPECT_FALSE(lc.ready());
    EXPECT_TRUE(lc.activate());
    EXPECT_EQ(a->state(), StageState::Active);
    EXPECT_EQ(lc.state(), DaemonState::Active);
    EXPECT_TRUE(lc.ready());
    a->ready_ = false;  // active but not yet producing
    EXPECT_FALSE(lc.ready());
    a->ready_ = true;
    lc.deactivate();
    EXPECT_EQ(a->state(), StageState::Inactive);
    EXPECT_FALSE(lc.ready());
    lc.shutdown();
    EXPECT_EQ(a->state(), StageState::Finalized);
    EXPECT_EQ(lc.state(), DaemonState::Finalized);
  }
  EXPECT_EQ(f.journal, (std::vector<std::string>{"a.configure", "b.configure", "a.activate",
                                                 "b.activate", "b.deactivate", "a.deactivate",
                                                 "b.shutdown", "a.shutdown"}));
  EXPECT_EQ(f.metrics.counter("test_configured_total", "", {{"stage", "a"}}).value(), 1u);
}

TEST(Lifecycle, AFailingStageIsLeftInErrorAndTheOthersCarryOn) {
  Fixture f;
  Lifecycle lc;
  lc.add(std::make_unique<RecordingStage>("perception", f.journal, "configure"));
  lc.add(std::make_unique<RecordingStage>("planner", f.journal));
  EXPECT_FALSE(lc.configure(f.ctx));
  EXPECT_FALSE(lc.activate());
  const auto snap = lc.snapshot();
  ASSERT_EQ(snap.size(), 2u);
  EXPECT_EQ(snap[0].state, StageState::Error);
  EXPECT_FALSE(snap[0].ready);
  EXPECT_NE(snap[0].error.find("configure failed: perception cannot configure: data missing"),
            std::string::npos)
      << snap[0].error;
  EXPECT_EQ(snap[1].state, StageState::Active);
  EXPECT_TRUE(snap[1].ready);
  EXPECT_EQ(snap[1].status, "status of planner");
  EXPECT_FALSE(lc.ready());  // not every configured stage is active
  lc.shutdown();
  // The failed stage still gets its shutdown (it may hold resources from a partial configure).
  EXPECT_EQ(f.journal, (std::vector<std::string>{"perception.configure", "planner.configure",
                                                 "planner.activate", "planner.deactivate",
                                                 "planner.shutdown", "perception.shutdown"}));
}

TEST(Lifecycle, ActivateFailureIsReported) {
  Fixture f;
  Lifecycle lc;
  lc.add(std::make_unique<RecordingStage>("control", f.journal, "activate"));
  EXPECT_TRUE(lc.configure(f.ctx));
  EXPECT_FALSE(lc.activate());
  EXPECT_EQ(lc.snapshot()[0].state, StageState::Error);
  EXPECT_NE(lc.snapshot()[0].error.find("activate failed"), std::string::npos);
  EXPECT_FALSE(lc.ready());
}

TEST(Lifecycle, NoStagesIsReadyOnceActive) {
  Fixture f;
  Lifecycle lc;
  EXPECT_FALSE(lc.ready());
  lc.configure(f.ctx);
  lc.activate();
  EXPECT_TRUE(lc.ready());
  lc.deactivate();
  EXPECT_FALSE(lc.ready());
}

TEST(Lifecycle, ReloadReachesRunningStagesOnly) {
  Fixture f;
  Lifecycle lc;
  lc.add(std::make_unique<RecordingStage>("bad", f.journal, "configure"));
  lc.add(std::make_unique<RecordingStage>("good", f.journal));
  lc.configure(f.ctx);
  lc.activate();
  const Config next = parseConfig(overstepdSchema(), "log:\n  level: debug\n", "x.yaml");
  lc.reload(next, f.config.changedKeys(next));
  EXPECT_EQ(f.journal.back(), "good.reload:debug:1");
  EXPECT_EQ(std::count(f.journal.begin(), f.journal.end(), "bad.reload:debug:1"), 0);
}

TEST(Lifecycle, DuplicateStageNamesAreRejected) {
  Fixture f;
  Lifecycle lc;
  lc.add(std::make_unique<RecordingStage>("x", f.journal));
  EXPECT_THROW(lc.add(std::make_unique<RecordingStage>("x", f.journal)), std::invalid_argument);
  EXPECT_THROW(lc.add(nullptr), std::invalid_argument);
}

TEST(Lifecycle, DestructorStopsWhatIsStillRunning) {
  Fixture f;
  {
    Lifecycle lc;
    lc.add(std::make_unique<RecordingStage>("s", f.journal));
    lc.configure(f.ctx);
    lc.activate();
  }
  EXPECT_EQ(f.journal, (std::vector<std::string>{"s.configure", "s.activate", "s.deactivate",
                                                 "s.shutdown"}));
}

TEST(Lifecycle, StateNames) {
  EXPECT_STREQ(stateName(StageState::Active), "active");
  EXPECT_STREQ(stateName(DaemonState::ShuttingDown), "shutting_down");
}
