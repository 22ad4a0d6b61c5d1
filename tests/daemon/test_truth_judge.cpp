// The judging of a running walk on the true scene (daemon::WalkJudge, shared by overstepd's walking
// stage and `overstep walk --perceive`): the reference's per-foot support heights decide what is
// support, and after each touch-down the foot that landed must stand on a true surface.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <string>

#include "overstep/daemon/telemetry.hpp"
#include "overstep/daemon/truth_judge.hpp"
#include "overstep/runtime/pipeline.hpp"
#include "overstep/runtime/walk_options.hpp"
#include "overstep/sim/scene.hpp"

namespace d = overstep::daemon;
namespace rt = overstep::runtime;
namespace pl = overstep::planning;

namespace {

// A 3 cm board (steppable) on a floor.
const char* kBoardScene = R"(
name: board
floor: {x: [-1.0, 3.0], y: [-1.5, 1.5]}
start: {x: 0.0, y: 0.0, yaw: 0.0}
goal: {x: 2.0, y: 0.0, yaw: 0.0}
objects:
  - {type: box, name: board, centre: [1.2, 0.0], size: [0.6, 0.8, 0.03], steppable: true}
)";

struct Fixture {
  Fixture()
      : scene(overstep::sim::parseScene(kBoardScene, "board.yaml")),
        pipeline(options(), rt::sceneWorld(scene)),
        judge(pipeline, scene) {}
  static rt::WalkOptions options() {
    rt::WalkOptions o;
    o.robot = "lola";
    o.control_file = rt::defaultControlFile(o.robot);
    return o;
  }
  Eigen::VectorXd standing(double x, double z) {
    return pipeline.initialPosture(*pipeline.standing(pipeline.standingAt(x, 0.0, 0.0, z)));
  }
  overstep::sim::Scene scene;
  rt::WalkPipeline pipeline;
  d::TruthJudge judge;
};

constexpr std::array<bool, 2> kBoth{true, true};

}  // namespace

// Standing on the board's top: it is support when the reference says the feet stand at its height,
// an obstacle under the soles when the reference says they stand on the floor.
TEST(WalkJudge, SupportIsTheSurfaceAtTheReferencesHeightOnly) {
  Fixture f;
  const Eigen::VectorXd on_board = f.standing(1.2, 0.03);
  d::WalkJudge right(f.judge);
  right.sample(on_board, 0.0, kBoth, {0.03, 0.03}, 0, 0);
  EXPECT_GT(right.minDistance(), 0.0);
  EXPECT_EQ(right.collisionSamples(), 0u);
  d::WalkJudge wrong(f.judge);
  wrong.sample(on_board, 0.0, kBoth, {0.0, 0.0}, 0, 0);
  EXPECT_LE(wrong.minDistance(), 0.0) << "the board under soles said to stand on the floor is an obstacle";
  EXPECT_EQ(wrong.collisionSamples(), 1u);
}

// Two touch-downs: the first foot lands on the floor where the floor is; the second is judged
// standing at floor height where the truth has the board's top 3 cm higher: unsupported, and it is
// the foot the reference swung that is judged.
TEST(WalkJudge, TheFootThatLandedMustStandOnATrueSurface) {
  Fixture f;
  const Eigen::VectorXd floor = f.standing(0.0, 0.0);
  const Eigen::VectorXd sunk = f.standing(1.2, 0.0);  // feet at z = 0 inside the board's footprint
  d::WalkJudge j(f.judge);
  const std::array<double, 2> z0{0.0, 0.0};
  j.sample(floor, 0.0, kBoth, z0, 1, 0);
  j.sample(floor, 0.3, {false, true}, z0, 1, 0);  // the left foot swings
  j.sample(floor, 0.8, kBoth, z0, 1, 1);          // and lands
  ASSERT_EQ(j.steps().size(), 1u);
  EXPECT_TRUE(j.steps()[0].landed);
  EXPECT_EQ(j.steps()[0].foot, pl::Foot::Left);
  EXPECT_TRUE(j.steps()[0].support_ok) << j.steps()[0].support_error;
  EXPECT_EQ(j.unsupportedSteps(), 0);
  EXPECT_EQ(j.current(), -1);
  j.sample(sunk, 1.0, kBoth, z0, 2, 1);
  EXPECT_EQ(j.current(), 1);
  j.sample(sunk, 1.3, {true, false}, z0, 2, 1, false);  // the right foot swings
  j.sample(sunk, 1.8, kBoth, z0, 2, 2, false);          // and lands 3 cm below the true top
  ASSERT_EQ(j.steps().size(), 2u);
  EXPECT_EQ(j.steps()[1].foot, pl::Foot::Right);
  EXPECT_FALSE(j.steps()[1].support_ok);
  EXPECT_NEAR(j.steps()[1].support_error, 0.03, 0.005);
  EXPECT_EQ(j.unsupportedSteps(), 1);
  EXPECT_DOUBLE_EQ(j.steps()[1].t_begin, 1.0);
  EXPECT_DOUBLE_EQ(j.steps()[1].t_end, 1.8);
}

// The posture tap overstepd's judge reads carries each sampled cycle's support contact with it.
TEST(PostureTap, CarriesTheCyclesSupportContact) {
  d::PostureTap tap(3, 1);
  overstep::control::ControlDiagnostics diag;
  diag.contact = {false, true};
  diag.support_z = {0.12, 0.0};
  const Eigen::VectorXd q = Eigen::VectorXd::Constant(3, 0.25);
  tap.onCycle(0.5, true, diag, q, q, overstep::control::JointState{}, overstep::control::JointCommand{});
  Eigen::VectorXd got;
  double t = 0.0;
  std::array<bool, 2> contact{true, true};
  std::array<double, 2> z{NAN, NAN};
  ASSERT_TRUE(tap.read(got, t, contact, z));
  EXPECT_DOUBLE_EQ(t, 0.5);
  EXPECT_EQ(got, q);
  EXPECT_FALSE(contact[0]);
  EXPECT_TRUE(contact[1]);
  EXPECT_DOUBLE_EQ(z[0], 0.12);
  EXPECT_DOUBLE_EQ(z[1], 0.0);
  EXPECT_FALSE(tap.read(got, t, contact, z));  // nothing new since
}
