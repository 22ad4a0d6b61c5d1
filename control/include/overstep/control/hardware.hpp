#pragma once
// Hardware components with an explicit lifecycle, in the manner of ros2_control:
//
//   Unconfigured --configure()--> Inactive --activate()--> Active
//        ^                          |  ^                      |
//        +-------cleanup()----------+  +----deactivate()------+
//
// Each control cycle the loop calls read() (measured joints) -> update (controller) -> write()
// (targets q_d, qd_d). Lifecycle calls and read/write return a status, never throw; a call in the
// wrong state returns Error and leaves the component unchanged. Only the constructor of a backend
// may throw (bad configuration). read/write allocate nothing.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <array>
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

namespace overstep::control {

/// Result of a lifecycle transition or a read/write (ros2_control's return_type OK / ERROR).
enum class HardwareStatus : std::uint8_t { Ok = 0, Error = 1 };

enum class LifecycleState : std::uint8_t { Unconfigured = 0, Inactive = 1, Active = 2 };

const char* toString(LifecycleState s);

/// One actuated joint as the hardware sees it: name and the limits the safety layer enforces.
struct JointSpec {
  std::string name;
  double q_min = -1.0;   ///< rad (or m for prismatic joints)
  double q_max = 1.0;    ///< rad
  double qd_max = 1.0;   ///< rad/s, symmetric
};

/// Validates a joint list (non-empty, unique names, q_min < q_max, qd_max > 0, all finite).
/// Throws std::invalid_argument naming the joint. Configuration time only.
void validateJoints(const std::vector<JointSpec>& joints);

/// Targets for one cycle. stamp_ns is the steady-clock time the targets were produced for.
struct JointCommand {
  Eigen::VectorXd q_d;
  Eigen::VectorXd qd_d;
  std::int64_t stamp_ns = 0;
  /// The controller's e-stop is latched: q_d is the posture held since the stop (the UDP backend
  /// sets the e-stop bit of every command while this is true).
  bool estop = false;
  /// The controller is not tracking (its watchdog holds, or it is starting): q_d is the held
  /// posture (the UDP backend sets the hold bit).
  bool hold = false;

  void resize(int n) {
    q_d.setZero(n);
    qd_d.setZero(n);
  }
  int size() const { return static_cast<int>(q_d.size()); }
};

/// One 6-axis force/torque sensor between a leg and its foot (Lola: in each ankle). The wrench is
/// the one the foot (and whatever it stands on) exerts on the leg, expressed in the sensor frame
/// at the sensor origin — the frame of the sensor's link (the foot link: its origin on the ankle
/// axis). Standing, force.z() > 0 carries the robot's weight. `valid` is false when the backend
/// has no such sensor.
struct ForceTorqueReading {
  bool valid = false;
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   ///< N
  Eigen::Vector3d torque = Eigen::Vector3d::Zero();  ///< N m, about the sensor origin
};

/// An inertial measurement unit in the upper body: orientation of its frame in the world (a
/// real IMU's attitude estimate; yaw drifts on a robot, so consumers use roll and pitch only),
/// angular velocity and specific force (accelerometer: a − g, about +9.81 up at rest) in the
/// IMU frame.
struct ImuReading {
  bool valid = false;
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
  Eigen::Vector3d angular_velocity = Eigen::Vector3d::Zero();     ///< rad/s, IMU frame
  Eigen::Vector3d linear_acceleration = Eigen::Vector3d::Zero();  ///< m/s², IMU frame
};

/// Index of the feet in JointState::ft.
inline constexpr int kLeftFoot = 0;
inline constexpr int kRightFoot = 1;

/// Measured joint state. `fresh` is false when the backend has nothing newer than last cycle.
/// The optional sensors (fixed size, never allocated) are filled by backends that have them
/// (`mujoco`); the kinematic `sim` servo and the `udp` stream leave them invalid.
struct JointState {
  Eigen::VectorXd q;
  Eigen::VectorXd qd;
  std::int64_t stamp_ns = 0;  ///< time of the measurement (steady clock of the reader)
  bool fresh = false;
  /// The robot reports its own e-stop latched (the UDP state's e-stop bit): nothing it is sent
  /// moves it; the controller latches its e-stop too.
  bool estop = false;
  /// The robot reports that its own watchdog holds its posture (the UDP state's hold bit).
  bool hold = false;
  /// Ankle force/torque sensors, [kLeftFoot], [kRightFoot].
  std::array<ForceTorqueReading, 2> ft{};
  /// Upper-body IMU.
  ImuReading imu;

  void resize(int n) {
    q.setZero(n);
    qd.setZero(n);
  }
  int size() const { return static_cast<int>(q.size()); }
};

/// Base class of every hardware backend. The public methods enforce the lifecycle and the
/// sizes; backends implement the protected on*() hooks.
class HardwareComponent {
 public:
  explicit HardwareComponent(std::vector<JointSpec> joints);  // throws on invalid joints
  virtual ~HardwareComponent() = default;
  HardwareComponent(const HardwareComponent&) = delete;
  HardwareComponent& operator=(const HardwareComponent&) = delete;

  HardwareStatus configure();   ///< Unconfigured -> Inactive
  HardwareStatus activate();    ///< Inactive -> Active
  HardwareStatus deactivate();  ///< Active -> Inactive
  HardwareStatus cleanup();     ///< Inactive -> Unconfigured

  /// Measured joints into `out` (must be sized to numJoints()). Active only.
  HardwareStatus read(std::int64_t now_ns, std::int64_t period_ns, JointState& out) noexcept;
  /// Sends targets (sized to numJoints(), finite). Active only. Targets are expected to have
  /// passed the SafetyFilter already; backends do not clamp again.
  HardwareStatus write(std::int64_t now_ns, const JointCommand& cmd) noexcept;

  /// Safe from any thread (the HTTP and telemetry threads read it while the walking stage
  /// activates or deactivates the backend).
  LifecycleState state() const { return state_.load(std::memory_order_acquire); }
  int numJoints() const { return static_cast<int>(joints_.size()); }
  const std::vector<JointSpec>& joints() const { return joints_; }
  /// Human-readable reason of the last Error (static storage or owned; never allocated in loop).
  const char* lastError() const { return last_error_.load(std::memory_order_acquire); }
  virtual const char* backendName() const = 0;

 protected:
  virtual HardwareStatus onConfigure() { return HardwareStatus::Ok; }
  virtual HardwareStatus onActivate() { return HardwareStatus::Ok; }
  virtual HardwareStatus onDeactivate() { return HardwareStatus::Ok; }
  virtual HardwareStatus onCleanup() { return HardwareStatus::Ok; }
  virtual HardwareStatus onRead(std::int64_t now_ns, std::int64_t period_ns, JointState& out) noexcept = 0;
  virtual HardwareStatus onWrite(std::int64_t now_ns, const JointCommand& cmd) noexcept = 0;
  HardwareStatus fail(const char* why) noexcept {
    last_error_.store(why, std::memory_order_release);
    return HardwareStatus::Error;
  }

 private:
  std::vector<JointSpec> joints_;
  // Written by the thread that runs the lifecycle, read by any (state(), lastError()).
  std::atomic<LifecycleState> state_{LifecycleState::Unconfigured};
  std::atomic<const char*> last_error_{""};
};

}  // namespace overstep::control
