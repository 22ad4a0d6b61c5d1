#include <spdlog/spdlog.h>

#include <chrono>

#include "overstep/daemon/stage.hpp"

namespace overstep::daemon {

const char* stateName(StageState s) {
  switch (s) {
    case StageState::Unconfigured:
      return "unconfigured";
    case StageState::Inactive:
      return "inactive";
    case StageState::Active:
      return "active";
    case StageState::Finalized:
      return "finalized";
    case StageState::Error:
      return "error";
  }
  return "?";
}

const char* stateName(DaemonState s) {
  switch (s) {
    case DaemonState::Unconfigured:
      return "unconfigured";
    case DaemonState::Configuring:
      return "configuring";
    case DaemonState::Inactive:
      return "inactive";
    case DaemonState::Activating:
      return "activating";
    case DaemonState::Active:
      return "active";
    case DaemonState::Deactivating:
      return "deactivating";
    case DaemonState::ShuttingDown:
      return "shutting_down";
    case DaemonState::Finalized:
      return "finalized";
  }
  return "?";
}

Lifecycle::Lifecycle() = default;

Lifecycle::~Lifecycle() {
  const auto s = state();
  if (s != DaemonState::Finalized && s != DaemonState::Unconfigured) {
    deactivate();
    shutdown();
  }
}

void Lifecycle::add(std::unique_ptr<Stage> stage) {
  if (!stage) throw std::invalid_argument("Lifecycle::add: null stage");
  std::lock_guard lk(mu_);
  for (const auto& e : entries_) {
    if (e.stage->name() == stage->name()) {
      throw std::invalid_argument("Lifecycle::add: two stages named '" +
                                  std::string(stage->name()) + "'");
    }
  }
  entries_.push_back({std::move(stage), {}});
}

std::size_t Lifecycle::size() const {
  std::lock_guard lk(mu_);
  return entries_.size();
}

void Lifecycle::setState(DaemonState s) {
  const auto old = state_.exchange(s, std::memory_order_acq_rel);
  if (old != s) spdlog::info("lifecycle: {} -> {}", stateName(old), stateName(s));
}

// Runs one transition of stage i, logging it with its duration. Returns false when it threw.
bool Lifecycle::transition(std::size_t i, const char* what, StageState from_required, StageState to,
                           void (Stage::*fn)()) {
  Stage& st = *entries_[i].stage;
  const StageState from = st.state();
  if (from != from_required) return from == to;  // nothing to do (or already failed)
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (st.*fn)();
  } catch (const std::exception& e) {
    {
      std::lock_guard lk(mu_);
      entries_[i].error = std::string(what) + " failed: " + e.what();
    }
    st.state_.store(StageState::Error, std::memory_order_release);
    spdlog::error("stage '{}': {} failed: {}", st.name(), what, e.what());
    return false;
  }
  st.state_.store(to, std::memory_order_release);
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("stage '{}': {} ({} -> {}) in {:.1f} ms", st.name(), what, stateName(from),
               stateName(to), ms);
  if (to == StageState::Inactive && from == StageState::Active && ms > 500.0) {
    spdlog::warn("stage '{}': deactivate took {:.0f} ms (shutdown must finish within 2 s)",
                 st.name(), ms);
  }
  return true;
}


bool Lifecycle::configure(const StageContext& ctx) {
  setState(DaemonState::Configuring);
  bool ok = true;
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    Stage& st = *entries_[i].stage;
    if (st.state() != StageState::Unconfigured) continue;
    const auto t0 = std::chrono::steady_clock::now();
    try {
      st.configure(ctx);
    } catch (const std::exception& e) {
      {
        std::lock_guard lk(mu_);
        entries_[i].error = std::string("configure failed: ") + e.what();
      }
      st.state_.store(StageState::Error, std::memory_order_release);
      spdlog::error("stage '{}': configure failed: {}", st.name(), e.what());
      ok = false;
      continue;
    }
    st.state_.store(StageState::Inactive, std::memory_order_release);
    spdlog::info("stage '{}': configure (unconfigured -> inactive) in {:.1f} ms", st.name(),
                 std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0)
                     .count());
  }
  setState(DaemonState::Inactive);
  return ok;
}

bool Lifecycle::activate() {
  setState(DaemonState::Activating);
  bool ok = true;
  for (std::size_t i = 0; i < entries_.size(); ++i) {
    if (entries_[i].stage->state() == StageState::Error) {
      ok = false;
      continue;
    }
    ok = transition(i, "activate", StageState::Inactive, StageState::Active, &Stage::activate) && ok;
  }
  setState(DaemonState::Active);
  return ok;
}

void Lifecycle::deactivate() {
  setState(DaemonState::Deactivating);
  for (std::size_t i = entries_.size(); i-- > 0;) {
    transition(i, "deactivate", StageState::Active, StageState::Inactive, &Stage::deactivate);
  }
  setState(DaemonState::Inactive);
}

void Lifecycle::shutdown() {
  setState(DaemonState::ShuttingDown);
  for (std::size_t i = entries_.size(); i-- > 0;) {
    Stage& st = *entries_[i].stage;
    const StageState s = st.state();
    if (s == StageState::Finalized || s == StageState::Unconfigured) {
      st.state_.store(StageState::Finalized, std::memory_order_release);
      continue;
    }
    if (s == StageState::Active) {
      transition(i, "deactivate", StageState::Active, StageState::Inactive, &Stage::deactivate);
    }
    // A stage in error may hold resources from a partial configure: give it its shutdown too.
    try {
      st.shutdown();
      spdlog::info("stage '{}': shutdown ({} -> finalized)", st.name(), stateName(s));
    } catch (const std::exception& e) {
      spdlog::error("stage '{}': shutdown failed: {}", st.name(), e.what());
    }
    st.state_.store(StageState::Finalized, std::memory_order_release);
  }
  setState(DaemonState::Finalized);
}

void Lifecycle::reload(const Config& config, const std::vector<std::string>& changed) {
  for (auto& e : entries_) {
    const auto s = e.stage->state();
    if (s == StageState::Error || s == StageState::Finalized) continue;
    try {
      e.stage->reload(config, changed);
    } catch (const std::exception& ex) {
      spdlog::error("stage '{}': reload failed: {} (keeps its previous settings)", e.stage->name(),
                    ex.what());
    }
  }
}

bool Lifecycle::ready() const {
  if (state() != DaemonState::Active) return false;
  std::lock_guard lk(mu_);
  for (const auto& e : entries_) {
    if (e.stage->state() != StageState::Active || !e.stage->ready()) return false;
  }
  return true;
}

bool Lifecycle::live(std::string* why) const {
  std::lock_guard lk(mu_);
  for (const auto& e : entries_) {
    if (e.stage->state() != StageState::Active) continue;
    std::string reason;
    if (!e.stage->live(&reason)) {
      if (why) *why = "stage '" + std::string(e.stage->name()) + "': " + reason;
      return false;
    }
  }
  return true;
}

std::vector<Lifecycle::StageInfo> Lifecycle::snapshot() const {
  std::lock_guard lk(mu_);
  std::vector<StageInfo> out;
  out.reserve(entries_.size());
  for (const auto& e : entries_) {
    const auto s = e.stage->state();
    out.push_back({std::string(e.stage->name()), s, s == StageState::Active && e.stage->ready(),
                   e.error, e.stage->status()});
  }
  return out;
}

}  // namespace overstep::daemon
