// The perception stage of overstepd: renders the simulated head camera (perception.source:
// head_camera — the scene of walking.scene seen from robot.yaml's camera frame at the walking
// stage's simulated posture), replays an RGB-D recording or reads a camera, at a fixed rate; runs
// the perception pipeline on its own thread (perception::PerceptionRunner) and publishes world
// snapshots (latest value wins) for the planner (StageLinks::snapshots: the walking stage plans on
// them). Built only with perception/ (OVERSTEP_HAVE_PERCEPTION); the sanitizer tree leaves it out.
#include "overstep/daemon/perception_stage.hpp"

#include <spdlog/spdlog.h>

#ifdef OVERSTEP_HAVE_PERCEPTION
#include <algorithm>
#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

#include "overstep/daemon/telemetry.hpp"
#include "overstep/model/data_path.hpp"
#include "overstep/model/robot.hpp"
#include "overstep/perception/pipeline.hpp"
#include "overstep/sim/head_camera.hpp"
#include "overstep/sim/scene.hpp"
#include "overstep/perception/source.hpp"
#include "overstep/perception/tum.hpp"
#include "overstep/web/metrics.hpp"
#endif

namespace overstep::daemon {

namespace fs = std::filesystem;

void addPerceptionSchema(Schema& s) {
  s.section("perception", "RGB-D perception: frames -> world snapshots (obstacles, step surfaces).");
  s.add(Key::boolean("perception.enabled", true).describe("Run the perception stage."));
  s.add(Key::string("perception.source", "head_camera")
            .describe("Frame source: head_camera (the simulated camera on the walking robot's head:\n"
                      "walking.scene rendered from walking.robot's camera frame at the simulated\n"
                      "posture, with the depth-noise model), a TUM RGB-D folder (tum:DIR or DIR;\n"
                      "camera poses from its groundtruth.txt), FILE.oni (oni:FILE), openni2 (the first\n"
                      "OpenNI2 camera) or openni2:URI (that device). A relative folder is looked up\n"
                      "next to this file, in $OVERSTEP_DATA_DIR, then in <prefix>/share/overstep\n"
                      "(which holds the bundled recording recordings/cluttered_course)."));
  s.add(Key::number("perception.rate", 30.0)
            .range(0.5, 240.0)
            .inUnit("Hz")
            .describe("Frame rate of the head camera and replay rate of a recording (a camera\n"
                      "delivers at its own rate)."));
  s.add(Key::number("perception.camera_scale", 1.0)
            .range(0.1, 1.0)
            .describe("head_camera: image size relative to robot.yaml's camera (same field of view);\n"
                      "smaller renders faster."));
  s.add(Key::boolean("perception.loop", true)
            .describe("Start a recording again from its first frame when it ends."));
  s.add(Key::string("perception.params", "")
            .describe("Pipeline parameters (YAML, see perception/pipeline.hpp); empty: defaults."));
}

#ifdef OVERSTEP_HAVE_PERCEPTION
namespace {

// Resolves the file or folder a source spec names through the data lookup (model/data_path.hpp)
// from the configuration file's directory; a camera (openni2, openni2:URI) is taken as it is.
// Returns the spec to open, or empty with the places tried.
std::string resolveSource(const Config& cfg, const std::string& spec, std::string& tried) {
  perception::SourceSpec s = perception::parseSourceSpec(spec);
  if (s.kind == perception::SourceKind::OpenNI2Device || s.target.empty()) return s.toString();
  const model::DataLookup found = model::lookupData(s.target, cfg.file().parent_path());
  tried = found.triedList();
  if (!found.found()) return {};
  s.target = found.path.string();
  return s.toString();
}

class PerceptionStage final : public Stage {
 public:
  ~PerceptionStage() override {
    if (hub_) hub_->detachPerception();
  }
  std::string_view name() const override { return "perception"; }

  void configure(const StageContext& ctx) override {
    const Config& c = ctx.config;
    const std::string spec = c.getString("perception.source");
    if (spec == "head_camera") {
      configureHeadCamera(ctx);
      configurePipeline(ctx);
      return;
    }
    std::string tried;
    const std::string resolved = resolveSource(c, spec, tried);
    if (resolved.empty()) {
      throw std::runtime_error("perception.source '" + spec + "' not found (looked in " + tried +
                               "); set perception.source to a recording folder (overstep render "
                               "makes one), a FILE.oni, openni2 (the first camera) or openni2:URI");
    }
    source_ = perception::makeSource(resolved);
    source_->open();  // throws with the reason (missing index, unreadable folder, no camera)
    if (const auto* tum = dynamic_cast<const perception::TumSource*>(source_.get())) {
      for (const auto& w : tum->warnings()) spdlog::warn("perception: {}", w);
      spdlog::info("perception: intrinsics from {}", tum->intrinsicsOrigin());
    }
    configurePipeline(ctx);
  }

  // The simulated head camera: the walking stage's scene and robot; the posture comes from the
  // walking stage's control loop through StageLinks::posture.
  void configureHeadCamera(const StageContext& ctx) {
    const Config& c = ctx.config;
    if (!ctx.links) throw std::runtime_error("perception.source head_camera: no walking stage to follow");
    const fs::path scene_file = model::findData(c.getString("walking.scene"), "walking.scene:", c.file().parent_path());
    scene_ = std::make_unique<sim::Scene>(sim::loadScene(scene_file));
    robot_ = std::make_unique<model::Model>(
        model::loadRobot(model::findRobotYaml(c.getString("walking.robot"), c.file().parent_path())));
    auto tap = std::make_shared<PostureTap>(robot_->nq(), 10);  // 100 Hz samples of q_M
    ctx.links->posture = tap;
    sim::HeadCameraOptions o = sim::headCameraOptions(*robot_, c.getDouble("perception.camera_scale"));
    o.rate = c.getDouble("perception.rate");
    source_ = std::make_unique<sim::HeadCamera>(
        *scene_, *robot_, [tap](Eigen::VectorXd& q, double& t) { return tap->read(q, t); }, o);
    source_->open();
  }

  void configurePipeline(const StageContext& ctx) {
    const Config& c = ctx.config;
    if (ctx.links) ctx.links->snapshots = &channel_;
    period_ = std::chrono::nanoseconds(
        static_cast<std::int64_t>(1e9 / c.getDouble("perception.rate")));
    loop_ = c.getBool("perception.loop");
    perception::PipelineParams params;
    if (const auto& pf = c.getString("perception.params"); !pf.empty()) {
      const fs::path p = model::findData(pf, "perception.params:", c.file().parent_path());
      params = perception::loadPipelineParams(p);  // throws "file:line:col: key: message"
    }
    pipeline_ = std::make_unique<perception::Pipeline>(params);
    spdlog::info("perception: source {} ({} frames), replay at {:.1f} Hz", source_->describe(),
                 source_->size(), c.getDouble("perception.rate"));

    auto& m = ctx.metrics;
    frames_ = &m.counter("overstep_perception_frames_total", "Frames delivered by the source");
    skipped_ = &m.counter("overstep_perception_frames_skipped_total",
                          "Frames the source skipped (malformed, missing, no pose)");
    snapshots_ = &m.counter("overstep_perception_snapshots_total", "World snapshots published");
    rewinds_ = &m.counter("overstep_perception_rewinds_total", "Times the recording restarted");
    failed_g_ = &m.gauge("overstep_perception_source_failed",
                         "1 once the frame source failed while running (camera lost); the stage is then not ready");
    obstacles_ = &m.gauge("overstep_perception_obstacles", "Obstacles in the latest snapshot");
    surfaces_ = &m.gauge("overstep_perception_surfaces", "Step surfaces in the latest snapshot");
    confirmations_ = &m.gauge("overstep_perception_confirmations",
                              "Obstacles confirmed (published) since the pipeline started");
    confirm_mean_ = &m.gauge("overstep_perception_confirmation_latency_mean_seconds",
                             "Mean time from an obstacle's first detection to its publication");
    confirm_max_ = &m.gauge("overstep_perception_confirmation_latency_max_seconds",
                            "Longest time from an obstacle's first detection to its publication");
    // Per obstacle, once when it is first published: capture time of its first detection to that
    // of the frame that confirmed it (tracking.confirm_hits detections).
    latency_ = &m.histogram("overstep_perception_confirmation_latency_seconds",
                            "Per obstacle: time from its first detection to its publication (capture times)",
                            web::exponentialBuckets(0.025, 1.5, 12));
    processing_ = &m.histogram("overstep_perception_frame_seconds",
                               "Pipeline time per frame (frame to world snapshot)",
                               web::exponentialBuckets(0.001, 1.6, 14));
    // dashboard: the latest snapshot and a decimated depth cloud (telemetry.hpp)
    preview_ = std::make_unique<DepthPreviewSlot>(static_cast<int>(c.getInt("dashboard.cloud_points")),
                                                  c.getDouble("dashboard.cloud_rate"));
    hub_ = ctx.telemetry;
    if (hub_) hub_->attachPerception({&channel_, preview_.get()});
  }

  void activate() override {
    runner_ = std::make_unique<perception::PerceptionRunner>(*pipeline_, channel_);
    runner_->start();
    stop_ = false;
    thread_ = std::thread([this] { run(); });
  }

  void deactivate() override {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
    if (runner_) runner_->stop();
    runner_.reset();
  }

  void shutdown() override {
    if (hub_) hub_->detachPerception();
    hub_ = nullptr;
    source_.reset();
    pipeline_.reset();
  }

  // Ready once a snapshot is out, until the source fails (a camera unplugged: the walking stage
  // then stands, see walk_stage.cpp's PerceptionWatch).
  bool ready() const override { return channel_.published() > 0 && !failed_.load(); }

  std::string status() const override {
    std::string r = "frames " + std::to_string(delivered_.load()) + ", snapshots " + std::to_string(channel_.published());
    if (failed_.load()) {
      std::lock_guard lk(error_mu_);
      r += ", source failed: " + error_;
    } else if (ended_.load()) {
      r += ", recording ended";
    }
    return r;
  }

  /// The snapshots, for the planner stage.
  perception::SnapshotChannel& channel() { return channel_; }

 private:
  void run() {
    using Clock = std::chrono::steady_clock;
    perception::RgbdFrame frame;
    auto next = Clock::now();
    std::uint64_t seen_version = 0, last_skipped = 0;
    while (!stop_.load(std::memory_order_acquire)) {
      const auto status = ended_ ? perception::SourceStatus::EndOfStream : source_->next(frame);
      const auto sk = source_->stats().skippedTotal();
      if (sk > last_skipped) skipped_->inc(sk - last_skipped), last_skipped = sk;
      if (status == perception::SourceStatus::Ok) {
        delivered_.fetch_add(1, std::memory_order_relaxed);
        frames_->inc();
        preview_->offer(frame);  // dashboard: decimated only while wanted, at most cloud_rate Hz
        runner_->input().push(frame);
      } else if (status == perception::SourceStatus::EndOfStream) {
        auto* tum = dynamic_cast<perception::TumSource*>(source_.get());
        if (loop_ && tum) {
          tum->rewind();
          rewinds_->inc();
          continue;
        }
        if (!ended_.exchange(true)) spdlog::info("perception: {} ended", source_->describe());
      } else if (scene_) {
        // The head camera has no posture yet (the walking stage's loop has not run): wait for it.
      } else {
        const std::string why = source_->stats().last_error;
        spdlog::error("perception: source failed: {}", why);
        {
          std::lock_guard lk(error_mu_);
          error_ = why.empty() ? "(no reason given)" : why;
        }
        failed_ = true;
        failed_g_->set(1);
        ended_ = true;
      }
      if (auto snap = channel_.latest(); snap && snap->version != seen_version) {
        seen_version = snap->version;
        snapshots_->inc();
        obstacles_->set(static_cast<double>(snap->obstacles.size()));
        surfaces_->set(static_cast<double>(snap->surfaces.size()));
        processing_->observe(snap->timing.total / 1000.0);
        confirmations_->set(static_cast<double>(snap->confirmations));
        if (snap->confirmations)
          confirm_mean_->set(snap->confirmation_latency_sum_s / static_cast<double>(snap->confirmations));
        confirm_max_->set(snap->confirmation_latency_max_s);
        observeNewlyPublished(*snap);
      }
      next += period_;
      const auto now = Clock::now();
      if (next < now) next = now;  // behind (slow pipeline or load): do not burst
      // Sleep in short slices so that deactivate() is prompt at any rate.
      while (!stop_.load(std::memory_order_acquire) && Clock::now() < next) {
        std::this_thread::sleep_for(std::min<Clock::duration>(next - Clock::now(),
                                                              std::chrono::milliseconds(20)));
      }
    }
  }

  // Each obstacle's latency, once: those of this snapshot not in the last one read (ids are never
  // reused; a reader that skips snapshots still sees every obstacle that stayed published).
  void observeNewlyPublished(const perception::WorldSnapshot& snap) {
    next_ids_.clear();
    for (const auto& info : snap.obstacle_info) {
      next_ids_.push_back(info.id);
      if (info.confirmed_ns <= 0 || std::binary_search(published_ids_.begin(), published_ids_.end(), info.id)) continue;
      latency_->observe(1e-9 * static_cast<double>(info.confirmed_ns - info.first_seen_ns));
    }
    std::sort(next_ids_.begin(), next_ids_.end());
    published_ids_.swap(next_ids_);
  }

  std::unique_ptr<sim::Scene> scene_;     // head camera: the world it renders
  std::unique_ptr<model::Model> robot_;   // head camera: the robot it sits on
  std::unique_ptr<perception::FrameSource> source_;
  std::unique_ptr<perception::Pipeline> pipeline_;
  std::unique_ptr<perception::PerceptionRunner> runner_;
  perception::SnapshotChannel channel_;
  std::unique_ptr<DepthPreviewSlot> preview_;
  TelemetryHub* hub_ = nullptr;
  std::thread thread_;
  std::atomic<bool> stop_{false}, ended_{false}, failed_{false};
  mutable std::mutex error_mu_;
  std::string error_;  ///< why the source failed (under error_mu_)
  std::atomic<std::uint64_t> delivered_{0};
  std::chrono::nanoseconds period_{33'333'333};
  bool loop_ = true;
  web::Counter *frames_ = nullptr, *skipped_ = nullptr, *snapshots_ = nullptr, *rewinds_ = nullptr;
  web::Gauge *obstacles_ = nullptr, *surfaces_ = nullptr, *failed_g_ = nullptr;
  web::Gauge *confirmations_ = nullptr, *confirm_mean_ = nullptr, *confirm_max_ = nullptr;
  web::Histogram* processing_ = nullptr;
  web::Histogram* latency_ = nullptr;
  std::vector<std::uint32_t> published_ids_, next_ids_;  ///< sorted ids of the last snapshot read
};

}  // namespace

StageFactory perceptionStageFactory() {
  return {"perception", addPerceptionSchema,
          [](const Config& c) { return c.getBool("perception.enabled"); },
          [](const Config&) -> std::unique_ptr<Stage> { return std::make_unique<PerceptionStage>(); }};
}

#else  // built without perception/ (the sanitizer tree): the section is accepted, the stage skipped

StageFactory perceptionStageFactory() {
  return {"perception", addPerceptionSchema,
          [](const Config& c) {
            if (c.getBool("perception.enabled")) {
              spdlog::warn("perception: this overstepd was built without perception/; the stage "
                           "does not run");
            }
            return false;
          },
          nullptr};
}

#endif  // OVERSTEP_HAVE_PERCEPTION

}  // namespace overstep::daemon
