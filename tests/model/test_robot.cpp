// Loading robots: URDF + robot.yaml, names, limits, mass, comfort pose, errors.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>

#include "overstep/model/kinematics.hpp"
#include "overstep/model/robot.hpp"

namespace om = overstep::model;

namespace {

std::string tmpDir(const std::string& name) {
  auto d = std::filesystem::temp_directory_path() / ("overstep_test_robot_" + name + "_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  return d.string();
}

void writeFile(const std::string& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

const char* kTwoLink = R"(<?xml version="1.0"?>
<robot name="two">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.5 0 0"/><mass value="1"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.5 0 0"/><mass value="2"/>
    <inertia ixx="0.02" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2" effort="10"/></joint>
  <joint name="j2" type="continuous"><parent link="a"/><child link="b"/><origin xyz="1 0 0"/>
    <axis xyz="0 0 1"/></joint>
  <joint name="tip_fixed" type="fixed"><parent link="b"/><child link="tip"/><origin xyz="1 0 0"/></joint>
</robot>)";

}  // namespace

TEST(Robot, LolaStructure) {
  const om::Model m = om::loadRobot("lola");
  EXPECT_EQ(m.name(), "lola");
  EXPECT_TRUE(m.floatingBase());
  EXPECT_EQ(m.nq(), 30);
  EXPECT_EQ(m.nv(), 30);
  EXPECT_EQ(m.nlinks(), 31);
  EXPECT_EQ(m.nBaseJoints(), 6);
  const char* base[6] = {"base_x", "base_y", "base_z", "base_yaw", "base_pitch", "base_roll"};
  for (int i = 0; i < 6; ++i) {
    EXPECT_EQ(m.jointName(i), base[i]);
    EXPECT_TRUE(std::isinf(m.qLower()[i]) && std::isinf(m.qUpper()[i]));
  }
  EXPECT_EQ(m.jointType(0), om::JointType::Prismatic);
  EXPECT_EQ(m.jointType(3), om::JointType::Revolute);
  EXPECT_EQ(m.linkName(6), "pelvis");
  // Documented joint order (README.md).
  const char* order[24] = {"l_hip_yaw", "l_hip_roll", "l_hip_pitch", "l_knee", "l_ankle_pitch", "l_ankle_roll",
                           "l_toe", "r_hip_yaw", "r_hip_roll", "r_hip_pitch", "r_knee", "r_ankle_pitch",
                           "r_ankle_roll", "r_toe", "pelvis_yaw", "pelvis_roll", "l_shoulder_pitch",
                           "l_shoulder_roll", "l_elbow", "r_shoulder_pitch", "r_shoulder_roll", "r_elbow",
                           "head_pan", "head_tilt"};
  for (int i = 0; i < 24; ++i) EXPECT_EQ(m.jointName(6 + i), order[i]) << i;
  // Real joints are limited, with velocity limits.
  for (int j = 6; j < m.nq(); ++j) {
    EXPECT_TRUE(std::isfinite(m.qLower()[j]) && std::isfinite(m.qUpper()[j])) << m.jointName(j);
    EXPECT_LT(m.qLower()[j], m.qUpper()[j]);
    EXPECT_TRUE(std::isfinite(m.vMax()[j]) && m.vMax()[j] > 0.0) << m.jointName(j);
  }
  for (const char* f : {"l_sole", "r_sole", "l_toe_tip", "r_toe_tip", "head_camera", "torso", "pelvis", "l_hand"})
    EXPECT_GE(m.findFrame(f), 0) << f;
  EXPECT_EQ(m.frame(m.frameId("l_sole")).link, m.linkId("l_foot"));
  EXPECT_EQ(m.jointIndex("l_toe"), 12);
  EXPECT_THROW(m.jointIndex("l_tow"), std::out_of_range);
  EXPECT_THROW(m.frameId("nope"), std::out_of_range);
  EXPECT_THROW(m.linkId("l_sole"), std::out_of_range);  // a merged link is a frame, not a link
  // Parents before children, contiguous subtrees, supports end in the own joint.
  for (int l = 1; l < m.nlinks(); ++l) {
    EXPECT_LT(m.parent(l), l);
    EXPECT_EQ(m.supportJoints(l).back(), om::Model::jointOfLink(l));
    const int p = m.parent(l);
    EXPECT_LE(l + m.subtreeSize(l), p + m.subtreeSize(p));
  }
  EXPECT_EQ(m.subtreeSize(0), m.nlinks());
  // Camera.
  EXPECT_EQ(m.camera().frame, "head_camera");
  EXPECT_EQ(m.camera().width, 640);
  EXPECT_EQ(m.camera().height, 480);
  EXPECT_NEAR(m.camera().hfov, 58.0 * M_PI / 180.0, 1e-12);
  EXPECT_NEAR(m.camera().vfov, 45.0 * M_PI / 180.0, 1e-12);
  // Tasks.
  ASSERT_EQ(m.taskSpecs().size(), 6u);
  EXPECT_FALSE(m.robotDirectory().empty());
}

TEST(Robot, LolaMassAndComfortPose) {
  const om::Model m = om::loadRobot("lola");
  EXPECT_NEAR(m.totalMass(), 60.0, 0.6);  // within 1 %
  om::Data d(m);
  const om::VecX& q = m.qComfort();
  EXPECT_TRUE(m.withinLimits(q));
  om::forwardKinematics(m, d, q);
  const om::Vec3 com = om::centerOfMass(m, d);
  EXPECT_NEAR(com.z(), 0.88, 0.02);
  // Soles on the ground, level; CoM between the feet.
  const om::Transform ls = om::framePose(m, d, m.frameId("l_sole"));
  const om::Transform rs = om::framePose(m, d, m.frameId("r_sole"));
  EXPECT_NEAR(ls.p.z(), 0.0, 1e-12);
  EXPECT_NEAR(rs.p.z(), 0.0, 1e-12);
  EXPECT_NEAR(ls.R.col(2).z(), 1.0, 1e-9);
  EXPECT_NEAR(com.y(), 0.5 * (ls.p.y() + rs.p.y()), 1e-6);
  EXPECT_LT(std::abs(com.x() - ls.p.x()), 0.08);
  // Foot about 0.26 m long: heel (URDF box, not a frame) to toe tip ~ 0.18 m ahead of the ankle.
  const om::Transform tt = om::framePose(m, d, m.frameId("l_toe_tip"));
  EXPECT_NEAR(tt.p.x() - ls.p.x(), 0.18, 1e-9);
  EXPECT_NEAR(tt.p.z(), 0.0, 1e-9);
  // Height about 1.80 m when standing straight (head top ~0.16 m above the head frame).
  om::VecX q0 = m.neutral();
  om::forwardKinematics(m, d, q0);
  const double sole_z = om::framePose(m, d, m.frameId("l_sole")).p.z();
  const double head_z = d.link_pose[static_cast<std::size_t>(m.linkId("head"))].p.z();
  EXPECT_NEAR(head_z + 0.16 - sole_z, 1.80, 0.03);
}

TEST(Robot, CameraFrameIsOptical) {
  const om::Model m = om::loadRobot("lola");
  om::Data d(m);
  om::forwardKinematics(m, d, m.neutral());
  const om::Transform cam = om::framePose(m, d, m.frameId("head_camera"));
  // At the neutral pose the camera looks forward: z_cam = +x, x_cam = -y (right), y_cam = -z (down).
  EXPECT_NEAR((cam.R.col(2) - om::Vec3::UnitX()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((cam.R.col(0) + om::Vec3::UnitY()).norm(), 0.0, 1e-12);
  EXPECT_NEAR((cam.R.col(1) + om::Vec3::UnitZ()).norm(), 0.0, 1e-12);
  // Tilting the head down (positive head_tilt) turns the view direction downwards.
  om::VecX q = m.neutral();
  q[m.jointIndex("head_tilt")] = 0.5;
  om::forwardKinematics(m, d, q);
  EXPECT_LT(om::framePose(m, d, m.frameId("head_camera")).R.col(2).z(), -0.4);
}

TEST(Robot, Planar5) {
  const om::Model m = om::loadRobot("planar5");
  EXPECT_FALSE(m.floatingBase());
  EXPECT_EQ(m.nq(), 5);
  EXPECT_EQ(m.linkName(0), "base_link");
  om::Data d(m);
  om::forwardKinematics(m, d, m.neutral());
  const om::Transform ee = om::framePose(m, d, m.frameId("ee"));
  EXPECT_NEAR((ee.p - om::Vec3(0, 0, 1.5)).norm(), 0.0, 1e-12);
  om::VecX q = m.neutral();
  q[0] = M_PI / 2;  // all links horizontal, along +x
  om::forwardKinematics(m, d, q);
  EXPECT_NEAR((om::framePose(m, d, m.frameId("ee")).p - om::Vec3(1.5, 0, 0)).norm(), 0.0, 1e-12);
  for (int j = 0; j < 5; ++j) EXPECT_NEAR(m.jointAxis(j).y(), 1.0, 1e-12);
  EXPECT_NEAR(m.totalMass(), 7.0, 1e-12);
}

TEST(Robot, FixedJointsMergeInertia) {
  const om::Model m = om::Model::fromUrdfString(kTwoLink);
  EXPECT_EQ(m.nq(), 2);
  EXPECT_EQ(m.jointType(1), om::JointType::Revolute);
  EXPECT_TRUE(std::isinf(m.qUpper()[1]));  // continuous
  EXPECT_EQ(m.qUpper()[0], 1.0);
  EXPECT_EQ(m.vMax()[0], 2.0);
  EXPECT_EQ(m.nframes(), 4);
  const om::Frame& tip = m.frame(m.frameId("tip"));
  EXPECT_EQ(tip.link, 2);
  EXPECT_NEAR(tip.placement.p.x(), 1.0, 1e-15);
  EXPECT_DOUBLE_EQ(m.totalMass(), 3.0);
}

TEST(Robot, MergedInertiaOfFixedChild) {
  // A fixed child with mass: its inertia moves into the parent link (parallel-axis theorem).
  const std::string urdf = R"(<robot name="m">
    <link name="base"/>
    <link name="a"><inertial><origin xyz="0 0 0"/><mass value="1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
    <link name="b"><inertial><origin xyz="0 0 0"/><mass value="1"/>
      <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
    <joint name="j" type="prismatic"><parent link="base"/><child link="a"/><axis xyz="1 0 0"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
    <joint name="f" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 2 0"/></joint>
  </robot>)";
  const om::Model m = om::Model::fromUrdfString(urdf);
  ASSERT_EQ(m.nlinks(), 2);
  const om::Inertia& I = m.inertia(1);
  EXPECT_DOUBLE_EQ(I.mass, 2.0);
  EXPECT_NEAR((I.com - om::Vec3(0, 1, 0)).norm(), 0.0, 1e-15);
  // two point masses at +-1 m along y about their CoM: Ixx = Izz = 2, Iyy = 0
  EXPECT_NEAR(I.rotational(0, 0), 2.0, 1e-12);
  EXPECT_NEAR(I.rotational(1, 1), 0.0, 1e-12);
  EXPECT_NEAR(I.rotational(2, 2), 2.0, 1e-12);
  EXPECT_EQ(m.jointType(0), om::JointType::Prismatic);
}

TEST(Robot, UrdfErrors) {
  // Malformed XML.
  try {
    om::Model::fromUrdfString("<robot name='x'><link name='a'></robot", {}, "broken.urdf");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("broken.urdf"), std::string::npos) << e.what();
  }
  // Unknown joint type: the message names the joint.
  const std::string bad_type = R"(<robot name="x"><link name="a"/><link name="b"/>
    <joint name="weird_joint" type="helical"><parent link="a"/><child link="b"/></joint></robot>)";
  try {
    om::Model::fromUrdfString(bad_type, {}, "bad_type.urdf");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("bad_type.urdf"), std::string::npos) << msg;
    EXPECT_NE(msg.find("weird_joint"), std::string::npos) << msg;
  }
  // Missing child link.
  const std::string missing = R"(<robot name="x"><link name="a"/>
    <joint name="j" type="fixed"><parent link="a"/><child link="ghost"/></joint></robot>)";
  try {
    om::Model::fromUrdfString(missing, {}, "missing.urdf");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("ghost"), std::string::npos) << e.what();
  }
  // Floating joint in the URDF.
  const std::string floating = R"(<robot name="x"><link name="a"/><link name="b"/>
    <joint name="free" type="floating"><parent link="a"/><child link="b"/></joint></robot>)";
  try {
    om::Model::fromUrdfString(floating, {}, "floating.urdf");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("free"), std::string::npos) << e.what();
  }
  // Missing file.
  try {
    om::Model::fromUrdfFile("/nonexistent/robot.urdf");
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/robot.urdf"), std::string::npos);
  }
  EXPECT_THROW(om::loadRobot("no_such_robot"), std::runtime_error);
  EXPECT_THROW(om::loadRobot("/nonexistent/dir/robot.yaml"), std::runtime_error);
}

TEST(Robot, RobotYamlErrors) {
  const std::string dir = tmpDir("yaml");
  writeFile(dir + "/two.urdf", kTwoLink);
  auto expectError = [&](const std::string& yaml, const std::string& needle) {
    writeFile(dir + "/robot.yaml", yaml);
    try {
      om::loadRobot(dir);
      ADD_FAILURE() << "no exception for: " << yaml;
    } catch (const std::runtime_error& e) {
      const std::string msg = e.what();
      EXPECT_NE(msg.find("robot.yaml"), std::string::npos) << msg;
      EXPECT_NE(msg.find(needle), std::string::npos) << "expected '" << needle << "' in: " << msg;
    }
  };
  expectError("urdf: two.urdf\nflaoting_base: false\n", "floating_base");  // suggestion
  expectError("name: x\n", "urdf");
  expectError("urdf: two.urdf\ncomfort_pose: {j9: 0.1}\n", "j9");
  expectError("urdf: two.urdf\ncomfort_pose: {j1: 5.0}\n", "limits");
  expectError("urdf: two.urdf\ntasks:\n  - {name: t, type: frame_pose, frame: nowhere}\n", "nowhere");
  expectError("urdf: two.urdf\ntasks:\n  - {name: t, type: frame_pos, frame: tip}\n", "frame_pos");
  expectError("urdf: two.urdf\ntasks: [ {name: t, type: com, mask: [w]} ]\n", "mask");
  expectError("urdf: two.urdf\nfloating_base: [1\n", "YAML syntax error");  // one message for every file kind
  // Missing URDF named in the message.
  writeFile(dir + "/robot.yaml", "urdf: missing.urdf\n");
  try {
    om::loadRobot(dir + "/robot.yaml");
    ADD_FAILURE();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("missing.urdf"), std::string::npos) << e.what();
  }
  // A good one, with an extra frame, by directory and by name in OVERSTEP_DATA_DIR (robots/NAME).
  writeFile(dir + "/robot.yaml",
            "name: two\nurdf: two.urdf\ncomfort_pose: {j1: 0.5}\n"
            "frames:\n  - {name: marker, parent: tip, xyz: [0.1, 0, 0], rpy: [0, 0, 1.5707963267948966]}\n"
            "tasks:\n  - {name: tip, type: frame_position, frame: tip, mask: [x, y]}\n");
  const om::Model m = om::loadRobot(dir);
  EXPECT_EQ(m.qComfort()[0], 0.5);
  const om::Frame& mk = m.frame(m.frameId("marker"));
  EXPECT_EQ(mk.link, 2);
  EXPECT_NEAR(mk.placement.p.x(), 1.1, 1e-12);
  EXPECT_NEAR(mk.placement.R(1, 0), 1.0, 1e-12);
  ASSERT_EQ(m.taskSpecs().size(), 1u);
  EXPECT_FALSE(m.taskSpecs()[0].mask[2]);
  const std::string data = dir + "_data";
  const std::string leaf = std::filesystem::path(dir).filename().string();
  std::filesystem::create_directories(data + "/robots");
  std::filesystem::create_directory_symlink(dir, data + "/robots/" + leaf);
  ::setenv("OVERSTEP_DATA_DIR", ("/nonexistent:" + data).c_str(), 1);
  EXPECT_EQ(om::loadRobot(leaf).nq(), 2);
  EXPECT_EQ(om::findRobotYaml(leaf), data + "/robots/" + leaf + "/robot.yaml");
  ::unsetenv("OVERSTEP_DATA_DIR");
  // Not found: the message lists every place looked at.
  try {
    (void)om::findRobotYaml(leaf);
    ADD_FAILURE() << "found without OVERSTEP_DATA_DIR";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("robot '" + leaf + "' not found (looked in "), std::string::npos) << msg;
    EXPECT_NE(msg.find("/share/overstep/robots/" + leaf + "/robot.yaml"), std::string::npos) << msg;
  }
  std::filesystem::remove_all(data);
  std::filesystem::remove_all(dir);
}

TEST(Robot, JointOrderFollowsTheFileNotTheAlphabet) {
  // urdfdom stores joints in a name-sorted map; the model numbers them depth-first in file order.
  const std::string urdf = R"(<robot name="order"><link name="base"/><link name="a"/><link name="b"/><link name="c"/>
    <joint name="zeta" type="revolute"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
    <joint  type="prismatic" name='alpha'><parent link="base"/><child link="b"/><axis xyz="1 0 0"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint>
    <joint name="mid" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 0 -1"/>
      <limit lower="-1" upper="1" velocity="1" effort="1"/></joint></robot>)";
  const om::Model m = om::Model::fromUrdfString(urdf);
  ASSERT_EQ(m.nq(), 3);
  EXPECT_EQ(m.jointName(0), "zeta");
  EXPECT_EQ(m.jointName(1), "mid");  // zeta's subtree first (contiguous subtrees)
  EXPECT_EQ(m.jointName(2), "alpha");
  EXPECT_EQ(m.linkName(2), "c");
  EXPECT_EQ(m.jointAxisKind(1), 2);
  EXPECT_EQ(m.jointAxisSign(1), -1.0);
  // The negative-axis fast path of forwardKinematics rotates the right way.
  om::Data d(m);
  om::VecX q = om::VecX::Zero(3);
  q[1] = 0.3;
  om::forwardKinematics(m, d, q);
  EXPECT_LT((d.link_pose[2].R - Eigen::AngleAxisd(-0.3, om::Vec3::UnitZ()).toRotationMatrix()).norm(), 1e-15);
}
