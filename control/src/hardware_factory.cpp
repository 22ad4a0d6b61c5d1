#include "overstep/control/hardware_factory.hpp"

#include <stdexcept>

namespace overstep::control {

const std::vector<std::string>& hardwareBackends() {
  static const std::vector<std::string> names{"sim", "udp"};
  return names;
}

std::unique_ptr<HardwareComponent> makeHardware(const HardwareConfig& config, std::vector<JointSpec> joints,
                                                const Eigen::VectorXd& q0) {
  if (config.backend == "sim") return std::make_unique<SimRobot>(std::move(joints), config.servo, q0);
  if (config.backend == "udp") return std::make_unique<UdpHardware>(std::move(joints), config.udp);
  throw std::invalid_argument("hardware backend '" + config.backend + "' is not one of sim, udp");
}

}  // namespace overstep::control
