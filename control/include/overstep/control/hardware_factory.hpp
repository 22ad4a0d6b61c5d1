#pragma once
// Which hardware backend a control stage drives: `sim` (the kinematic servo model, sim_robot.hpp)
// or `udp` (a robot's joint controllers over the joint stream of control/UDP_PROTOCOL.md,
// udp_hardware.hpp). overstepd's `walking.hardware` section and `overstep walk --hardware` fill it.
#include <memory>
#include <string>
#include <vector>

#include "overstep/control/hardware.hpp"
#include "overstep/control/sim_robot.hpp"
#include "overstep/control/udp_hardware.hpp"

namespace overstep::control {

struct HardwareConfig {
  std::string backend = "sim";  ///< "sim" or "udp"
  ServoParams servo;            ///< sim: the servo model
  UdpParams udp;                ///< udp: endpoints, state watchdog, activation timeout
};

/// The backend names makeHardware accepts.
const std::vector<std::string>& hardwareBackends();

/// A new, unconfigured backend for `joints`. `q0` (actuated joints) is the sim robot's initial
/// posture; the udp robot reports its own. Throws std::invalid_argument on an unknown backend or
/// bad parameters (the message names them).
std::unique_ptr<HardwareComponent> makeHardware(const HardwareConfig& config, std::vector<JointSpec> joints,
                                                const Eigen::VectorXd& q0);

}  // namespace overstep::control
