// The physics judge on recorded samples (sim::judgePhysics): the contact state of each foot is
// the one a robot estimates from its ankle F/T sensor (a Schmitt trigger on the normal force: in
// contact at once, out of contact once the force has stayed low for `contact_debounce`), and
// support polygon, measured CoP, touch-downs and slip all use it. Synthetic samples: two feet side by side, 60 kg.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "overstep/sim/physics_hardware.hpp"

namespace os = overstep::sim;

namespace {

constexpr double kMass = 60.0;
const Eigen::Vector2d kSoleMin(-0.08, -0.065), kSoleMax(0.18, 0.065);

struct Feet {
  double left = 0.0, right = 0.0;  ///< sensor (and contact solver) normal force [N]
  Eigen::Vector2d right_xy{0.0, -0.09};
  Eigen::Vector2d cop{0.05, 0.0};  ///< where both the sensors and the contact solver put the total CoP
};

os::PhysicsSample sample(double t, const Feet& f) {
  os::PhysicsSample s;
  s.t = t;
  s.base = Eigen::Vector3d(0.0, 0.0, 0.82);
  s.sole = {Eigen::Vector3d(0.0, 0.09, 0.0), Eigen::Vector3d(f.right_xy.x(), f.right_xy.y(), 0.0)};
  s.normal_force = {f.left, f.right};
  s.sensor_force = {f.left, f.right};
  // Each loaded foot's sensor CoP at the total CoP's x, on its own sole line.
  s.sensor_cop = {Eigen::Vector2d(f.cop.x(), 0.09), Eigen::Vector2d(f.cop.x(), f.right_xy.y())};
  const double fz = f.left + f.right;
  s.sensor_total_cop = fz > 0.0 ? Eigen::Vector2d((f.left * s.sensor_cop[0] + f.right * s.sensor_cop[1]) / fz) : f.cop;
  s.cop = s.sensor_total_cop;
  return s;
}

/// Double support for `seconds`, with the feet and CoP of `f` in [from, to).
std::vector<os::PhysicsSample> walk(double seconds, double from, double to, const Feet& during, const Feet& after = {}) {
  const Feet both{290.0, 290.0};
  std::vector<os::PhysicsSample> S;
  for (int k = 1; k <= static_cast<int>(seconds * 1000.0 + 0.5); ++k) {
    const double t = k * 1e-3;
    Feet f = t < from ? both : t < to ? during : (after.left > 0.0 || after.right > 0.0 ? after : both);
    S.push_back(sample(t, f));
  }
  return S;
}

/// The right foot unloads at 0.5 s (the left carries all, its CoP under the left sole) and lands
/// 0.3 m ahead at 1.0 s.
std::vector<os::PhysicsSample> step() {
  Feet single{588.0, 0.0};
  single.cop = Eigen::Vector2d(0.0, 0.09);
  Feet landed{290.0, 290.0};
  landed.right_xy = Eigen::Vector2d(0.3, -0.09);
  landed.cop = Eigen::Vector2d(0.15, 0.0);
  return walk(1.5, 0.5, 1.0, single, landed);
}

}  // namespace

// A 1 ms contact loss of one foot in double support (the contact chatter of two stiff legs):
// shorter than the debounce, the foot stays in contact — no re-contact, the polygon keeps it.
TEST(PhysicsJudge, AOneCycleContactLossInDoubleSupportIsChatterNotAContactChange) {
  Feet lost{580.0, 2.0};
  const auto S = walk(1.0, 0.5, 0.501, lost);
  const os::PhysicsVerdict v = os::judgePhysics(S, kMass, kSoleMin, kSoleMax);
  EXPECT_TRUE(v.ok) << v.message;
  EXPECT_EQ(v.recontacts, 0);
  EXPECT_EQ(v.touchdowns, 0);
  EXPECT_EQ(v.cop_outside, 0);
  // Without the debounce the same sample is a lift-off and a re-contact.
  os::PhysicsLimits raw;
  raw.contact_debounce = 0.0;
  const os::PhysicsVerdict w = os::judgePhysics(S, kMass, kSoleMin, kSoleMax, raw);
  EXPECT_EQ(w.recontacts, 1);
}

// A real step: the right foot unloads, swings and lands 0.3 m ahead — one touch-down, measured
// against the planned foothold.
TEST(PhysicsJudge, AStepIsOneTouchDownOnTheNewFoothold) {
  const auto S = step();
  const os::PhysicsVerdict v = os::judgePhysics(S, kMass, kSoleMin, kSoleMax, {}, {{overstep::control::kRightFoot, Eigen::Vector2d(0.31, -0.09)}});
  EXPECT_TRUE(v.ok) << v.message;
  EXPECT_EQ(v.touchdowns, 1);
  EXPECT_EQ(v.recontacts, 0);
  EXPECT_NEAR(v.max_landing_error, 0.01, 1e-9);
  EXPECT_LT(v.max_slip, 1e-9);
}

// The judge still sees a CoP outside the support: in single support on the left foot the measured
// CoP 7 cm past its toe is outside (the unloaded right foot no longer counts once it is out of
// contact), and a foot landing 6 cm off its planned foothold fails the landing check.
TEST(PhysicsJudge, ACopPastTheStanceToeAndAFarLandingFail) {
  Feet single{588.0, 0.0};
  single.cop = Eigen::Vector2d(0.25, 0.09);
  const auto S = walk(1.0, 0.5, 0.6, single);
  const os::PhysicsVerdict v = os::judgePhysics(S, kMass, kSoleMin, kSoleMax);
  EXPECT_FALSE(v.ok);
  EXPECT_GT(v.cop_outside, 50);  // from the debounce on, every single-support sample
  EXPECT_NEAR(v.min_cop_margin, -0.07, 1e-6);

  const auto L = step();
  const os::PhysicsVerdict w = os::judgePhysics(L, kMass, kSoleMin, kSoleMax, {}, {{overstep::control::kRightFoot, Eigen::Vector2d(0.36, -0.09)}});
  EXPECT_FALSE(w.ok);
  EXPECT_NE(w.message.find("landed"), std::string::npos) << w.message;
  EXPECT_NEAR(w.max_landing_error, 0.06, 1e-9);
}
