#pragma once
// Predictive kinematic optimisation of one step of the humanoid (paper §4.2, §4.3, Algorithm 1).
//
// The walking pattern as the optimiser's trajectory (§4.2.2): step k's pattern is a function of a
// few step parameters p ⊂ p_wp (dz_step and dy for walking, §5.2.1; h_cog and dz_step for
// stepping over, Table 3). PatternTrajectory gives w_d(p, t), ẇ_d(p, t) and ∂w_d/∂p, ∂ẇ_d/∂p for
// every task row by regenerating the pattern (same request, ZMP offset included) at p0 ± h·e_i:
//   ∂w/∂p_i = (w(p0 + h e_i) − w(p0 − h e_i)) / 2h,   w(p) ≈ w(p0) + ∂w/∂p · (p − p0).
// The swing foot's spline values are linear in dz_step and dy and the vertical CoM quintic is
// linear in h_cog, so those rows are affine in p and the central difference is their exact
// derivative (to rounding; tested: the linearisation reproduces a regenerated pattern to 1e-9 m).
// The horizontal CoM (LIPM preview + three-mass dynamics filter) is not affine in p: there the
// linearisation is an approximation whose error linearisationError() measures (tests and
// BENCHMARKS.md give the figure). The step that runs is always the pattern *regenerated* at p_opt,
// so the approximation only shapes the search, never the executed reference.
//
// The predictive model (§4.2.1) is KinematicModel — the control law of control/ (ControlLaw, the
// object the 1 kHz FeedbackController runs) on this trajectory, at 6 × the control cycle, from the
// evaluated state at the step's begin — with the controller's cost set plus the angular-momentum
// cost c_ang L_ang (eq. 28) and the input u on the actuated joints only (input mask 0 on the
// floating base). Its discrete adjoint (shooting.hpp) is exact for this discretisation (tested
// against central differences on lola). What the model leaves out of the controller: the
// reactive collision avoidance x_RCA (eqs. 24, 25) and the arms' per-cycle angular-momentum
// gradient step u_ang (L_ang is instead part of the optimised cost); a test measures the
// difference between the model's and the controller's motion over a step.
//
// Algorithm 1 per step: loc (nothing to optimise: the evaluated step), par (p with local control),
// nul (the input u(t) = u_loc(q) + δu(t): local control plus an optimised correction δu from
// δu_0 = 0), com (both). The correction fades in after the step's begin and out before its end
// (StepOptimizerConfig::input_ramp, CgOptions::u_scale): at a step boundary the input is local
// control on the state the robot has, so u and q̇ are continuous there whatever the step before
// or after runs (an open-loop u_opt jumped at every boundary — measured, tests/runtime
// test_step_optimizer.cpp). Time management (§4.3.3): the first rollout and
// the first gradient are timed (with this step's obstacles, on this machine's load); the iteration
// count is estimated as the time left divided by one gradient plus the line search's expected
// rollouts, and capped (estimateIterations); the optimisation also stops at the deadline and when
// its abort flag is raised — by any thread, at any moment: the step runtime raises it when the
// step's time is up — checked before every iteration and rollout batch, and returns the best
// accepted iterate. The optimised candidate (pattern regenerated at
// p_opt, u_opt attached as the pattern's feed-forward) is then integrated by the controller itself
// (`verify`, the kinematic evaluation): it replaces the evaluated step only when it is feasible and
// the controller's integrated cost is lower. Otherwise — or when the deadline leaves no time — the
// evaluated feasible step is kept unchanged.
#include <Eigen/Core>

#include <atomic>
#include <cmath>
#include <functional>
#include <string>
#include <vector>

#include "overstep/control/feedback_controller.hpp"
#include "overstep/planning/kinematic_evaluation.hpp"
#include "overstep/planning/kinematic_model.hpp"
#include "overstep/planning/minimal_scenario.hpp"
#include "overstep/planning/optimizer.hpp"
#include "overstep/planning/walking_pattern.hpp"

namespace overstep::planning {

/// A step parameter the optimiser may move.
enum class StepParam { DzStep, Dy, HCog };
const char* stepParamName(StepParam p);  ///< "dz_step", "dy", "h_cog"
/// Throws std::invalid_argument naming the valid values.
StepParam parseStepParam(const std::string& s);
double& stepParamRef(StepParameters& s, StepParam p);

/// w_d(p, t) of step `step` of a pattern, linearised in p around the request's values p0 (see the
/// header comment). Keeps references to the task space and the generator. Building it generates
/// 2·np patterns (planning time); evaluate() does not allocate.
class PatternTrajectory final : public TaskTrajectory {
 public:
  PatternTrajectory(const WalkingPatternGenerator& generator, const PatternRequest& request,
                    const WalkingPattern& pattern, int step, std::vector<StepParam> params,
                    const model::TaskSpace& tasks, double h = 1e-3);
  int rows() const override { return m_; }
  int np() const override { return static_cast<int>(params_.size()); }
  void evaluate(const CVecRef& p, double t, model::TaskValue& w, VecRef wdot, MatRef dw_dp,
                MatRef dwdot_dp) const override;
  const Eigen::VectorXd& p0() const noexcept { return p0_; }
  const std::vector<StepParam>& params() const noexcept { return params_; }
  /// Tabulates w(p0), ẇ(p0), ∂w/∂p, ∂ẇ/∂p at the nodes t0 + dt·k, k < nodes (allocates; setup).
  /// evaluate() at exactly such a time then reads the table: no pattern evaluation, and no
  /// shared scratch (threads may evaluate the nodes concurrently; off-grid times use scratch).
  void tabulate(double t0, double dt, int nodes);
  bool tabulated(double t0, double dt, int nodes) const noexcept {
    return static_cast<int>(grid_.size()) == nodes && grid_t0_ == t0 && grid_dt_ == dt;
  }
  /// The request with p written into step `step`'s parameters.
  PatternRequest requestAt(const Eigen::VectorXd& p) const;
  /// Largest difference |w_lin(p, t) − w(regenerated at p, t)| over t in [t0, t1] (step dt), per
  /// task (out, taskCount entries; position rows in m, orientation in rad); returns the maximum.
  double linearisationError(const Eigen::VectorXd& p, double t0, double t1, double dt,
                            Eigen::VectorXd* per_task = nullptr) const;

 private:
  const WalkingPatternGenerator* gen_;
  const model::TaskSpace* tasks_;
  PatternRequest request_;
  int step_;
  std::vector<StepParam> params_;
  double h_;
  PatternTaskMap map_;
  int m_;
  Eigen::VectorXd p0_;
  WalkingPattern base_;
  std::vector<WalkingPattern> plus_, minus_;
  struct Node {
    model::TaskValue w;
    Eigen::VectorXd wdot;
    Eigen::MatrixXd dw_dp, dwdot_dp;
  };
  const Node* node(double t) const noexcept;  ///< the tabulated node at t, or nullptr
  std::vector<Node> grid_;
  double grid_t0_ = 0.0, grid_dt_ = 0.0;
  mutable model::TaskValue wp_, wm_;
  mutable Eigen::VectorXd wdp_, wdm_, row_;
};

/// `w` moved by the task-row vector dx (positions and coordinates added, rotations rotated by
/// exp3 of their rows, in world axes as model::taskError measures them). No allocation.
void applyTaskRows(const model::TaskSpace& tasks, const CVecRef& dx, model::TaskValue& w);

/// The step optimiser's settings (control.yaml `optimization:`; YAML keys = member names).
struct StepOptimizerConfig {
  std::string method = "loc";                               ///< loc | par | nul | com
  std::vector<std::string> parameters{"dz_step", "dy"};     ///< p (paper §5.2.1)
  /// Parameters of a step over an obstacle (StepKind::StepOver): paper Table 3.
  std::vector<std::string> step_over_parameters{"h_cog", "dz_step"};
  double dz_min = 0.02, dz_max = 0.30;    ///< [m] bounds of dz_step
  double dy_min = 0.0, dy_max = 0.10;     ///< [m] bounds of dy
  double h_cog_min = 0.80, h_cog_max = 0.95;  ///< [m] bounds of h_cog
  double p_scale = 1e-4;                  ///< diagonal scaling P of the parameter direction [m² per unit gradient]
  int max_iterations = 10;                ///< cap of Algorithm 1's iterations per step
  double tol = 1e-3;                      ///< on |ΔJ/J|
  double initial_step = 1.0;              ///< α_0 of the first line search
  double derivative_step = 1e-3;          ///< [m] h of the pattern's ∂w/∂p
  double rollouts_per_iteration = 4.0;    ///< expected line-search rollouts (time management)
  double min_improvement = 1e-3;          ///< relative: a candidate must lower the controller's cost by more
  double zmp_tolerance = 0.002;           ///< [m] predicted multi-body ZMP: how much further out than the evaluated step a candidate may go
  /// [s] the optimised input correction fades in after the step's begin and out before its end over
  /// this time (quintic ramp; 0 at the first and the last node), so the nullspace input — and q̇ —
  /// is continuous at both boundaries whatever input the step before or after runs.
  double input_ramp = 0.1;
  int threads = 1;                        ///< workers of the optimiser's thread pool, the planner thread included (1: sequential)
  std::string p_gradient = "adjoint";     ///< adjoint | numeric (central differences, 2·np rollouts over the pool)
};

void describe(model::Binder& b, StepOptimizerConfig& c);
StepOptimizerConfig parseStepOptimizerConfig(const YAML::Node& node, const std::string& source);

/// What the optimisation of one step did (also what /metrics and the run report show).
struct StepOptimization {
  std::string method = "loc";
  bool attempted = false;       ///< an optimisation ran (method ≠ loc, time left)
  bool improved = false;        ///< the candidate replaced the evaluated step
  std::string stop;             ///< optimiser's stop reason, or why nothing ran
  int iterations = 0, rollouts = 0, gradients = 0;
  int estimated_iterations = 0; ///< from the measured rollout / gradient time and the time left
  double cost_evaluated = 0.0;  ///< controller ∫L dt of the evaluated step (loc)
  double cost_candidate = 0.0;  ///< controller ∫L dt of the optimised candidate (0: not verified)
  double cost_executed = 0.0;   ///< of the step handed over (= one of the two)
  double predicted_before = 0.0, predicted_after = 0.0;  ///< model J^0 and J of the best iterate
  double rollout_seconds = 0.0, gradient_seconds = 0.0;  ///< one each, measured
  int threads = 1;              ///< pool workers used (1: sequential)
  double batch_seconds = 0.0;   ///< one batch of `threads` parallel rollouts, measured (= rollout_seconds when 1)
  int batches = 0;              ///< line-search rollout batches
  double seconds = 0.0;         ///< wall clock of the whole stage
  double budget = 0.0;          ///< time it was given [s]
  std::vector<std::string> param_names;
  Eigen::VectorXd p0, p;        ///< parameters before / handed over
  std::vector<double> cost_history;  ///< model J over the accepted iterations
  std::vector<std::string> term_names;            ///< the model's cost terms
  std::vector<Eigen::VectorXd> term_history;      ///< their ∫ c_i L_i dt over the accepted iterations
  double max_input = 0.0;       ///< max |u_opt| handed over (0: none)
  /// Smallest predicted multi-body ZMP margin in the support polygon [m] (model rollout, inverse
  /// dynamics at the nodes) of the evaluated step and of the candidate (INFINITY: not computed).
  double zmp_margin_evaluated = INFINITY, zmp_margin_candidate = INFINITY;
};

/// The per-node weights of the optimised input correction over a step of `nodes` nodes dt apart:
/// a quintic ramp over `ramp` seconds from 0 at the first node and back to 0 at the last (the
/// input held from there to the step's end), 1 in between (CgOptions::u_scale).
Eigen::VectorXd inputWindow(int nodes, double dt, double ramp);

/// Time management (§4.3.3: "based on T_step,k−1 a maximal number of iterations can be
/// estimated"): the iterations of Algorithm 1 that fit into `left` seconds when one iteration is a
/// gradient (`gradient_seconds`, measured on this step with its obstacles) and the line search's
/// expected `rollouts_per_iteration` trial rollouts, run `workers` at a time (`batch_seconds` a
/// batch, measured); between 0 and `cap`. `left` = inf (no deadline) gives the cap.
int estimateIterations(double left, double gradient_seconds, double batch_seconds, double rollouts_per_iteration,
                       int workers, int cap);

/// Smallest margin of the multi-body ZMP in the pattern's support polygon along a model rollout
/// `tr` on the nodes t0 + dt·k (q̈ by central differences of q̇; −inf where the ground wrench has
/// no ZMP). Allocates (planning time, once per candidate).
double predictedZmpMargin(const model::Model& model, const WalkingPattern& pattern, const Trajectory& tr, double t0,
                          double dt);

/// Integrates the controller (the kinematic evaluation) over [t0, t1] of a pattern from q (updated
/// to the state at t1) and judges it.
using StepVerifier = std::function<EvaluationVerdict(const WalkingPattern&, double t0, double t1, Eigen::VectorXd& q)>;

class HumanoidStepOptimizer {
 public:
  /// Keeps references to model, tasks and generator. Throws std::invalid_argument on a bad config.
  HumanoidStepOptimizer(const model::Model& model, const model::TaskSpace& tasks, const control::FeedbackConfig& feedback,
                        const EvaluationConfig& evaluation, const WalkingPatternGenerator& generator,
                        const StepOptimizerConfig& config);

  /// Optimises step k of `request` / `pattern` (evaluated feasible: `verdict`, from q0 to q_end)
  /// with the cost set `costs` (the controller's, referencing the current world) until `deadline`.
  /// On improvement request, pattern (regenerated at p_opt, u_opt attached), verdict and q_end are
  /// replaced; otherwise left as they are.
  /// `generation_estimate` (optional, 0: unknown): the caller's measured time of one generation of
  /// this request's pattern; the 2·np generations of ∂w/∂p start only when they end before the
  /// deadline (else the evaluated step is kept at once, not after the deadline).
  /// `abort` (optional): set by any thread at any moment (the step runtime: its step's time is up,
  /// or it was told to stop), the optimisation stops at its next check (before every iteration
  /// and every rollout batch of the line search) and returns the best accepted iterate — verified
  /// by the controller (one integration of the step, the time the deadline reserved) and handed
  /// over only when feasible and cheaper —, else the evaluated step as it is.
  StepOptimization optimise(PatternRequest& request, WalkingPattern& pattern, int k, const Eigen::VectorXd& q0,
                            const control::CostSet& costs, const StepVerifier& verify, EvaluationVerdict& verdict,
                            Eigen::VectorXd& q_end, SteadyTime deadline,
                            const std::atomic<bool>* abort = nullptr, double generation_estimate = 0.0) const;
  /// The pool the line search and numeric p-gradients run on (null or size 1: sequential). Not
  /// owned; one optimise() at a time may use it.
  void setThreadPool(ThreadPool* pool) noexcept { pool_ = pool; }
  /// Called on the optimising thread after each accepted iterate of Algorithm 1 (CgOptions::on_iteration).
  void setIterationObserver(std::function<void(int iteration, double J)> f) { on_iteration_ = std::move(f); }
  ThreadPool* threadPool() const noexcept { return pool_; }

  const StepOptimizerConfig& config() const noexcept { return cfg_; }
  Method method() const noexcept { return method_; }
  void setMethod(Method m) noexcept { method_ = m; }

  /// The predictive problem of step k (for tests and benchmarks): the trajectory, the model in
  /// `mode` (with the angular-momentum cost and the actuated-joint input mask) and its shooting.
  struct Problem {
    std::unique_ptr<control::CostSet> costs;
    std::shared_ptr<PatternTrajectory> trajectory;
    std::unique_ptr<KinematicModel> model;
    std::unique_ptr<Shooting> shooting;
  };
  /// `trajectory`: reuse one built before for the same step (its 2·np pattern generations).
  Problem makeProblem(const PatternRequest& request, const WalkingPattern& pattern, int k, const Eigen::VectorXd& q0,
                      const control::CostSet& costs, InputMode mode,
                      std::shared_ptr<PatternTrajectory> trajectory = nullptr) const;
  /// The parameters optimised for step `s` (its kind selects parameters or step_over_parameters).
  std::vector<StepParam> parametersFor(const StepParameters& s) const;

 private:
  const model::Model* model_;
  const model::TaskSpace* tasks_;
  control::FeedbackConfig fb_;
  EvaluationConfig ev_;
  const WalkingPatternGenerator* gen_;
  StepOptimizerConfig cfg_;
  Method method_;
  std::vector<StepParam> walk_params_, over_params_;
  ParamGradient p_gradient_ = ParamGradient::Adjoint;
  ThreadPool* pool_ = nullptr;
  std::function<void(int, double)> on_iteration_;
};

}  // namespace overstep::planning
