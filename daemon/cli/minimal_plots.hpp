#pragma once
// Figures of the minimal scenario shared by `overstep minimal --svg` and `overstep reproduce`.
#include <string>
#include <vector>

#include "overstep/planning/minimal_scenario.hpp"
#include "overstep/viz/svg.hpp"

namespace overstep::cli {

/// Fig. 6: the running cost L(t) of each method's trajectory over time.
inline viz::svg::LinePlot minimalCostPlot(const planning::MinimalScenarioConfig& cfg,
                                          const std::vector<planning::MethodResult>& results,
                                          const std::string& title) {
  viz::svg::LinePlot plot(title, "t [s]", "L(t)");
  for (const auto& r : results) {
    viz::svg::Series s;
    s.name = planning::methodName(r.method);
    for (Eigen::Index k = 0; k < r.trajectory.running.size(); ++k) {
      s.x.push_back(cfg.times.front() + cfg.dt * static_cast<double>(k));
      s.y.push_back(r.trajectory.running(k));
    }
    plot.add(std::move(s));
  }
  return plot;
}

}  // namespace overstep::cli
